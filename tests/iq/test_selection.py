"""Choosing a checkpoint on held-out demo transitions, without an env."""

from __future__ import annotations

import numpy as np
import pytest
import torch as th

from sb3_iq import IQLearn
from sb3_iq.common.selection import DemoLikelihoodCallback, demo_log_likelihood

TINY = dict(net_arch=[16, 16])


def test_likelihood_by_hand_for_discrete_actions(cartpole_demos):
    model = IQLearn("MlpPolicy", "CartPole-v1", expert_data=cartpole_demos, online=False, ent_coef=0.5, policy_kwargs=TINY)
    result = demo_log_likelihood(model, cartpole_demos)
    with th.no_grad():
        q = model.policy.q_values(th.as_tensor(np.array(cartpole_demos.obs)))
    log_pi = th.log_softmax(q / 0.5, dim=1).numpy()
    acts = np.asarray(cartpole_demos.acts)
    assert result["log_likelihood"] == pytest.approx(float(log_pi[np.arange(len(acts)), acts].mean()), rel=1e-5)
    assert result["accuracy"] == pytest.approx(float((q.argmax(dim=1).numpy() == acts).mean()))


def test_likelihood_of_continuous_actions_is_finite_at_the_bounds(pendulum_demos):
    model = IQLearn("MlpPolicy", "Pendulum-v1", expert_data=pendulum_demos, policy_kwargs=TINY)
    at_bounds = pendulum_demos.from_transitions(
        np.asarray(pendulum_demos.obs)[:4],
        np.array([[-2.0], [2.0], [2.0], [0.0]], dtype=np.float32),  # Pendulum's torque bounds, where atanh is infinite
        np.asarray(pendulum_demos.next_obs)[:4],
        [False] * 4,
        [False, False, False, True],
    )
    assert np.isfinite(demo_log_likelihood(model, at_bounds)["log_likelihood"])


@pytest.mark.parametrize("env_id, demos_name", [("CartPole-v1", "cartpole_demos"), ("Pendulum-v1", "pendulum_demos")])
def test_the_callback_keeps_the_best_parameters(env_id, demos_name, request, tmp_path):
    demos = request.getfixturevalue(demos_name)
    train, holdout = demos.split(0.25, seed=0)
    model = IQLearn("MlpPolicy", env_id, expert_data=train, online=False, batch_size=8, policy_kwargs=dict(TINY), seed=0)
    callback = DemoLikelihoodCallback(holdout, eval_freq=20, best_model_save_path=tmp_path)
    model.learn(100, callback=callback)
    steps = [step for step, _ in callback.history]
    assert steps == [20, 40, 60, 80, 100]
    best = max(callback.history, key=lambda item: item[1])
    assert callback.best_step == best[0] and callback.best_log_likelihood == best[1]
    callback.load_best()
    assert demo_log_likelihood(model, holdout)["log_likelihood"] == pytest.approx(best[1], rel=1e-6)
    assert (tmp_path / "best_model.zip").is_file()
