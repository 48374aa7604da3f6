"""The expert demonstrations as an SB3 replay buffer, sampled beside the agent's own buffer.

Expert data is injected through a buffer of its own rather than by changing the training loop
(as the ``imitation`` library does): the buffer is an ordinary SB3 ``ReplayBuffer`` (or
``DictReplayBuffer``) filled once, so that ``sample(batch_size, env=vec_normalize)`` normalises the
stored *raw* observations with the current ``VecNormalize`` statistics exactly as it does for the
agent's transitions.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.buffers import DictReplayBuffer, ReplayBuffer
from stable_baselines3.common.preprocessing import get_action_dim
from stable_baselines3.common.type_aliases import ReplayBufferSamples
from stable_baselines3.common.vec_env import VecNormalize

from sb3_iq.data import ExpertData


def _scaled_actions(acts: np.ndarray, action_space: spaces.Space) -> np.ndarray:
    """Expert actions as SB3 stores the agent's: Box actions rescaled from [low, high] to [-1, 1]."""
    if isinstance(action_space, spaces.Box):
        low, high = action_space.low, action_space.high
        return 2.0 * ((acts.astype(np.float32) - low) / (high - low)) - 1.0
    return acts


class _ExpertBufferMixin:
    """Filling and initial-state access shared by the flat and the dict expert buffer."""

    initial_observations: Any
    _tensors: ReplayBufferSamples | None = None
    _initial_tensor: th.Tensor | None = None
    _raw_spread: th.Tensor | None = None

    def _fill(self, expert_data: ExpertData, initial_obs: Any = None) -> None:
        n = len(expert_data)
        buffer: Any = self
        observation_space, action_space = buffer.observation_space, buffer.action_space
        initial = expert_data.initial_obs if initial_obs is None else initial_obs
        # (N, *shape) -> (N, n_envs=1, *shape), the layout of SB3's buffers
        if isinstance(observation_space, spaces.Dict):
            assert isinstance(expert_data.obs, dict) and isinstance(expert_data.next_obs, dict)
            for key in buffer.observations:
                buffer.observations[key][:, 0] = expert_data.obs[key].reshape(n, *buffer.obs_shape[key])
                buffer.next_observations[key][:, 0] = expert_data.next_obs[key].reshape(n, *buffer.obs_shape[key])
            self.initial_observations = {key: np.array(value) for key, value in initial.items()}  # type: ignore[union-attr]
        else:
            buffer.observations[:, 0] = np.asarray(expert_data.obs).reshape(n, *buffer.obs_shape)
            buffer.next_observations[:, 0] = np.asarray(expert_data.next_obs).reshape(n, *buffer.obs_shape)
            self.initial_observations = np.array(initial)
        # (N, *act_shape) -> (N, 1, action_dim); demos of states alone leave the actions at 0 (never read)
        if expert_data.acts is not None:
            actions = _scaled_actions(np.asarray(expert_data.acts), action_space)
            buffer.actions[:, 0] = actions.reshape(n, get_action_dim(action_space))
        # Only true terminations end the bootstrap; truncated rows stay non-terminal (timeouts stay 0).
        buffer.dones[:, 0] = expert_data.terminated.astype(np.float32)
        if expert_data.rews is not None:
            buffer.rewards[:, 0] = expert_data.rews
        buffer.full = True
        buffer.pos = 0

    def sample(self, batch_size: int, env: VecNormalize | None = None) -> Any:
        """SB3's ``sample``; without ``VecNormalize`` it indexes tensors made once, since the data never changes.

        The indices come from NumPy's global generator, as SB3's buffers draw theirs, so seeding is unchanged.
        """
        buffer: Any = self
        if env is not None or isinstance(self.observation_space, spaces.Dict):  # type: ignore[attr-defined]
            return super().sample(batch_size, env=env)  # type: ignore[misc]
        if getattr(self, "_tensors", None) is None:
            # (N, 1, ...) -> (N, ...) tensors on the buffer's device; dones are the demos' true terminations
            self._tensors = ReplayBufferSamples(
                observations=buffer.to_torch(buffer.observations[:, 0]),
                actions=buffer.to_torch(buffer.actions[:, 0]),
                next_observations=buffer.to_torch(buffer.next_observations[:, 0]),
                dones=buffer.to_torch(buffer.dones[:, 0:1]),
                rewards=buffer.to_torch(buffer.rewards[:, 0:1]),
            )
        indices = th.as_tensor(np.random.randint(0, buffer.buffer_size, size=batch_size), device=buffer.device)
        tensors = self._tensors
        assert tensors is not None
        return ReplayBufferSamples(*(field[indices] for field in tensors[:5]))

    def with_observation_noise(self, samples: Any, scale: float, env: VecNormalize | None = None) -> Any:
        """``samples`` with Gaussian noise of ``scale`` times the demos' per-dimension spread added to the states.

        The spread is the standard deviation over the buffer's observations, in the space the samples are in (through
        ``VecNormalize``'s current statistics where it normalises them). ``s`` and ``s'`` get the same draw, so the step
        a transition takes is kept; a dimension that does not vary over the demos gets none. Flat observations only.
        """
        buffer: Any = self
        if self._raw_spread is None:  # the demos never change once filled: their spread is taken once
            # (N, 1, obs_dim) -> (obs_dim,): over the states and the next states alike
            raw = np.concatenate([buffer.observations[:, 0], buffer.next_observations[:, 0]]).astype(np.float64)
            self._raw_spread = buffer.to_torch(raw.std(axis=0).astype(np.float32))
        std = self._raw_spread
        if env is not None and env.norm_obs:  # VecNormalize's statistics move: divided afresh at each call
            running = np.sqrt(env.obs_rms.var + env.epsilon)  # type: ignore[union-attr,attr-defined]
            std = std / buffer.to_torch(running.astype(np.float32))
        noise = th.randn_like(samples.observations) * (scale * std)  # (B, obs_dim)
        return samples._replace(observations=samples.observations + noise, next_observations=samples.next_observations + noise)

    def sample_initial_observations(self, env: VecNormalize | None = None) -> th.Tensor | dict[str, th.Tensor]:
        """All the expert trajectories' first observations, normalised like samples, as tensors."""
        buffer: Any = self
        if isinstance(self.initial_observations, dict):
            normalized = buffer._normalize_obs(dict(self.initial_observations), env)
            return {key: buffer.to_torch(value) for key, value in normalized.items()}
        if env is not None:
            return buffer.to_torch(buffer._normalize_obs(self.initial_observations, env))
        # Without VecNormalize the tensor never changes: made once ("v0" asks for it at every gradient step).
        if self._initial_tensor is None:
            self._initial_tensor = buffer.to_torch(self.initial_observations)
        return self._initial_tensor


