"""The expert buffer: what it stores and what it hands to the loss."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import torch as th
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

from sb3_iq.iq.buffers import make_expert_buffer


def test_initial_observations_are_the_demos_first_states(pendulum_demos):
    env = gym.make("Pendulum-v1")
    buffer = make_expert_buffer(pendulum_demos, env.observation_space, env.action_space, device="cpu")
    first = np.asarray(pendulum_demos.initial_obs)  # (n_trajectories, 3)
    initial = buffer.sample_initial_observations()
    assert isinstance(initial, th.Tensor)
    np.testing.assert_allclose(initial.numpy(), first)
    assert buffer.sample_initial_observations() is initial  # made once without VecNormalize

    vec_normalize = VecNormalize(DummyVecEnv([lambda: gym.make("Pendulum-v1")]), norm_reward=False)
    vec_normalize.obs_rms.mean = np.array([1.0, -1.0, 0.5])
    vec_normalize.obs_rms.var = np.array([4.0, 4.0, 4.0])
    normalised = buffer.sample_initial_observations(vec_normalize)
    assert isinstance(normalised, th.Tensor)
    expected = np.clip((first - vec_normalize.obs_rms.mean) / np.sqrt(4.0 + vec_normalize.epsilon), -10, 10)
    np.testing.assert_allclose(normalised.numpy(), expected, rtol=1e-5)
