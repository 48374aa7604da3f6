"""Smoke tests of IQLearn over variant x policy x online/offline, and its training-loop contracts."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from stable_baselines3.common.callbacks import EvalCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.envs import IdentityEnvMultiBinary
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

from sb3_iq import IQLearn, IQLearnSAC, IQLearnSoftQ
from sb3_iq.iq import NonFiniteLossError
from tests.iq.demos import make_env, random_demos

POLICIES = {"mlp": "MlpPolicy", "cnn": "CnnPolicy", "multi": "MultiInputPolicy"}
TINY = dict(net_arch=[16, 16])


def tiny_policy_kwargs(kind: str) -> dict:
    if kind == "cnn":
        return dict(net_arch=[16], features_extractor_kwargs=dict(features_dim=16))
    return dict(TINY)


@pytest.mark.parametrize("discrete", [True, False], ids=["soft_q", "sac"])
@pytest.mark.parametrize("kind", ["mlp", "cnn", "multi"])
@pytest.mark.parametrize("online", [True, False], ids=["online", "offline"])
def test_learns_runs_and_predicts(discrete, kind, online):
    env = make_env(kind, discrete)
    demos = random_demos(make_env(kind, discrete), n_episodes=2)
    model = IQLearn(
        POLICIES[kind],
        env,
        expert_data=demos,
        online=online,
        batch_size=8,
        learning_starts=20,
        buffer_size=500,
        policy_kwargs=tiny_policy_kwargs(kind),
        seed=0,
    )
    assert isinstance(model, IQLearnSoftQ if discrete else IQLearnSAC)
    model.learn(60)
    assert model._n_updates > 0
    obs = model.get_env().reset()
    action, _ = model.predict(obs, deterministic=True)
    assert model.get_env().action_space.contains(action[0])
    # Eq. 11 on the demonstrations: one finite reward per transition.
    n = 4
    obs_rows = {k: v[:n] for k, v in demos.obs.items()} if isinstance(demos.obs, dict) else demos.obs[:n]
    next_rows = {k: v[:n] for k, v in demos.next_obs.items()} if isinstance(demos.next_obs, dict) else demos.next_obs[:n]
    rewards = model.recover_reward(obs_rows, demos.acts[:n], next_rows, demos.terminated[:n])
    assert rewards.shape == (n,) and np.isfinite(rewards).all()


@pytest.mark.parametrize(
    "options",
    [
        dict(divergence="tv"),
        dict(divergence="w1"),
        dict(gradient_penalty="zero_centered"),
        dict(divergence="w1", gradient_penalty="zero_centered"),
        dict(divergence="hellinger"),
        dict(divergence="js"),
        dict(divergence="kl"),
        dict(divergence="reverse_kl"),
        dict(divergence="reverse_kl_original"),
        dict(divergence="reverse_kl_dv"),
        dict(value_term="v0"),
        dict(value_term="v0_expert"),
        dict(value_term="expert", chi2_on_agent=False),
        dict(use_target_network=False),
        dict(tau=1.0, target_update_interval=10),
        dict(ent_coef="auto"),
        dict(ent_coef="auto_0.1", target_entropy=-0.5),
    ],
    ids=lambda options: "-".join(f"{k}={v}" for k, v in options.items()),
)
@pytest.mark.parametrize("discrete", [True, False], ids=["soft_q", "sac"])
def test_objective_options(options, discrete, cartpole_demos, pendulum_demos):
    options = dict(options)
    policy_kwargs = options.pop("policy_kwargs", TINY)
    env_id = "CartPole-v1" if discrete else "Pendulum-v1"
    model = IQLearn(
        "MlpPolicy",
        env_id,
        expert_data=cartpole_demos if discrete else pendulum_demos,
        batch_size=8,
        learning_starts=20,
        buffer_size=500,
        policy_kwargs=policy_kwargs,
        seed=0,
        **options,
    )
    model.learn(50)
    logged = model.logger.name_to_value
    assert np.isfinite(logged["train/loss"])
    for key in ("train/expert_loss", "train/value_loss", "train/q_expert", "train/q_agent", "train/reward_expert"):
        assert key in logged
    assert ("train/chi2_loss" in logged) == (model.divergence == "chi2")
    assert ("train/gp_loss" in logged) == (model.gradient_penalty != "none")
    assert ("train/ent_coef_loss" in logged) == isinstance(model.ent_coef, str)


@pytest.mark.parametrize(
    "online, expected",
    [(True, (True, 1.0, 4)), (False, (True, 0.005, 1))],
    ids=["online", "offline"],
)
def test_soft_q_target_network_defaults_by_mode(online, expected, cartpole_demos):
    """Online: a hard copy every 4 updates; offline: a soft target updated every step. Explicit values win."""
    model = IQLearn("MlpPolicy", "CartPole-v1", expert_data=cartpole_demos, online=online)
    assert (model.use_target_network, model.tau, model.target_update_interval) == expected
    model = IQLearn("MlpPolicy", "CartPole-v1", expert_data=cartpole_demos, online=online, use_target_network=False, tau=0.5)
    assert (model.use_target_network, model.tau) == (False, 0.5)
    model.learn(20)  # without a target network V(s') takes the gradient, and a step still runs
    assert np.isfinite(model.logger.name_to_value["train/loss"])


@pytest.mark.parametrize("use_target_network", [True, False])
def test_two_critics(use_target_network, pendulum_demos):
    model = IQLearn(
        "MlpPolicy",
        "Pendulum-v1",
        expert_data=pendulum_demos,
        batch_size=8,
        learning_starts=20,
        use_target_network=use_target_network,
        policy_kwargs=dict(net_arch=[16, 16], n_critics=2),
    )
    model.learn(50)
    assert len(model.critic.q_networks) == 2
    assert np.isfinite(model.logger.name_to_value["train/loss"])


def test_offline_never_steps_the_env_and_callbacks_count_gradient_steps(cartpole_demos, tmp_path):
    steps = {"n": 0}

    class CountingEnv(gym.Wrapper):
        def step(self, action):
            steps["n"] += 1
            return super().step(action)

    train_env = DummyVecEnv([lambda: CountingEnv(gym.make("CartPole-v1"))])
    eval_env = DummyVecEnv([lambda: gym.make("CartPole-v1", max_episode_steps=20)])
    eval_callback = EvalCallback(eval_env, eval_freq=40, n_eval_episodes=1, log_path=str(tmp_path), verbose=0)
    model = IQLearn("MlpPolicy", train_env, expert_data=cartpole_demos, online=False, batch_size=8, policy_kwargs=TINY)
    model.learn(120, callback=eval_callback, progress_bar=True)
    assert steps["n"] == 0
    assert model.num_timesteps == 120 and model._n_updates == 120
    assert model.replay_buffer is None  # offline: no agent buffer is ever allocated
    assert len(np.load(tmp_path / "evaluations.npz")["timesteps"]) == 3


def test_offline_without_env_takes_spaces_from_the_demos(cartpole_demos):
    model = IQLearn("MlpPolicy", None, expert_data=cartpole_demos, online=False, batch_size=8, policy_kwargs=TINY)
    assert isinstance(model, IQLearnSoftQ) and model.get_env() is None
    model.learn(20)
    action, _ = model.predict(cartpole_demos.obs[:3], deterministic=True)
    assert action.shape == (3,)


def test_explicit_spaces_without_env(pendulum_demos):
    env = gym.make("Pendulum-v1")
    model = IQLearn(
        "MlpPolicy",
        None,
        expert_data=pendulum_demos,
        online=False,
        observation_space=env.observation_space,
        action_space=env.action_space,
        batch_size=8,
        policy_kwargs=TINY,
    )
    assert isinstance(model, IQLearnSAC)
    model.learn(10)


def test_online_needs_an_env(cartpole_demos):
    model = IQLearn("MlpPolicy", None, expert_data=cartpole_demos, online=True, policy_kwargs=TINY)
    with pytest.raises(ValueError, match="Online IQLearn needs an env"):
        model.learn(10)


def test_training_needs_demos():
    model = IQLearn("MlpPolicy", "CartPole-v1", policy_kwargs=TINY)
    with pytest.raises(ValueError, match="needs expert demonstrations"):
        model.learn(10)


def test_bad_options_are_named():
    with pytest.raises(ValueError, match="divergence='chi3'"):
        IQLearn("MlpPolicy", "CartPole-v1", divergence="chi3")
    with pytest.raises(ValueError, match="value_term='mixture' needs agent samples"):
        IQLearn("MlpPolicy", "CartPole-v1", online=False, value_term="mixture")
    with pytest.raises(ValueError, match="ent_coef"):
        IQLearn("MlpPolicy", "CartPole-v1", ent_coef=-1.0)
    with pytest.raises(ValueError, match="IQLearn supports Discrete and Box"):
        IQLearn("MlpPolicy", IdentityEnvMultiBinary(dim=2))


def test_multiple_envs_and_vec_normalize(pendulum_demos):
    env = VecNormalize(make_vec_env("Pendulum-v1", n_envs=2, seed=0), norm_reward=False)
    model = IQLearn("MlpPolicy", env, expert_data=pendulum_demos, batch_size=8, learning_starts=30, policy_kwargs=TINY, seed=0)
    model.learn(100)
    assert model.replay_buffer is not None and model.replay_buffer.n_envs == 2
    # The expert buffer stores raw observations; samples are normalised with the env's running statistics.
    assert model.expert_buffer is not None
    raw = model.expert_buffer.observations[:, 0]
    np.testing.assert_allclose(raw, pendulum_demos.obs)
    th.manual_seed(0)
    np.random.seed(0)
    sample = model.expert_buffer.sample(4, env=env)
    np.random.seed(0)
    rows = np.random.randint(0, len(pendulum_demos), size=4)
    np.testing.assert_allclose(sample.observations.numpy(), env.normalize_obs(pendulum_demos.obs[rows]), rtol=1e-5)


def test_box_expert_actions_are_scaled_like_the_agents(pendulum_demos):
    model = IQLearn("MlpPolicy", "Pendulum-v1", expert_data=pendulum_demos, policy_kwargs=TINY)
    assert model.expert_buffer is not None
    stored = model.expert_buffer.actions[:, 0]
    # Pendulum's torque bounds are [-2, 2]; SB3 stores agent actions scaled to [-1, 1].
    np.testing.assert_allclose(stored, pendulum_demos.acts / 2.0, atol=1e-6)
    assert np.abs(stored).max() <= 1.0


def test_truncations_are_not_terminal_in_the_expert_buffer(cartpole_demos):
    model = IQLearn("MlpPolicy", "CartPole-v1", expert_data=cartpole_demos, policy_kwargs=TINY)
    assert model.expert_buffer is not None
    dones = model.expert_buffer.dones[:, 0]
    np.testing.assert_array_equal(dones, cartpole_demos.terminated.astype(np.float32))
    assert cartpole_demos.truncated.any() or cartpole_demos.terminated.any()


def test_non_finite_loss_names_term_and_step(cartpole_demos):
    model = IQLearn("MlpPolicy", "CartPole-v1", expert_data=cartpole_demos, online=False, batch_size=8, policy_kwargs=TINY)
    model.learn(5)
    with th.no_grad():
        next(model.policy.q_net.parameters()).fill_(float("nan"))
    with pytest.raises(NonFiniteLossError, match=r"non-finite .*loss.* at gradient step 5"):
        model.learn(5, reset_num_timesteps=False)


@pytest.mark.parametrize("env_id, demos_name", [("CartPole-v1", "cartpole_demos"), ("Pendulum-v1", "pendulum_demos")])
@pytest.mark.parametrize("online", [True, False])
def test_same_seed_same_result(env_id, demos_name, online, request):
    demos = request.getfixturevalue(demos_name)

    def run() -> list[th.Tensor]:
        model = IQLearn(
            "MlpPolicy", env_id, expert_data=demos, online=online, batch_size=8, learning_starts=20, policy_kwargs=TINY, seed=3
        )
        model.learn(60)
        return [p.detach().clone() for p in model.policy.parameters()]

    first, second = run(), run()
    assert all(th.equal(a, b) for a, b in zip(first, second, strict=True))


def test_expert_selection_and_subsampling_are_applied(cartpole_demos, tmp_path):
    path = tmp_path / "demos.npz"
    cartpole_demos.save(path)
    model = IQLearn("MlpPolicy", "CartPole-v1", expert_data=str(path), n_expert_trajectories=2, expert_subsample=5, seed=1)
    assert model.expert_buffer is not None
    expected = cartpole_demos.select_trajectories(2, seed=1).subsample(5)
    assert model.expert_buffer.buffer_size == len(expected)
    stored = model.expert_buffer.observations[: len(expected), 0]
    np.testing.assert_allclose(stored, np.asarray(expected.obs))
    jittered = IQLearn(
        "MlpPolicy", "CartPole-v1", expert_data=cartpole_demos, expert_subsample=5, expert_subsample_jitter=True, seed=1
    )
    assert jittered.expert_buffer is not None
    expected = cartpole_demos.subsample(5, jitter=True, seed=1)
    np.testing.assert_allclose(jittered.expert_buffer.observations[: len(expected), 0], np.asarray(expected.obs))
    assert not np.array_equal(np.asarray(expected.obs), np.asarray(cartpole_demos.subsample(5).obs))


def test_soft_q_policy_samples_softmax_and_acts_greedily(cartpole_demos):
    model = IQLearn("MlpPolicy", "CartPole-v1", expert_data=cartpole_demos, ent_coef=1e3, policy_kwargs=TINY, seed=0)
    obs = np.repeat(cartpole_demos.obs[:1], 400, axis=0)
    greedy, _ = model.predict(obs, deterministic=True)
    assert len(set(greedy.tolist())) == 1
    # A very high temperature makes softmax(Q / alpha) nearly uniform: both actions get sampled often.
    sampled, _ = model.predict(obs, deterministic=False)
    assert 0.3 < sampled.mean() < 0.7


def test_v0_uses_the_true_first_states_after_jittered_subsampling(cartpole_demos):
    model = IQLearn(
        "MlpPolicy",
        "CartPole-v1",
        expert_data=cartpole_demos,
        online=False,
        value_term="v0",
        expert_subsample=5,
        expert_subsample_jitter=True,
        seed=1,
    )
    assert model.expert_buffer is not None
    first_states = np.asarray(cartpole_demos.initial_obs)  # (n_trajectories, 4)
    initial = model.expert_buffer.sample_initial_observations()
    assert isinstance(initial, th.Tensor)
    np.testing.assert_allclose(initial.numpy(), first_states)
    # the first rows kept by the jittered subsample are not all first states, so the buffer must not use them
    kept_first = np.asarray(cartpole_demos.subsample(5, jitter=True, seed=1).initial_obs)
    assert not np.allclose(kept_first, first_states)


@pytest.mark.parametrize("discrete", [True, False], ids=["soft_q", "sac"])
def test_w1_penalises_each_critic_on_its_own(discrete, cartpole_demos, pendulum_demos):
    policy_kwargs = dict(net_arch=[16, 16], n_critics=2) if not discrete else TINY
    model = IQLearn(
        "MlpPolicy",
        "CartPole-v1" if discrete else "Pendulum-v1",
        expert_data=cartpole_demos if discrete else pendulum_demos,
        divergence="w1",
        batch_size=8,
        learning_starts=10,
        policy_kwargs=policy_kwargs,
        seed=0,
    )
    model.learn(20)
    batch = model._sample_batch(8)
    n_critics = 1 if discrete else 2
    th.manual_seed(0)
    if discrete:
        penalties = model._gradient_penalty(batch, lambda obs, act: model.policy.q_values(obs).gather(1, act.long()).flatten())
    else:
        penalties = model._gradient_penalty(batch, model._critic_q)
    assert penalties.shape == (n_critics,)
    if not discrete:
        # by hand: the same interpolates, each critic's own input gradient
        th.manual_seed(0)
        n = batch.n_expert
        eps = th.rand(n, 1)
        obs_hat = (eps * batch.observations[:n] + (1 - eps) * batch.observations[n:]).requires_grad_(True)
        act_hat = (eps * batch.actions[:n] + (1 - eps) * batch.actions[n:]).requires_grad_(True)
        for i, critic in enumerate(model.critic.q_networks):
            q_one = critic(th.cat([obs_hat, act_hat], dim=1)).flatten()
            grads = th.autograd.grad(q_one.sum(), [obs_hat, act_hat])
            norms = th.cat(grads, dim=1).norm(2, dim=1)
            expected = model.lambda_gp * ((norms - 1.0) ** 2).mean()
            assert penalties[i].item() == pytest.approx(expected.item(), rel=1e-5)


def _penalty_at_interpolates(online, pendulum_demos, **kwargs):
    """A tiny trained model's zero-centred penalty on one batch, and by hand: Q's input gradient at the same
    interpolates, (B, obs_dim + act_dim), and the interpolates' two ends side by side, (2B, obs_dim + act_dim)."""
    model = IQLearn(
        "MlpPolicy",
        "Pendulum-v1",
        expert_data=pendulum_demos,
        online=online,
        gradient_penalty="zero_centered",
        lambda_gp=3.0,
        batch_size=8,
        learning_starts=10,
        policy_kwargs=dict(net_arch=[16, 16]),
        seed=0,
        **kwargs,
    )
    model.learn(20)
    batch = model._sample_batch(8)
    th.manual_seed(0)
    penalty = model._gradient_penalty(batch, model._critic_q)
    th.manual_seed(0)
    n = batch.n_expert
    eps = th.rand(n, 1)
    # online: expert against agent samples; offline: an expert transition's s against its s'
    other_obs = batch.observations[n:] if online else batch.next_observations[:n]
    other_act = batch.actions[n:] if online else batch.actions[:n]
    obs_hat = (eps * batch.observations[:n] + (1 - eps) * other_obs).requires_grad_(True)
    act_hat = (eps * batch.actions[:n] + (1 - eps) * other_act).requires_grad_(True)
    q_one = model.critic.q_networks[0](th.cat([obs_hat, act_hat], dim=1)).flatten()
    grads = th.cat(th.autograd.grad(q_one.sum(), [obs_hat, act_hat]), dim=1)
    ends = th.cat([th.cat([batch.observations[:n], other_obs]), th.cat([batch.actions[:n], other_act])], dim=1)
    assert penalty.shape == (1,)
    return model, penalty, grads, ends


