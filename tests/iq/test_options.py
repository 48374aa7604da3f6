"""The options that keep a final policy stable: a learned absorbing value, clipped targets, an averaged policy."""

from __future__ import annotations

import re

import gymnasium as gym
import numpy as np
import pytest
import torch as th

from sb3_iq import IQLearn
from sb3_iq.iq import losses
from sb3_iq.iq.base import _Batch
from sb3_iq.iq.policies import terminal_value_of
from tests.iq.demos import random_demos

TINY = dict(net_arch=[16, 16])


def t(*values: float) -> th.Tensor:
    return th.tensor(values, dtype=th.float32)


# ------------------------------------------------------------------ the pure functions, by hand


def test_with_absorbing_rows_adds_one_row_per_termination_in_its_source():
    rewards, diffs = t(1.0, 2.0, 3.0, 4.0), t(0.1, 0.2, 0.3, 0.4)
    is_expert = th.tensor([True, True, False, False])
    terminated = t(0.0, 1.0, 1.0, 1.0)
    v_a = th.tensor([2.0], requires_grad=True)
    out_r, out_d, out_e = losses.with_absorbing_rows(rewards, diffs, is_expert, terminated, v_a, gamma=0.9)
    # (1 - 0.9) * 2 = 0.2 for each absorbing row: one expert (after row 1), two agent (after rows 2, 3)
    np.testing.assert_allclose(out_r.detach().numpy(), [1, 2, 3, 4, 0.2, 0.2, 0.2], rtol=1e-6)
    np.testing.assert_allclose(out_d.detach().numpy(), [0.1, 0.2, 0.3, 0.4, 0.2, 0.2, 0.2], rtol=1e-6)
    assert out_e.tolist() == [True, True, False, False, True, False, False]
    (grad,) = th.autograd.grad(out_r.sum(), v_a)
    assert grad.item() == pytest.approx(3 * 0.1)
    same = losses.with_absorbing_rows(rewards, diffs, is_expert, th.zeros(4), v_a, gamma=0.9)
    assert same[0] is rewards and same[2] is is_expert


def test_reward_bounds():
    assert losses.reward_bound("chi2", 0.5, regularised_on_agent=True) == 2.0  # LS-IQ's 1/c with c = 0.5
    assert losses.reward_bound("chi2", 0.5, regularised_on_agent=False) == 1.0
    assert losses.reward_bound("tv", 0.5, regularised_on_agent=True) == 0.5
    with pytest.raises(ValueError, match="no reward bound is known for divergence='js'"):
        losses.reward_bound("js", 0.5, True)
    # the divergences the online soft-Q default clips for are exactly those with a bound
    for divergence in losses.DIVERGENCES:
        if divergence in losses.REWARD_BOUNDED_DIVERGENCES:
            assert losses.reward_bound(divergence, 0.5, True) > 0
        else:
            with pytest.raises(ValueError, match="no reward bound is known"):
                losses.reward_bound(divergence, 0.5, True)


# ------------------------------------------------------------------ the objective with the options


def objective_of(model: IQLearn, **kwargs):
    q_sa, values, next_values = t(1.0, 0.5, 0.0, -1.0), t(2.0, 1.0, 0.5, 0.0), t(100.0, -50.0, 3.0, 1.0)
    terminated = t(0.0, 1.0, 0.0, 1.0)
    batch = _Batch(th.zeros(4, 4), th.zeros(4, 1), th.zeros(4, 4), terminated, n_expert=2)
    return model._critic_objective(q_sa, values, next_values, batch, None, **kwargs)


def test_target_clip_clips_the_bootstrapped_values(cartpole_demos):
    model = IQLearn("MlpPolicy", "CartPole-v1", expert_data=cartpole_demos, target_clip=10.0, gamma=0.5, policy_kwargs=TINY)
    terms = objective_of(model)
    # expert rows: r = 1 - 0.5 * clip(100) = 1 - 5 = -4 and 0.5 (terminal: V(s') = 0); agent rows: 0 - 1.5, -1 (terminal)
    assert terms["reward_expert"].item() == pytest.approx((-4.0 + 0.5) / 2)
    assert terms["reward_agent"].item() == pytest.approx((-1.5 - 1.0) / 2)
    auto = IQLearn("MlpPolicy", "CartPole-v1", expert_data=cartpole_demos, target_clip="auto", policy_kwargs=TINY)
    # chi^2 on both sources online: (4 * 0.5 + 0.01 log 2) / (1 - 0.99)
    assert auto._target_clip_bound() == pytest.approx((2.0 + 0.01 * np.log(2)) / 0.01)


def test_learned_terminal_value_replaces_zero_after_a_termination(cartpole_demos):
    model = IQLearn(
        "MlpPolicy",
        "CartPole-v1",
        expert_data=cartpole_demos,
        terminal_value="learned",
        target_clip="none",  # V(s') = 100 below: unclipped
        gamma=0.5,
        policy_kwargs=TINY,
    )
    v_a = th.tensor([4.0], requires_grad=True)
    terms = objective_of(model, terminal_value=v_a)
    # expert rows: 1 - 0.5 * 100 = -49, 0.5 - 0.5 * 4 = -1.5, and one absorbing row (1 - 0.5) * 4 = 2
    assert terms["reward_expert"].item() == pytest.approx((-49.0 - 1.5 + 2.0) / 3)
    assert terms["terminal_value"].item() == 4.0
    (grad,) = th.autograd.grad(terms["loss"], v_a)
    assert grad.item() != 0.0


