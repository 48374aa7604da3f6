"""Arguments checked up front, buffers IQ-Learn cannot use refused, and demos whose episode ends need the env's help."""

from __future__ import annotations

import dataclasses
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3.common.buffers import NStepReplayBuffer
from stable_baselines3.common.envs import BitFlippingEnv
from stable_baselines3.her.her_replay_buffer import HerReplayBuffer

from sb3_iq import ExpertData, IQLearn
from tests.iq.demos import random_demos

TINY = dict(net_arch=[16, 16])


@pytest.mark.parametrize("batch_size", [0, -3, 2.5, True])
def test_batch_size_must_be_a_positive_int(batch_size, cartpole_demos):
    with pytest.raises(ValueError, match=rf"batch_size must be an int > 0 \(per source\), got {batch_size!r}"):
        IQLearn("MlpPolicy", "CartPole-v1", expert_data=cartpole_demos, batch_size=batch_size)


@pytest.mark.parametrize("gamma", [-0.5, 1.01, float("nan")])
def test_gamma_must_be_in_zero_one(gamma, cartpole_demos):
    with pytest.raises(ValueError, match=r"gamma must be in \[0, 1\]"):
        IQLearn("MlpPolicy", "CartPole-v1", expert_data=cartpole_demos, gamma=gamma)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(divergence="tv"), r"divergence='tv' bounds Q by .* it needs gamma < 1"),
        (dict(target_clip="auto"), r"target_clip='auto' clips V\(s'\) .* it needs gamma < 1; pass target_clip='none'"),
    ],
)
def test_gamma_one_is_refused_where_a_bound_divides_by_one_minus_gamma(kwargs, match, cartpole_demos):
    common = dict(expert_data=cartpole_demos, online=False, gamma=1.0)
    with pytest.raises(ValueError, match=match):
        IQLearn("MlpPolicy", "CartPole-v1", **common, **kwargs)
    assert IQLearn("MlpPolicy", "CartPole-v1", **common, target_clip="none").gamma == 1.0


def test_the_memory_efficient_replay_buffer_is_refused(pendulum_demos):
    # It stores every time limit as a termination: V(s') = 0 where the episode was only cut off.
    with pytest.raises(ValueError, match=r"optimize_memory_usage=True: .* handle_timeout_termination=False"):
        IQLearn("MlpPolicy", "Pendulum-v1", expert_data=pendulum_demos, optimize_memory_usage=True)


@pytest.mark.parametrize("ent_coef", ["auto_x", "automatic", "auto_", "auto_-0.1", "0.1"])
def test_a_malformed_ent_coef_string_is_named(ent_coef, cartpole_demos):
    with pytest.raises(ValueError, match=rf"ent_coef must be a positive float, 'auto' or 'auto_<init>' .* got {ent_coef!r}"):
        IQLearn("MlpPolicy", "CartPole-v1", expert_data=cartpole_demos, ent_coef=ent_coef)
    assert IQLearn("MlpPolicy", "CartPole-v1", expert_data=cartpole_demos, ent_coef="auto_0.1").log_ent_coef is not None


def test_rl_zoo_s_linear_schedule_string_works_for_the_actor_learning_rate(pendulum_demos):
    # RL Zoo converts "lin_<x>" for learning_rate only: actor_learning_rate arrives as the string
    model = IQLearn("MlpPolicy", "Pendulum-v1", expert_data=pendulum_demos, actor_learning_rate="lin_3e-5", policy_kwargs=TINY)
    assert model.actor_lr_schedule is not None
    assert model.actor_lr_schedule(1.0) == pytest.approx(3e-5) and model.actor_lr_schedule(0.5) == pytest.approx(1.5e-5)
    for bad in ("lin_", "lin_x", "lin_-1e-4", "cos_3e-4", "3e-4"):
        with pytest.raises(ValueError, match=rf"actor_learning_rate={bad!r}: expected a number, a schedule, or 'lin_<x>'"):
            IQLearn("MlpPolicy", "Pendulum-v1", expert_data=pendulum_demos, actor_learning_rate=bad)


def test_expert_data_may_be_the_third_positional_argument(cartpole_demos, pendulum_demos):
    # Without an env the variant comes from the demos' spaces, wherever the demos are passed.
    assert type(IQLearn("MlpPolicy", None, cartpole_demos, online=False)).__name__ == "IQLearnSoftQ"
    assert type(IQLearn("MlpPolicy", None, pendulum_demos, online=False)).__name__ == "IQLearnSAC"


def test_gamma_zero_trains(cartpole_demos):
    """gamma = 0 drops the dynamics from the objective (Appendix E.2's ablation): allowed, and it trains."""
    model = IQLearn("MlpPolicy", "CartPole-v1", expert_data=cartpole_demos, online=False, gamma=0.0, batch_size=8)
    model.learn(20)
    assert np.isfinite(model.logger.name_to_value["train/loss"])


def test_tau_must_be_in_zero_one(cartpole_demos):
    with pytest.raises(ValueError, match=r"tau must be in \(0, 1\]"):
        IQLearn("MlpPolicy", "CartPole-v1", expert_data=cartpole_demos, tau=0.0)