@pytest.mark.parametrize("online", [True, False], ids=["online", "offline"])
def test_zero_centered_penalty_is_the_squared_input_gradient_at_the_interpolates(online, pendulum_demos):
    _, penalty, grads, _ = _penalty_at_interpolates(online, pendulum_demos)
    assert penalty.item() == pytest.approx((3.0 * (grads**2).sum(dim=1).mean()).item(), rel=1e-5)


@pytest.mark.parametrize("online", [True, False], ids=["online", "offline"])
def test_standardized_penalty_scales_each_input_gradient_by_the_batch_std(online, pendulum_demos, tmp_path):
    model, penalty, grads, ends = _penalty_at_interpolates(online, pendulum_demos, gradient_penalty_inputs="standardized")
    sigma = ends.std(dim=0, unbiased=False)  # by hand: each input's spread over both ends
    assert penalty.item() == pytest.approx((3.0 * ((grads * sigma) ** 2).sum(dim=1).mean()).item(), rel=1e-5)
    # and it is not the raw penalty (Pendulum's observations and actions do not all have unit spread)
    raw = 3.0 * (grads**2).sum(dim=1).mean()
    assert abs(penalty.item() - raw.item()) > 1e-3 * raw.item()
    # the option is saved with the model
    model.save(tmp_path / "model.zip")
    assert IQLearn.load(tmp_path / "model.zip").gradient_penalty_inputs == "standardized"