def test_bounds_terminal_value_is_the_largest_value_after_the_expert_s_terminations_and_the_smallest_after_the_agent_s(
    cartpole_demos,
):
    model = IQLearn("MlpPolicy", "CartPole-v1", expert_data=cartpole_demos, terminal_value="bounds", target_clip="none",
                    value_term="mixture", gamma=0.5, policy_kwargs=TINY)  # fmt: skip
    # chi^2 on both sources online: r_max = 4 * 0.5 = 2, so V after a termination is +-2 / (1 - 0.5) = +-4
    terms = objective_of(model)
    # expert rows: 1 - 0.5 * 100 = -49 and 0.5 - 0.5 * 4 = -1.5; agent rows: 0 - 0.5 * 3 = -1.5 and -1 + 0.5 * 4 = 1
    assert terms["reward_expert"].item() == pytest.approx((-49.0 - 1.5) / 2)
    assert terms["reward_agent"].item() == pytest.approx((-1.5 + 1.0) / 2)
    # the value term over the mixture: V(s) - gamma V(s') = 2 - 50, 1 - 2, 0.5 - 1.5, 0 + 2; no absorbing rows are added
    assert terms["value_loss"].item() == pytest.approx((-48.0 - 1.0 - 1.0 + 2.0) / 4)
    assert "terminal_value" not in terms and model.absorbing_reward() == 0.0


def test_failure_terminal_value_is_the_smallest_value_after_every_termination(cartpole_demos):
    model = IQLearn("MlpPolicy", "CartPole-v1", expert_data=cartpole_demos, terminal_value="failure", target_clip="none",
                    value_term="mixture", gamma=0.5, policy_kwargs=TINY)  # fmt: skip
    # as above, V = -4 after a termination, now the expert's (row 1) too: 0.5 - 0.5 * (-4) = 2.5
    terms = objective_of(model)
    assert terms["reward_expert"].item() == pytest.approx((-49.0 + 2.5) / 2)
    assert terms["reward_agent"].item() == pytest.approx((-1.5 + 1.0) / 2)
    # V(s) - gamma V(s') = 2 - 50, 1 + 2, 0.5 - 1.5, 0 + 2
    assert terms["value_loss"].item() == pytest.approx((-48.0 + 3.0 - 1.0 + 2.0) / 4)
    assert "terminal_value" not in terms and model.absorbing_reward() == 0.0


def test_failure_and_bounds_terminal_values_agree_where_the_demos_end_in_no_termination(cartpole_demos):
    q_sa, values, next_values = t(1.0, 0.5, 0.0, -1.0), t(2.0, 1.0, 0.5, 0.0), t(100.0, -50.0, 3.0, 1.0)
    batch = _Batch(th.zeros(4, 4), th.zeros(4, 1), th.zeros(4, 4), t(0.0, 0.0, 1.0, 1.0), n_expert=2)  # agent rows end
    terms = {}
    for terminal_value in ("bounds", "failure"):
        model = IQLearn("MlpPolicy", "CartPole-v1", expert_data=cartpole_demos, terminal_value=terminal_value,
                        target_clip="none", value_term="mixture", gamma=0.5, policy_kwargs=TINY)  # fmt: skip
        terms[terminal_value] = model._critic_objective(q_sa, values, next_values, batch, None)
    for name, value in terms["bounds"].items():
        assert terms["failure"][name].item() == pytest.approx(value.item()), name


@pytest.mark.parametrize("terminal_value", ["bounds", "failure"])
@pytest.mark.parametrize("discrete", [True, False], ids=["soft_q", "sac"])
def test_bounds_terminal_value_trains_online_and_recovers_rewards_with_zero_after_a_termination(
    discrete, terminal_value, cartpole_demos
):
    env_id = "CartPole-v1" if discrete else "InvertedPendulum-v5"
    demos = cartpole_demos if discrete else random_demos(gym.make(env_id, max_episode_steps=50))
    model = IQLearn("MlpPolicy", env_id, expert_data=demos, terminal_value=terminal_value, learning_starts=32,
                    batch_size=8, policy_kwargs=TINY, seed=0)  # fmt: skip
    model.learn(96)
    assert np.isfinite(model.logger.name_to_value["train/loss"])
    obs, acts, next_obs = demos.obs[:4], demos.acts[:4], demos.next_obs[:4]
    ended = model.recover_reward(obs, acts, next_obs, np.ones(4, dtype=bool))
    model.terminal_value = "zero"
    np.testing.assert_allclose(ended, model.recover_reward(obs, acts, next_obs, np.ones(4, dtype=bool)))


@pytest.mark.parametrize("terminal_value", ["bounds", "failure"])
def test_bounds_terminal_value_needs_a_reward_bound_and_gamma_below_one(terminal_value, cartpole_demos):
    kwargs = dict(expert_data=cartpole_demos, terminal_value=terminal_value)
    with pytest.raises(ValueError, match="needs gamma < 1"):
        IQLearn("MlpPolicy", "CartPole-v1", gamma=1.0, target_clip="none", **kwargs)
    with pytest.raises(ValueError, match="divergence='js'"):
        IQLearn("MlpPolicy", "CartPole-v1", divergence="js", target_clip="none", **kwargs)
    with pytest.raises(ValueError, match="'bounds'"):
        IQLearn("MlpPolicy", "CartPole-v1", expert_data=cartpole_demos, terminal_value="bound")


