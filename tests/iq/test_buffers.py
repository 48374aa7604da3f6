"""The expert buffer: what it stores and what it hands to the loss."""

from __future__ import annotations

import dataclasses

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


def test_observation_noise_is_the_demos_spread_times_the_scale_and_the_same_for_s_and_next_s(pendulum_demos):
    env = gym.make("Pendulum-v1")
    buffer = make_expert_buffer(pendulum_demos, env.observation_space, env.action_space, device="cpu")
    raw = np.concatenate([np.asarray(pendulum_demos.obs), np.asarray(pendulum_demos.next_obs)])
    spread = raw.std(axis=0)  # (3,)
    th.manual_seed(0)
    clean = buffer.sample(20000)
    noisy = buffer.with_observation_noise(clean, 0.5)
    noise = (noisy.observations - clean.observations).numpy()  # (20000, 3)
    np.testing.assert_allclose(noise, (noisy.next_observations - clean.next_observations).numpy(), atol=1e-6)
    np.testing.assert_allclose(noise.std(axis=0), 0.5 * spread, rtol=0.05)
    np.testing.assert_allclose(noise.mean(axis=0), 0.0, atol=0.02 * spread.max())
    assert th.equal(noisy.actions, clean.actions) and th.equal(noisy.dones, clean.dones)

    # in VecNormalize's space the spread is divided by the running standard deviation
    vec_normalize = VecNormalize(DummyVecEnv([lambda: gym.make("Pendulum-v1")]), norm_reward=False)
    vec_normalize.obs_rms.var = np.array([4.0, 4.0, 4.0])
    normalised = buffer.sample(20000, env=vec_normalize)
    noise = buffer.with_observation_noise(normalised, 0.5, env=vec_normalize).observations - normalised.observations
    np.testing.assert_allclose(noise.numpy().std(axis=0), 0.5 * spread / np.sqrt(4.0 + vec_normalize.epsilon), rtol=0.05)


def test_a_dimension_the_demos_never_vary_gets_no_noise(pendulum_demos):
    env = gym.make("Pendulum-v1")
    obs, next_obs = np.array(pendulum_demos.obs), np.array(pendulum_demos.next_obs)
    obs[:, 2] = next_obs[:, 2] = 0.25
    demos = dataclasses.replace(pendulum_demos, obs=obs, next_obs=next_obs)
    buffer = make_expert_buffer(demos, env.observation_space, env.action_space, device="cpu")
    samples = buffer.sample(256)
    noisy = buffer.with_observation_noise(samples, 1.0)
    assert th.all(noisy.observations[:, 2] == 0.25)
    assert not th.equal(noisy.observations[:, :2], samples.observations[:, :2])
