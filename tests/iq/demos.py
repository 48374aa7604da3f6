"""Tiny demonstrations for the algorithm's tests, recorded from random policies (fast, no training)."""

from __future__ import annotations

import gymnasium as gym
import torch as th
from stable_baselines3.common.envs import FakeImageEnv, SimpleMultiObsEnv

from sb3_iq import ExpertData
from tests.random_policy import RandomPolicy

th.set_num_threads(1)


def make_env(kind: str, discrete: bool) -> gym.Env:
    if kind == "mlp":
        return gym.make("CartPole-v1" if discrete else "Pendulum-v1", max_episode_steps=50)
    if kind == "cnn":
        # 36 x 36 is the smallest frame the Nature-DQN CNN accepts.
        return gym.wrappers.TimeLimit(FakeImageEnv(screen_height=36, screen_width=36, discrete=discrete), 30)
    return gym.wrappers.TimeLimit(SimpleMultiObsEnv(random_start=True, discrete_actions=discrete), 30)


def random_demos(env: gym.Env, n_episodes: int = 3, seed: int = 0) -> ExpertData:
    return ExpertData.collect(RandomPolicy(env.action_space, seed), env, n_episodes, seed=seed)