@pytest.mark.parametrize("weight", [1.0, 0.25])
def test_the_absorbing_chi2_weight_moves_the_absorbing_rewards_optimum(weight, cartpole_demos):
    # Only the agent's rows end (rows 2, 3), and the bootstrap after them is fixed, so V_a reaches the loss through the
    # two absorbing rows alone. Over the 6 rows, with r_a = (1 - gamma) V_a: chi^2 2 w r_a^2 / (4 alpha) / 6 and the
    # mixture value term 2 r_a / 6, stationary at r_a = -2 alpha / w; with alpha = 0.5, gamma = 0.5: V_a = -2 / w.
    model = IQLearn(
        "MlpPolicy", "CartPole-v1", expert_data=cartpole_demos, online=True, gamma=0.5, absorbing_chi2_weight=weight,
        policy_kwargs=TINY,
    )  # fmt: skip
    assert model.terminal_value == "learned" and model.value_term == "mixture" and model._chi2_covers_agent()
    q_sa, values, next_values = t(1.0, 0.5, 0.0, -1.0), t(2.0, 1.0, 0.5, 0.0), t(100.0, -50.0, 3.0, 1.0)
    batch = _Batch(th.zeros(4, 4), th.zeros(4, 1), th.zeros(4, 4), t(0.0, 0.0, 1.0, 1.0), n_expert=2)

    def gradient_at(v: float) -> float:
        v_a = th.tensor([v], requires_grad=True)
        terms = model._critic_objective(q_sa, values, next_values, batch, None, v_a, th.tensor([3.0]))
        (grad,) = th.autograd.grad(terms["loss"], v_a)
        return grad.item()

    optimum = -2.0 / weight
    assert gradient_at(optimum) == pytest.approx(0.0, abs=1e-6)
    assert gradient_at(optimum - 1.0) < 0.0 < gradient_at(optimum + 1.0)


def test_the_absorbing_chi2_weight_is_checked(cartpole_demos):
    with pytest.raises(ValueError, match=r"absorbing_chi2_weight must be a number > 0, got 0\.0"):
        IQLearn("MlpPolicy", "CartPole-v1", expert_data=cartpole_demos, online=True, absorbing_chi2_weight=0.0)
    with pytest.raises(ValueError, match="needs terminal_value='learned' and divergence='chi2', got terminal_value='zero'"):
        IQLearn("MlpPolicy", "CartPole-v1", expert_data=cartpole_demos, online=False, absorbing_chi2_weight=0.5)
    with pytest.raises(ValueError, match="divergence='js'"):
        IQLearn(
            "MlpPolicy", "CartPole-v1", expert_data=cartpole_demos, online=True, divergence="js", absorbing_chi2_weight=0.5
        )


@pytest.mark.parametrize("online", [True, False], ids=["online", "offline"])
@pytest.mark.parametrize("discrete", [True, False], ids=["soft_q", "sac"])
def test_all_options_train_save_and_load(online, discrete, cartpole_demos, pendulum_demos, tmp_path):
    env_id = "CartPole-v1" if discrete else "Pendulum-v1"
    model = IQLearn(
        "MlpPolicy",
        env_id,
        expert_data=cartpole_demos if discrete else pendulum_demos,
        online=online,
        terminal_value="learned",
        target_clip="auto",
        averaged_policy_tau=0.05,
        offline_warmup_steps=5 if online else 0,
        expert_obs_noise=0.1,
        batch_size=8,
        learning_starts=20,
        buffer_size=500,
        policy_kwargs=dict(TINY),
        seed=0,
    )
    model.learn(60)
    # online: the warm-up's 5 updates, then one per env step from learning_starts on
    assert model._n_updates == (5 + 60 - 20 if online else 60)
    assert np.isfinite(model.logger.name_to_value["train/loss"])
    model.save(tmp_path / "m")
    loaded = IQLearn.load(tmp_path / "m.zip")
    obs = np.asarray((cartpole_demos if discrete else pendulum_demos).obs[:16])
    np.testing.assert_array_equal(model.predict(obs, deterministic=True)[0], loaded.predict(obs, deterministic=True)[0])
    for key, value in model.policy.state_dict().items():
        assert th.equal(value, loaded.policy.state_dict()[key]), key


def test_the_terminal_value_is_learned_from_terminations():
    # Random CartPole episodes fall within a few steps: every demo ends in a termination
    env = gym.make("CartPole-v1", max_episode_steps=100)
    demos = random_demos(env, n_episodes=5)
    assert demos.terminated.sum() == 5
    # Without a target network: offline, with expert rows only, V_a is then reached through V(s') of the terminal
    # transitions. With one (the offline default) only the absorbing rows' chi^2 term reaches it, and 0 is its fixed point.
    model = IQLearn(
        "MlpPolicy",
        env,
        expert_data=demos,
        online=False,
        terminal_value="learned",
        use_target_network=False,
        batch_size=16,
        policy_kwargs=TINY,
        seed=0,
    )
    before = terminal_value_of(model.q_net, model.gamma).item()
    model.learn(300)
    after = terminal_value_of(model.q_net, model.gamma).item()
    assert before == 0.0 and after != 0.0
    # recover_reward uses it after a termination: r = Q(s, a) - gamma V_a
    rows = np.flatnonzero(demos.terminated)
    r = model.recover_reward(demos.obs[rows], demos.acts[rows], demos.next_obs[rows], demos.terminated[rows])
    q = model.policy.q_values(th.as_tensor(np.asarray(demos.obs[rows]))).gather(
        1, th.as_tensor(demos.acts[rows]).long()[:, None]
    )
    np.testing.assert_allclose(r, (q.flatten() - model.gamma * after).detach().numpy(), rtol=1e-5)


