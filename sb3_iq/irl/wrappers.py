"""Reward transfer: an env whose reward is the one a trained IQ-Learn model recovered (Eq. 11)."""

from __future__ import annotations

from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np


class RecoveredRewardWrapper(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """Replace the env's reward by a trained IQ-Learn model's recovered one, ``r(s, a, s') = Q(s, a) - gamma V(s')``.

    ``step`` returns the recovered reward of the transition it made and keeps the env's own in ``info["true_reward"]``,
    so that any algorithm (SB3's PPO, SAC, ...) can train on the learned reward and be scored on the true one
    (evaluate it on the unwrapped env). After a termination V(s') is 0 (or the model's learned absorbing value); a
    time-limit cut is not a termination.

    :param env: the env (the one the model imitated, or one with the same spaces)
    :param model: a trained :class:`~sb3_iq.IQLearn` (either variant)
    :param use_actions: give the model the actions (``r(s, a, s')``), or not (``r(s, s')``, as a model trained on
        states alone learns it); default: as the model was trained
    """

    def __init__(self, env: gym.Env, model: Any, use_actions: bool | None = None) -> None:
        gym.utils.RecordConstructorArgs.__init__(self, model=model, use_actions=use_actions)
        gym.Wrapper.__init__(self, env)
        self.model = model
        self.use_actions = not getattr(model, "state_only", False) if use_actions is None else use_actions
        self._obs: Any = None

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        obs, info = self.env.reset(**kwargs)
        self._obs = obs
        return obs, info

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        next_obs, true_reward, terminated, truncated, info = self.env.step(action)
        reward = self.model.recover_reward(
            _batched(self._obs),
            np.asarray(action)[None] if self.use_actions else None,
            _batched(next_obs),
            np.array([terminated]),
        )[0]
        self._obs = next_obs
        return next_obs, float(reward), terminated, truncated, {**info, "true_reward": float(true_reward)}


def _batched(obs: Any) -> Any:
    if isinstance(obs, dict):
        return {key: np.asarray(value)[None] for key, value in obs.items()}
    return np.asarray(obs)[None]


__all__ = ["RecoveredRewardWrapper"]