def test_gradient_penalty_arguments_are_checked(cartpole_demos):
    with pytest.raises(ValueError, match=r"gradient_penalty must be one of .* got 'l2'"):
        IQLearn("MlpPolicy", "CartPole-v1", expert_data=cartpole_demos, gradient_penalty="l2")
    with pytest.raises(ValueError, match=r'divergence="w1" needs a 1-Lipschitz Q'):
        IQLearn("MlpPolicy", "CartPole-v1", expert_data=cartpole_demos, divergence="w1", gradient_penalty="none")
    with pytest.raises(ValueError, match=r"lambda_gp must be a number >= 0, got -1"):
        IQLearn("MlpPolicy", "CartPole-v1", expert_data=cartpole_demos, lambda_gp=-1)
    with pytest.raises(ValueError, match=r"gradient_penalty_inputs must be one of \('raw', 'standardized'\), got 'std'"):
        IQLearn("MlpPolicy", "CartPole-v1", expert_data=cartpole_demos, gradient_penalty_inputs="std")
    assert IQLearn("MlpPolicy", "CartPole-v1", expert_data=cartpole_demos).gradient_penalty == "none"
    assert IQLearn("MlpPolicy", "CartPole-v1", expert_data=cartpole_demos, divergence="w1").gradient_penalty == "one_centered"