@pytest.mark.parametrize("discrete", [True, False], ids=["soft_q", "sac"])
def test_the_averaged_policy_acts_and_trails_the_trained_one(discrete, cartpole_demos, pendulum_demos):
    demos = cartpole_demos if discrete else pendulum_demos
    env_id = "CartPole-v1" if discrete else "Pendulum-v1"
    model = IQLearn(
        "MlpPolicy", env_id, expert_data=demos, online=False, averaged_policy_tau=0.1, batch_size=8, policy_kwargs=TINY, seed=0
    )
    trained = model.policy.q_net if discrete else model.policy.actor
    average = model.policy.q_net_average if discrete else model.policy.actor_average
    assert average is not None
    model.learn(40)
    # the average differs from the trained network, and is what predict() uses
    assert any(not th.equal(a, b) for a, b in zip(trained.parameters(), average.parameters(), strict=True))
    obs = th.as_tensor(np.array(demos.obs[:32]), dtype=th.float32)
    with th.no_grad():
        expected = average(obs).argmax(dim=1) if discrete else average(obs, deterministic=True)
    actions, _ = model.predict(np.asarray(demos.obs[:32]), deterministic=True)
    if discrete:
        np.testing.assert_array_equal(actions, expected.numpy())
    else:
        np.testing.assert_allclose(actions, model.policy.unscale_action(expected.numpy()), rtol=1e-5)
    # with tau = 1 the average is the trained network after every step
    copy = IQLearn(
        "MlpPolicy", env_id, expert_data=demos, online=False, averaged_policy_tau=1.0, batch_size=8, policy_kwargs=TINY
    )
    copy.learn(5)
    trained = copy.policy.q_net if discrete else copy.policy.actor
    average = copy.policy.q_net_average if discrete else copy.policy.actor_average
    assert average is not None
    assert all(th.equal(a, b) for a, b in zip(trained.parameters(), average.parameters(), strict=True))


@pytest.mark.parametrize("discrete", [True, False], ids=["soft_q", "sac"])
def test_a_saved_model_acts_with_its_averaged_policy_once_loaded(discrete, cartpole_demos, pendulum_demos, tmp_path):
    # RL Zoo's enjoy and evaluate_policy act with a loaded model: it must act with the average, not the trained network
    demos = cartpole_demos if discrete else pendulum_demos
    env_id = "CartPole-v1" if discrete else "Pendulum-v1"
    model = IQLearn(
        "MlpPolicy", env_id, expert_data=demos, online=False, averaged_policy_tau=0.1, batch_size=8, policy_kwargs=TINY, seed=0
    )
    model.learn(40)
    model.save(tmp_path / "model")
    loaded = IQLearn.load(tmp_path / "model")
    assert loaded.averaged_policy_tau == 0.1
    average = loaded.policy.q_net_average if discrete else loaded.policy.actor_average
    saved = model.policy.q_net_average if discrete else model.policy.actor_average
    assert average is not None and saved is not None
    assert all(th.equal(a, b) for a, b in zip(saved.parameters(), average.parameters(), strict=True))
    obs = np.asarray(demos.obs[:32])
    np.testing.assert_allclose(loaded.predict(obs, deterministic=True)[0], model.predict(obs, deterministic=True)[0])


def test_option_values_are_checked(cartpole_demos):
    with pytest.raises(ValueError, match="terminal_value must be 'zero', 'learned', 'soft', 'bounds' or 'failure'"):
        IQLearn("MlpPolicy", "CartPole-v1", expert_data=cartpole_demos, terminal_value="one")
    with pytest.raises(ValueError, match="target_clip must be a number > 0"):
        IQLearn("MlpPolicy", "CartPole-v1", expert_data=cartpole_demos, target_clip=-1.0)
    with pytest.raises(ValueError, match="no reward bound is known"):
        IQLearn("MlpPolicy", "CartPole-v1", expert_data=cartpole_demos, target_clip="auto", divergence="js")
    with pytest.raises(ValueError, match=r"averaged_policy_tau must be in \(0, 1\]"):
        IQLearn("MlpPolicy", "CartPole-v1", expert_data=cartpole_demos, averaged_policy_tau=0.0)


def test_weight_decay_defaults_and_reaches_the_optimiser(cartpole_demos, pendulum_demos):
    offline = IQLearn("MlpPolicy", "CartPole-v1", expert_data=cartpole_demos, online=False, policy_kwargs=TINY)
    assert offline.weight_decay == 1e-4 and offline.policy.optimizer.defaults["weight_decay"] == 1e-4
    online = IQLearn("MlpPolicy", "CartPole-v1", expert_data=cartpole_demos, policy_kwargs=TINY)
    assert online.weight_decay == 0.0 and online.policy.optimizer.defaults["weight_decay"] == 0.0
    sac = IQLearn("MlpPolicy", "Pendulum-v1", expert_data=pendulum_demos, weight_decay=1e-3, policy_kwargs=TINY)
    for optimizer in (sac.actor.optimizer, sac.critic.optimizer):
        assert optimizer.defaults["weight_decay"] == 1e-3
    # policy_kwargs' own optimizer_kwargs are kept, and their weight decay is used when the argument is not given
    given = dict(TINY, optimizer_kwargs=dict(weight_decay=0.0, eps=1e-5))
    model = IQLearn("MlpPolicy", "CartPole-v1", expert_data=cartpole_demos, online=False, policy_kwargs=given)
    assert model.weight_decay == 0.0 and model.policy.optimizer.defaults["eps"] == 1e-5
    assert given == dict(TINY, optimizer_kwargs=dict(weight_decay=0.0, eps=1e-5))  # the caller's dict is unchanged


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(weight_decay=-1.0), "weight_decay must be a number >= 0"),
        (dict(weight_decay=1e-3, policy_kwargs=dict(optimizer_kwargs=dict(weight_decay=1e-4))), "disagree"),
    ],
)
def test_bad_weight_decay_is_named(kwargs, match, cartpole_demos):
    with pytest.raises(ValueError, match=match):
        IQLearn("MlpPolicy", "CartPole-v1", expert_data=cartpole_demos, online=False, **kwargs)