class ExpertReplayBuffer(_ExpertBufferMixin, ReplayBuffer):
    """An SB3 ``ReplayBuffer`` holding expert transitions; see :func:`make_expert_buffer`."""


class ExpertDictReplayBuffer(_ExpertBufferMixin, DictReplayBuffer):
    """An SB3 ``DictReplayBuffer`` holding expert transitions with dict observations."""


def make_expert_buffer(
    expert_data: ExpertData,
    observation_space: spaces.Space,
    action_space: spaces.Space,
    device: th.device | str = "auto",
    initial_obs: Any = None,
) -> ExpertReplayBuffer | ExpertDictReplayBuffer:
    """Build the expert buffer: one row per expert transition, raw observations, scaled Box actions.

    :param expert_data: the demonstrations (already selected and subsampled)
    :param observation_space: the agent's observation space (the data is checked against it)
    :param action_space: the agent's action space
    :param device: torch device of the sampled tensors
    :param initial_obs: the trajectories' first observations, ``(n_trajectories, *obs_shape)`` (or a dict of
        such arrays), for the "v0" value term; None takes ``expert_data.initial_obs``, the first row kept of
        each trajectory, which after a jittered subsampling need not be its first state
    :return: a full buffer of ``len(expert_data)`` transitions
    """
    expert_data.check_spaces(observation_space, action_space)
    buffer_class: Any = ExpertDictReplayBuffer if isinstance(observation_space, spaces.Dict) else ExpertReplayBuffer
    buffer = buffer_class(
        len(expert_data),
        observation_space,
        action_space,
        device=device,
        n_envs=1,
        handle_timeout_termination=False,
    )
    buffer._fill(expert_data, initial_obs)
    return buffer
