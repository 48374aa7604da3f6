"""SQIL on the shared machinery: runs, saves and loads, its loss by hand, and what it refuses."""

from __future__ import annotations

import numpy as np
import pytest
import torch as th

from sb3_iq import SQIL, IQLearn
from sb3_iq.iq.base import _Batch
from sb3_iq.sqil import SQILSAC, SQILSoftQ

TINY = dict(net_arch=[16, 16])


@pytest.mark.parametrize(
    "env_id, demos_name, variant", [("CartPole-v1", "cartpole_demos", SQILSoftQ), ("Pendulum-v1", "pendulum_demos", SQILSAC)]
)
def test_run_save_load(env_id, demos_name, variant, request, tmp_path):
    demos = request.getfixturevalue(demos_name)
    model = SQIL(
        "MlpPolicy",
        env_id,
        expert_data=demos,
        batch_size=8,
        learning_starts=20,
        buffer_size=300,
        policy_kwargs=dict(TINY),
        seed=0,
    )
    assert type(model) is variant and model.use_target_network
    model.learn(80)
    assert model._n_updates > 0 and np.isfinite(model.logger.name_to_value["train/loss"])
    model.save(tmp_path / "sqil")
    loaded = SQIL.load(tmp_path / "sqil.zip")
    assert type(loaded) is variant
    obs = np.asarray(demos.obs[:8])
    np.testing.assert_array_equal(model.predict(obs, deterministic=True)[0], loaded.predict(obs, deterministic=True)[0])
    with pytest.raises(ValueError, match=f"is a {variant.__name__} model"):
        IQLearn.load(tmp_path / "sqil.zip")


def test_sqil_refuses_iq_learn_models(cartpole_demos, tmp_path):
    IQLearn("MlpPolicy", "CartPole-v1", expert_data=cartpole_demos, online=False, policy_kwargs=dict(TINY)).save(
        tmp_path / "iq"
    )
    with pytest.raises(ValueError, match="is a IQLearnSoftQ model"):
        SQIL.load(tmp_path / "iq.zip")


def test_sqil_is_online_only(cartpole_demos):
    with pytest.raises(ValueError, match="SQIL is online only"):
        SQIL("MlpPolicy", "CartPole-v1", expert_data=cartpole_demos, online=False)


@pytest.mark.parametrize("env_id, demos_name", [("CartPole-v1", "cartpole_demos"), ("Pendulum-v1", "pendulum_demos")])
def test_sqil_refuses_demos_without_actions(env_id, demos_name, request):
    states = request.getfixturevalue(demos_name).without_actions()
    with pytest.raises(ValueError, match=r"expert_data: SQIL labels the expert's \(s, a\) pairs .* needs the demos' actions"):
        SQIL("MlpPolicy", env_id, expert_data=states)


def test_loss_by_hand(cartpole_demos):
    model = SQIL("MlpPolicy", "CartPole-v1", expert_data=cartpole_demos, gamma=0.5, policy_kwargs=dict(TINY))
    q_sa = th.tensor([1.0, 2.0, 0.5, -1.0])
    next_values = th.tensor([2.0, 4.0, 1.0, 3.0])
    terminated = th.tensor([0.0, 1.0, 0.0, 0.0])
    batch = _Batch(th.zeros(4, 4), th.zeros(4, 1), th.zeros(4, 4), terminated, n_expert=2)
    terms = model._critic_objective(q_sa, th.zeros(4), next_values, batch, None)
    # targets: expert 1 + 0.5 * 2 = 2, 1 + 0 (terminal) = 1; agent 0 + 0.5 * 1 = 0.5, 0 + 0.5 * 3 = 1.5
    expected = 0.5 * np.mean([(1 - 2) ** 2, (2 - 1) ** 2, (0.5 - 0.5) ** 2, (-1 - 1.5) ** 2])
    assert terms["loss"].item() == pytest.approx(expected)
    assert terms["target_expert"].item() == pytest.approx(1.5) and terms["target_agent"].item() == pytest.approx(1.0)
