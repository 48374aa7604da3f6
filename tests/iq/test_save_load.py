"""Save / load round trips: same greedy actions, no demonstrations in the zip, training goes on."""

from __future__ import annotations

import zipfile

import numpy as np
import pytest
import torch as th

from sb3_iq import IQLearn, IQLearnSAC, IQLearnSoftQ

TINY = dict(net_arch=[16, 16])


@pytest.mark.parametrize(
    "env_id, demos_name, variant",
    [("CartPole-v1", "cartpole_demos", IQLearnSoftQ), ("Pendulum-v1", "pendulum_demos", IQLearnSAC)],
)
@pytest.mark.parametrize("ent_coef", [0.01, "auto"])
def test_round_trip(env_id, demos_name, variant, ent_coef, request, tmp_path):
    demos = request.getfixturevalue(demos_name)
    model = IQLearn(
        "MlpPolicy", env_id, expert_data=demos, batch_size=8, learning_starts=20, policy_kwargs=TINY, ent_coef=ent_coef, seed=0
    )
    model.learn(60)
    path = tmp_path / "model.zip"
    model.save(path)

    # The demonstrations are not pickled into the zip.
    with zipfile.ZipFile(path) as archive:
        data = archive.read("data").decode()
    assert "expert_data" not in data and "expert_buffer" not in data

    loaded = IQLearn.load(path)  # no env, no demos: enough to predict
    assert type(loaded) is variant
    assert loaded.expert_buffer is None and loaded.replay_buffer is None
    obs = np.array(demos.obs[:16])
    expected, _ = model.predict(obs, deterministic=True)
    actual, _ = loaded.predict(obs, deterministic=True)
    np.testing.assert_array_equal(actual, expected)
    for key, value in model.policy.state_dict().items():
        assert th.equal(value, loaded.policy.state_dict()[key]), key
    if ent_coef == "auto":
        assert th.allclose(model.log_ent_coef, loaded.log_ent_coef)

    # Given the demos and an env again, it goes on training from where it was.
    loaded = IQLearn.load(path, env=model.get_env(), expert_data=demos)
    updates = loaded._n_updates
    loaded.learn(30, reset_num_timesteps=False)
    assert loaded._n_updates > updates


def test_variant_class_loads_itself(cartpole_demos, tmp_path):
    model = IQLearn("MlpPolicy", "CartPole-v1", expert_data=cartpole_demos, online=False, policy_kwargs=TINY)
    model.learn(5)
    model.save(tmp_path / "m")
    assert type(IQLearnSoftQ.load(tmp_path / "m")) is IQLearnSoftQ
    assert IQLearn.load(tmp_path / "m").online is False


def test_soft_q_temperature_is_saved(cartpole_demos, tmp_path):
    model = IQLearn("MlpPolicy", "CartPole-v1", expert_data=cartpole_demos, ent_coef=0.37, policy_kwargs=TINY)
    model.save(tmp_path / "m")
    loaded = IQLearn.load(tmp_path / "m")
    assert float(loaded.policy.temperature) == pytest.approx(0.37)