def test_weight_decay_survives_save_and_load(cartpole_demos, tmp_path):
    model = IQLearn(
        "MlpPolicy", "CartPole-v1", expert_data=cartpole_demos, online=False, weight_decay=3e-4, policy_kwargs=TINY
    )
    model.save(tmp_path / "model.zip")
    loaded = IQLearn.load(tmp_path / "model.zip")
    assert loaded.weight_decay == 3e-4 and loaded.policy.optimizer.defaults["weight_decay"] == 3e-4


@pytest.mark.parametrize("discrete", [True, False], ids=["soft_q", "sac"])
def test_soft_terminal_value_is_the_absorbing_states_soft_value(discrete, cartpole_demos, pendulum_demos):
    demos = cartpole_demos if discrete else pendulum_demos
    env_id = "CartPole-v1" if discrete else "Pendulum-v1"
    model = IQLearn(
        "MlpPolicy", env_id, expert_data=demos, online=False, terminal_value="soft", batch_size=8, policy_kwargs=TINY, seed=0
    )
    model.learn(20)
    assert np.isfinite(model.logger.name_to_value["train/loss"])
    # alpha H_max / (1 - gamma): for CartPole 0.01 log 2 / 0.01; for Pendulum's one squashed action 0.01 log 2 / 0.01
    expected = 0.01 * np.log(2) / (1 - 0.99)
    assert model._soft_absorbing_value() == pytest.approx(expected)
    obs, acts, next_obs = demos.obs[:4], demos.acts[:4], demos.next_obs[:4]
    ended = model.recover_reward(obs, acts, next_obs, np.ones(4, dtype=bool))
    # r = Q(s, a) - gamma V(s'): after a termination V(s') is that constant, where "zero" takes 0
    model.terminal_value = "zero"
    ended_zero = model.recover_reward(obs, acts, next_obs, np.ones(4, dtype=bool))
    np.testing.assert_allclose(ended_zero - ended, model.gamma * expected, rtol=1e-5)


def test_soft_terminal_value_needs_gamma_below_one(cartpole_demos):
    with pytest.raises(ValueError, match="needs gamma < 1"):
        IQLearn("MlpPolicy", "CartPole-v1", expert_data=cartpole_demos, online=False, terminal_value="soft", gamma=1.0)


def test_the_learned_terminal_value_is_the_absorbing_reward_over_one_minus_gamma():
    # Adam moves a parameter by about its learning rate per step: the parameter is the absorbing state's reward
    # (1 - gamma) V_a, on the implicit rewards' scale, so that V_a itself moves at the pace of the Q-values.
    env = gym.make("CartPole-v1")
    model = IQLearn("MlpPolicy", env, expert_data=random_demos(env, n_episodes=2), online=True, gamma=0.9,
                    terminal_value="learned", policy_kwargs=TINY, seed=0)  # fmt: skip
    with th.no_grad():
        model.q_net.absorbing_reward.fill_(0.5)
    assert terminal_value_of(model.q_net, model.gamma).item() == pytest.approx(5.0)
    with pytest.raises(ValueError, match="needs gamma < 1"):
        IQLearn("MlpPolicy", env, expert_data=random_demos(env, n_episodes=2), gamma=1.0, terminal_value="learned")


def test_the_terminal_value_defaults_to_learned_online_only(cartpole_demos, pendulum_demos):
    from sb3_iq import SQIL

    cartpole, pendulum = gym.make("CartPole-v1"), gym.make("Pendulum-v1")
    kwargs = dict(policy_kwargs=TINY, learning_starts=0)
    assert IQLearn("MlpPolicy", cartpole, expert_data=cartpole_demos, online=True, **kwargs).terminal_value == "learned"
    offline = IQLearn("MlpPolicy", cartpole, expert_data=cartpole_demos, online=False, policy_kwargs=TINY)
    assert offline.terminal_value == "zero"
    assert IQLearn("MlpPolicy", pendulum, expert_data=pendulum_demos, online=True, **kwargs).terminal_value == "learned"
    offline = IQLearn("MlpPolicy", pendulum, expert_data=pendulum_demos, online=False, policy_kwargs=TINY)
    assert offline.terminal_value == "zero"
    # SQIL's own targets stop at a termination
    assert SQIL("MlpPolicy", cartpole, expert_data=cartpole_demos, **kwargs).terminal_value == "zero"
    assert SQIL("MlpPolicy", pendulum, expert_data=pendulum_demos, **kwargs).terminal_value == "zero"
    chosen = IQLearn("MlpPolicy", cartpole, expert_data=cartpole_demos, online=True, terminal_value="zero", **kwargs)
    assert chosen.terminal_value == "zero"


def test_the_target_clip_defaults_to_auto_online_for_discrete_actions_only(cartpole_demos, pendulum_demos, tmp_path):
    from sb3_iq import SQIL

    cartpole, pendulum = gym.make("CartPole-v1"), gym.make("Pendulum-v1")
    kwargs = dict(policy_kwargs=TINY, learning_starts=0)
    online = IQLearn("MlpPolicy", cartpole, expert_data=cartpole_demos, **kwargs)
    assert online.target_clip == "auto"
    assert online._target_clip_bound() == pytest.approx((2.0 + 0.01 * np.log(2)) / 0.01)
    assert IQLearn("MlpPolicy", cartpole, expert_data=cartpole_demos, divergence="tv", **kwargs).target_clip == "auto"
    # a divergence that bounds no reward gets no clip rather than an error
    assert IQLearn("MlpPolicy", cartpole, expert_data=cartpole_demos, divergence="js", **kwargs).target_clip is None
    offline = IQLearn("MlpPolicy", cartpole, expert_data=cartpole_demos, online=False, policy_kwargs=TINY)
    assert offline.target_clip is None and offline._target_clip_bound() is None
    assert IQLearn("MlpPolicy", pendulum, expert_data=pendulum_demos, **kwargs).target_clip is None
    assert SQIL("MlpPolicy", cartpole, expert_data=cartpole_demos, **kwargs).target_clip is None
    unclipped = IQLearn("MlpPolicy", cartpole, expert_data=cartpole_demos, target_clip="none", **kwargs)
    assert unclipped.target_clip is None and unclipped._target_clip_bound() is None
    assert IQLearn("MlpPolicy", cartpole, expert_data=cartpole_demos, target_clip=5.0, **kwargs)._target_clip_bound() == 5.0
    # a saved model keeps what it resolved to, whatever today's default
    unclipped.save(tmp_path / "unclipped.zip")
    assert IQLearn.load(tmp_path / "unclipped.zip", env=cartpole).target_clip is None
    online.save(tmp_path / "online.zip")
    assert IQLearn.load(tmp_path / "online.zip", env=cartpole).target_clip == "auto"


