"""Recovered rewards: the wrapper that gives them to any algorithm, and their correlation with the true ones."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from stable_baselines3 import PPO

from sb3_iq import ExpertData, IQLearn, RecoveredRewardWrapper
from sb3_iq.irl import episode_sums, reward_correlation
from tests.random_policy import RandomPolicy

TINY = dict(net_arch=[16, 16])


@pytest.fixture(scope="module")
def model(cartpole_demos):
    model = IQLearn(
        "MlpPolicy", "CartPole-v1", expert_data=cartpole_demos, online=False, batch_size=8, policy_kwargs=TINY, seed=0
    )
    model.learn(100)
    return model


def test_the_wrapper_returns_the_recovered_reward_and_keeps_the_true_one(model):
    env = RecoveredRewardWrapper(gym.make("CartPole-v1"), model)
    obs, _ = env.reset(seed=0)
    for _ in range(5):
        action = env.action_space.sample()
        next_obs, reward, terminated, _truncated, info = env.step(action)
        expected = model.recover_reward(obs[None], np.array([action]), next_obs[None], np.array([terminated]))[0]
        assert reward == pytest.approx(float(expected)) and info["true_reward"] == 1.0
        obs = next_obs
    check_env(RecoveredRewardWrapper(gym.make("CartPole-v1").unwrapped, model), skip_render_check=True)


def test_any_sb3_algorithm_trains_on_the_recovered_reward(model):
    env = RecoveredRewardWrapper(gym.make("CartPole-v1"), model)
    ppo = PPO("MlpPolicy", env, n_steps=64, batch_size=32, n_epochs=1, policy_kwargs=dict(net_arch=[8]), seed=0)
    ppo.learn(128)
    assert ppo.num_timesteps == 128


def test_episode_sums_and_their_correlation(model):
    env = gym.make("CartPole-v1", max_episode_steps=40)
    episodes = ExpertData.collect(RandomPolicy(env.action_space, 0), env, n_episodes=6, seed=0)
    recovered, true = episode_sums(model, episodes)
    assert recovered.shape == true.shape == (6,)
    np.testing.assert_allclose(true, episodes.episode_returns)
    per_row = model.recover_reward(episodes.obs, episodes.acts, episodes.next_obs, episodes.terminated)
    assert recovered.sum() == pytest.approx(per_row.sum(), rel=1e-5)
    assert -1.0 <= reward_correlation(model, episodes) <= 1.0
    with pytest.raises(ValueError, match="must be whole"):
        episode_sums(model, episodes.subsample(2))