def test_a_batch_larger_than_the_demos_is_allowed_with_a_warning(cartpole_demos):
    n = len(cartpole_demos)
    with pytest.warns(UserWarning, match=rf"batch_size={n + 1} is larger than the {n} expert transitions"):
        model = IQLearn("MlpPolicy", "CartPole-v1", expert_data=cartpole_demos, online=False, batch_size=n + 1)
    model.learn(2)


def test_n_step_replay_buffers_are_refused(pendulum_demos):
    with pytest.raises(ValueError, match="NStepReplayBuffer gives n-step returns"):
        IQLearn("MlpPolicy", "Pendulum-v1", expert_data=pendulum_demos, replay_buffer_class=NStepReplayBuffer)


def test_buffers_that_sample_discounts_are_refused(pendulum_demos):
    class Discounting(NStepReplayBuffer):
        pass

    model = IQLearn(
        "MlpPolicy", "Pendulum-v1", expert_data=pendulum_demos, learning_starts=5, batch_size=4, policy_kwargs=TINY
    )
    # Past the constructor's check (a subclass registered later, say): sampling still refuses n-step samples.
    model.replay_buffer = Discounting(100, model.observation_space, model.action_space, n_steps=3, gamma=0.99)
    with pytest.raises(ValueError, match="returns n-step samples"):
        model.learn(20)


def test_her_replay_buffers_are_refused():
    env = BitFlippingEnv(n_bits=4, continuous=True, max_steps=4)
    with pytest.raises(ValueError, match="HerReplayBuffer relabels goals"):
        IQLearn(
            "MultiInputPolicy",
            env,
            replay_buffer_class=HerReplayBuffer,
            replay_buffer_kwargs=dict(n_sampled_goal=2, goal_selection_strategy="future"),
        )


@dataclasses.dataclass
class Trajectory:
    """imitation's Trajectory(WithRew), as its rollouts make them: every complete episode is terminal."""

    obs: np.ndarray
    acts: np.ndarray
    infos: Any
    terminal: bool


def _imitation_style(demos: ExpertData, keep_infos: bool) -> list[Trajectory]:
    trajectories = []
    for i in range(demos.n_trajectories):
        rows = demos.trajectory_ids == i
        obs = np.concatenate([np.asarray(demos.obs)[rows], np.asarray(demos.next_obs)[rows][-1:]])
        cut = bool(demos.truncated[rows][-1])
        infos = [{}] * (int(rows.sum()) - 1) + [{"TimeLimit.truncated": cut}] if keep_infos else None
        trajectories.append(Trajectory(obs, np.asarray(demos.acts)[rows], infos, True))
    return trajectories


@pytest.fixture(scope="module")
def mixed_ends() -> ExpertData:
    """Random CartPole episodes under a 12-step limit: some fall (terminated), some are cut by the limit."""
    demos = random_demos(gym.make("CartPole-v1", max_episode_steps=12), n_episodes=8)
    assert demos.truncated.any() and demos.terminated.any()
    return demos


@pytest.mark.parametrize("keep_infos", [True, False], ids=["infos", "time-limit"])
def test_imitation_trajectories_keep_their_time_limit_cuts(keep_infos, mixed_ends):
    env = gym.make("CartPole-v1", max_episode_steps=12)
    model = IQLearn("MlpPolicy", env, expert_data=_imitation_style(mixed_ends, keep_infos), policy_kwargs=TINY)
    assert model.expert_buffer is not None
    # V(s') = 0 only after the falls, never after a cut. Without infos the length tells: an episode of exactly the
    # limit's 12 steps counts as cut, even one that fell on its 12th step.
    expected = mixed_ends.terminated.copy()
    if not keep_infos:
        expected[mixed_ends.episode_ends] &= mixed_ends.episode_lengths < 12
    np.testing.assert_array_equal(model.expert_buffer.dones[:, 0], expected.astype(np.float32))


def test_imitation_trajectories_without_infos_or_time_limit_are_refused(mixed_ends):
    env = gym.make("CartPole-v1").unwrapped  # no TimeLimit, no spec limit
    env.spec = None  # type: ignore[assignment]
    with pytest.raises(ValueError, match=r"no 'TimeLimit\.truncated' in their last info"):
        IQLearn("MlpPolicy", env, expert_data=_imitation_style(mixed_ends, keep_infos=False), policy_kwargs=TINY)


def test_demos_whose_observations_do_not_fit_the_space_are_named():
    box = random_demos(gym.make("CartPole-v1"), n_episodes=1)
    as_dict = dataclasses.replace(box, obs={"x": np.asarray(box.obs)}, next_obs={"x": np.asarray(box.next_obs)})
    with pytest.raises(ValueError, match=r"expert_data: field 'obs' holds a dict \(keys \['x'\]\), but the observation"):
        IQLearn("MlpPolicy", "CartPole-v1", expert_data=as_dict, online=False, policy_kwargs=TINY)


def test_a_pickled_demo_path_says_how_to_open_it_when_trusted(tmp_path):
    path = tmp_path / "authors.pkl"
    path.write_bytes(b"not opened")
    with pytest.raises(ValueError, match=r"is a pickle .* ExpertData\.load\(path, allow_pickle=True, env=env\)"):
        IQLearn("MlpPolicy", "CartPole-v1", expert_data=str(path), online=False)