def test_without_terminations_the_learned_terminal_value_changes_nothing(pendulum_demos):
    # Pendulum's episodes only time out: the absorbing state is never entered, so its parameter gets no gradient and the
    # run is the one V = 0 gives, update for update (the Pendulum benchmarks hold under either default).
    def trained(terminal_value: str) -> IQLearn:
        model = IQLearn("MlpPolicy", "Pendulum-v1", expert_data=pendulum_demos, online=True, terminal_value=terminal_value,
                        policy_kwargs=TINY, learning_starts=50, batch_size=16, seed=3)  # fmt: skip
        return model.learn(150)

    learned, zero = trained("learned"), trained("zero")
    learned_state, zero_state = learned.policy.state_dict(), zero.policy.state_dict()
    absorbing = {key for key in learned_state if key.endswith("absorbing_reward")}
    assert absorbing and not any(key.endswith("absorbing_reward") for key in zero_state)
    assert all(float(learned_state[key].abs().max()) == 0.0 for key in absorbing)
    assert set(learned_state) - absorbing == set(zero_state)
    for key, value in zero_state.items():
        assert th.equal(learned_state[key], value), key


class _PoleAngleRule:
    """A CartPole expert that pushes towards the side the pole leans to: a rule a tiny network fits quickly."""

    def predict(self, obs, state=None, episode_start=None, deterministic=False):
        return (np.asarray(obs)[:, 2] > 0).astype(np.int64), None


def _demo_accuracy(model, demos) -> float:
    actions, _ = model.predict(demos.obs, deterministic=True)
    return float(np.mean(actions == demos.acts))


def test_the_offline_warmup_imitates_the_demos_before_the_first_env_step(tmp_path):
    from sb3_iq import ExpertData

    env = gym.make("CartPole-v1", max_episode_steps=50)
    demos = ExpertData.collect(_PoleAngleRule(), env, 4, seed=0)
    kwargs = dict(policy_kwargs=TINY, learning_rate=1e-3, learning_starts=1000, seed=0)
    warmed = IQLearn("MlpPolicy", env, expert_data=demos, offline_warmup_steps=400, **kwargs)
    cold = IQLearn("MlpPolicy", env, expert_data=demos, **kwargs)
    seen_by_callback: list[int] = []
    # the callback's first call comes after the warm-up: all 400 updates are done before any env step
    warmed.learn(20, callback=lambda _locals, _globals: seen_by_callback.append(warmed._n_updates) or True)
    cold.learn(20)
    assert seen_by_callback[0] == 400 and warmed._n_updates == 400  # learning_starts: no online update yet
    assert cold._n_updates == 0
    assert _demo_accuracy(warmed, demos) >= 0.9 > _demo_accuracy(cold, demos) + 0.1
    # a trained model is not warmed up again when learning goes on, after loading too
    warmed.save(tmp_path / "warmed.zip")
    loaded = IQLearn.load(tmp_path / "warmed.zip", env=env)
    assert loaded.offline_warmup_steps == 400
    loaded.set_expert_data(demos)  # the demos are not saved with a model
    loaded.learn(10, reset_num_timesteps=False)
    assert loaded._n_updates == 400


def test_the_offline_warmup_is_checked(cartpole_demos):
    with pytest.raises(ValueError, match="offline_warmup_steps must be an integer >= 0, got -1"):
        IQLearn("MlpPolicy", "CartPole-v1", expert_data=cartpole_demos, offline_warmup_steps=-1)
    with pytest.raises(ValueError, match="offline_warmup_steps must be an integer >= 0, got True"):
        IQLearn("MlpPolicy", "CartPole-v1", expert_data=cartpole_demos, offline_warmup_steps=True)
    with pytest.raises(ValueError, match="offline, every step is such a step"):
        IQLearn("MlpPolicy", "CartPole-v1", expert_data=cartpole_demos, online=False, offline_warmup_steps=10)
    states = IQLearn(
        "MlpPolicy", "CartPole-v1", expert_data=cartpole_demos.without_actions(), offline_warmup_steps=10, policy_kwargs=TINY
    )
    with pytest.raises(ValueError, match="needs the demos' actions"):
        states.learn(10)


# ------------------------------------------------------------------ layer normalisation in the Q-networks


def _q_networks(model: IQLearn, discrete: bool) -> list[th.nn.Module]:
    policy = model.policy
    if discrete:
        return [policy.q_net.q_net, policy.q_net_target.q_net]
    return [*policy.critic.q_networks, *policy.critic_target.q_networks]


@pytest.mark.parametrize("discrete", [True, False], ids=["soft_q", "sac"])
def test_q_layer_norm_normalises_every_hidden_layer_of_the_q_networks_and_their_targets(
    discrete, cartpole_demos, pendulum_demos, tmp_path
):
    demos = cartpole_demos if discrete else pendulum_demos
    env_id = "CartPole-v1" if discrete else "Pendulum-v1"
    kwargs = dict(net_arch=[16, 16], q_layer_norm=True) | ({} if discrete else dict(n_critics=2))
    model = IQLearn("MlpPolicy", env_id, expert_data=demos, online=False, batch_size=8, policy_kwargs=kwargs, seed=0)
    networks = _q_networks(model, discrete)
    assert len(networks) == (2 if discrete else 4)
    for network in networks:
        kinds = [type(layer) for layer in network]
        # Linear, LayerNorm, activation, twice, then the output layer
        assert kinds.count(th.nn.LayerNorm) == 2 and kinds[1] is th.nn.LayerNorm and kinds[-1] is th.nn.Linear
    if not discrete:  # the actor stays SAC's
        assert not any(isinstance(layer, th.nn.LayerNorm) for layer in model.policy.actor.modules())
        # the critic's optimiser trains the normalised networks, not SB3's replaced ones
        optimised = {id(p) for group in model.critic.optimizer.param_groups for p in group["params"]}
        assert all(id(p) in optimised for p in model.critic.q_networks[0].parameters())
    model.learn(20)
    model.save(tmp_path / "model")
    loaded = IQLearn.load(tmp_path / "model")
    assert all(any(isinstance(m, th.nn.LayerNorm) for m in net.modules()) for net in _q_networks(loaded, discrete))
    obs = np.asarray(demos.obs[:16])
    np.testing.assert_allclose(loaded.predict(obs, deterministic=True)[0], model.predict(obs, deterministic=True)[0])


@pytest.mark.parametrize("discrete", [True, False], ids=["soft_q", "sac"])
def test_q_layer_norm_bounds_q_far_from_the_data(discrete, cartpole_demos, pendulum_demos):
    # With normalised features the output layer sees inputs of norm at most sqrt(width), so |Q| <= |w| sqrt(width) + |b|
    # wherever the network is asked, however far its input lies from the data; without, Q grows with the input.
    demos = cartpole_demos if discrete else pendulum_demos
    env_id = "CartPole-v1" if discrete else "Pendulum-v1"
    far = th.as_tensor(np.array(demos.obs[:8]), dtype=th.float32) * 1e4
    for layer_norm in (True, False):
        kwargs = dict(net_arch=[16, 16], q_layer_norm=layer_norm)
        model = IQLearn("MlpPolicy", env_id, expert_data=demos, online=False, policy_kwargs=kwargs, seed=0)
        with th.no_grad():
            if discrete:
                q = model.policy.q_values(far)
                last = model.policy.q_net.q_net[-1]
            else:
                actions = th.zeros(len(far), 1)
                q = model.policy.critic(far, actions)[0]
                last = model.policy.critic.q_networks[0][-1]
        bound = (last.weight.norm(dim=1) * np.sqrt(16) + last.bias.abs()).max().item()
        assert (q.abs().max().item() <= bound + 1e-4) is layer_norm


# ------------------------------------------------------------------ cloning in the actor's step (TD3+BC's form)


class _PendulumRule:
    """A Pendulum 'expert' whose action is a fixed function of the state: torque against the angular velocity."""

    def predict(self, obs, state=None, episode_start=None, deterministic=False):
        return np.clip(-np.asarray(obs)[:, 2:3], -2.0, 2.0).astype(np.float32), None


def _actor_error_on_demos(model: IQLearn, demos) -> float:
    actions, _ = model.predict(demos.obs, deterministic=True)
    return float(np.mean((actions - demos.acts) ** 2))


def test_actor_bc_weight_pulls_the_actor_to_the_demo_actions_and_is_saved(tmp_path):
    from sb3_iq import ExpertData

    def make_env() -> gym.Env:
        return gym.make("Pendulum-v1", max_episode_steps=50)

    demos = ExpertData.collect(_PendulumRule(), make_env(), 4, seed=0)
    kwargs = dict(policy_kwargs=TINY, learning_starts=50, batch_size=32, actor_learning_rate=3e-3, seed=0)
    # each built and trained in turn: a model seeds the global generators when it is built
    cloned = IQLearn("MlpPolicy", make_env(), expert_data=demos, actor_bc_weight=1.0, **kwargs).learn(300)
    plain = IQLearn("MlpPolicy", make_env(), expert_data=demos, **kwargs).learn(300)
    assert "train/actor_bc_loss" in cloned.logger.name_to_value
    assert "train/actor_bc_loss" not in plain.logger.name_to_value
    # the same seed, steps and env: only the cloning term differs (0.03 against 0.10 in squared torque when written;
    # below half of it on each of seeds 0-5)
    assert _actor_error_on_demos(cloned, demos) < 0.5 * _actor_error_on_demos(plain, demos)
    cloned.save(tmp_path / "cloned.zip")
    assert IQLearn.load(tmp_path / "cloned.zip").actor_bc_weight == 1.0


def test_actor_bc_weight_is_checked(cartpole_demos, pendulum_demos):
    for bad in (-0.1, True, float("nan"), "0.4"):
        with pytest.raises(ValueError, match=re.escape(f"actor_bc_weight must be a number >= 0, got {bad!r}")):
            IQLearn("MlpPolicy", "Pendulum-v1", expert_data=pendulum_demos, actor_bc_weight=bad)
    with pytest.raises(ValueError, match="with Discrete actions there is no actor"):
        IQLearn("MlpPolicy", "CartPole-v1", expert_data=cartpole_demos, actor_bc_weight=0.4)
    with pytest.raises(ValueError, match=r"actor_bc_weight=0\.4 clones the demos' actions, which state-only demos"):
        IQLearn("MlpPolicy", "Pendulum-v1", expert_data=pendulum_demos.without_actions(), actor_bc_weight=0.4)


def test_expert_obs_noise_perturbs_the_demo_half_of_each_batch_only_and_is_saved(cartpole_demos, tmp_path):
    kwargs = dict(expert_data=cartpole_demos, batch_size=32, learning_starts=10, buffer_size=200, policy_kwargs=TINY)
    model = IQLearn("MlpPolicy", "CartPole-v1", expert_obs_noise=0.3, seed=0, **kwargs)
    model.learn(20)  # fills the agent's buffer and takes a few steps
    np.random.seed(1)
    th.manual_seed(1)
    noisy = model._sample_batch(32)
    model.expert_obs_noise = 0.0
    np.random.seed(1)
    th.manual_seed(1)
    clean = model._sample_batch(32)
    # (2B, 4): the expert's rows first, then the agent's
    assert not th.allclose(noisy.observations[:32], clean.observations[:32])
    noise = noisy.observations[:32] - clean.observations[:32]
    th.testing.assert_close(noisy.next_observations[:32] - clean.next_observations[:32], noise)
    assert th.equal(noisy.observations[32:], clean.observations[32:]) and th.equal(noisy.actions, clean.actions)
    model.expert_obs_noise = 0.3
    model.save(tmp_path / "m.zip")
    assert IQLearn.load(tmp_path / "m.zip").expert_obs_noise == 0.3


def test_expert_obs_noise_changes_what_offline_training_learns(cartpole_demos):
    def trained(noise: float) -> dict[str, th.Tensor]:
        model = IQLearn(
            "MlpPolicy", "CartPole-v1", expert_data=cartpole_demos, online=False, expert_obs_noise=noise, batch_size=16,
            policy_kwargs=TINY, seed=0,
        )  # fmt: skip
        return model.learn(30).policy.state_dict()

    plain, again, noisy = trained(0.0), trained(0.0), trained(0.5)
    assert all(th.equal(plain[key], again[key]) for key in plain)
    assert not all(th.equal(plain[key], noisy[key]) for key in plain)


def test_expert_obs_noise_is_checked(cartpole_demos):
    for bad in (-0.1, True, float("inf"), "0.1"):
        with pytest.raises(ValueError, match=re.escape(f"expert_obs_noise must be a number >= 0, got {bad!r}")):
            IQLearn("MlpPolicy", "CartPole-v1", expert_data=cartpole_demos, expert_obs_noise=bad)
    dict_space = gym.spaces.Dict({"x": gym.spaces.Box(-1, 1, (4,))})
    with pytest.raises(ValueError, match=r"expert_obs_noise=0\.1 adds noise to flat Box observations.*Dict"):
        IQLearn(
            "MultiInputPolicy", None, observation_space=dict_space, action_space=gym.spaces.Discrete(2), online=False,
            expert_obs_noise=0.1, _init_setup_model=False,
        )  # fmt: skip


def test_policy_delay_steps_the_actor_on_every_kth_update_only_and_is_saved(tmp_path, pendulum_demos):
    kwargs = dict(policy_kwargs=TINY, learning_starts=20, batch_size=16, gradient_steps=3, averaged_policy_tau=0.5, seed=0)
    model = IQLearn("MlpPolicy", "Pendulum-v1", expert_data=pendulum_demos, policy_delay=2, **kwargs)
    steps = {"actor": 0, "critic": 0}

    def counting(name: str, step):
        def wrapped(*args, **kw):
            steps[name] += 1
            return step(*args, **kw)

        return wrapped

    model.actor.optimizer.step = counting("actor", model.actor.optimizer.step)
    model.critic.optimizer.step = counting("critic", model.critic.optimizer.step)
    model.learn(30)
    # updates 0, 2, 4, ... of the run move the actor: half of them, rounded up
    assert steps["critic"] == model._n_updates > 0
    assert steps["actor"] == (model._n_updates + 1) // 2
    # an odd update leaves the actor alone; the average still moves towards it, as after every update
    average_before = [p.detach().clone() for p in model.policy.actor_average.parameters()]
    actor_before = [p.detach().clone() for p in model.actor.parameters()]
    model._n_updates = 1
    model.train(gradient_steps=1, batch_size=16)
    assert all(th.equal(a, b) for a, b in zip(actor_before, model.actor.parameters(), strict=True))
    assert not all(th.equal(a, b) for a, b in zip(average_before, model.policy.actor_average.parameters(), strict=True))
    model.save(tmp_path / "delayed.zip")
    assert IQLearn.load(tmp_path / "delayed.zip").policy_delay == 2


def test_without_policy_delay_the_actor_steps_with_every_critic_step(pendulum_demos):
    kwargs = dict(policy_kwargs=TINY, learning_starts=20, batch_size=16)
    model = IQLearn("MlpPolicy", "Pendulum-v1", expert_data=pendulum_demos, **kwargs)
    assert model.policy_delay == 1
    steps = []
    step = model.actor.optimizer.step
    model.actor.optimizer.step = lambda *args, **kw: steps.append(1) or step(*args, **kw)
    model.learn(30)
    assert len(steps) == model._n_updates > 0


def test_policy_delay_is_checked(cartpole_demos, pendulum_demos):
    for bad in (0, -1, True, 1.5, "2"):
        with pytest.raises(ValueError, match=re.escape(f"policy_delay must be an integer >= 1, got {bad!r}")):
            IQLearn("MlpPolicy", "Pendulum-v1", expert_data=pendulum_demos, policy_delay=bad)
    with pytest.raises(ValueError, match="with Discrete actions there is no actor"):
        IQLearn("MlpPolicy", "CartPole-v1", expert_data=cartpole_demos, policy_delay=2)
