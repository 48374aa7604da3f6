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

    A model trained with ``terminal_value="learned"`` values what follows a termination: an absorbing state that earns
    its own reward at every step (``model.absorbing_reward()``). The wrapped env ends the episode there instead, so by
    default every reward is given relative to that one (``recover_reward(..., relative_to_absorbing=True)``): all
    returns move by the same constant and ending an episode is worth to the learner what it is worth to the model.

    :param env: the env (the one the model imitated, or one with the same spaces)
    :param model: a trained :class:`~sb3_iq.IQLearn` (either variant)
    :param use_actions: give the model the actions (``r(s, a, s')``), or not (``r(s, s')``, as a model trained on
        states alone learns it); default: as the model was trained
    :param relative_to_absorbing: subtract the absorbing state's reward from every step's (see above); False gives
        Eq. 11's reward as it is
    """

    def __init__(self, env: gym.Env, model: Any, use_actions: bool | None = None, relative_to_absorbing: bool = True) -> None:
        gym.utils.RecordConstructorArgs.__init__(
            self, model=model, use_actions=use_actions, relative_to_absorbing=relative_to_absorbing
        )
        gym.Wrapper.__init__(self, env)
        self.model = model
        self.use_actions = not getattr(model, "state_only", False) if use_actions is None else use_actions
        self.relative_to_absorbing = relative_to_absorbing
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
            relative_to_absorbing=self.relative_to_absorbing,
        )[0]
        self._obs = next_obs
        return next_obs, float(reward), terminated, truncated, {**info, "true_reward": float(true_reward)}


def _batched(obs: Any) -> Any:
    if isinstance(obs, dict):
        return {key: np.asarray(value)[None] for key, value in obs.items()}
    return np.asarray(obs)[None]


__all__ = ["RecoveredRewardWrapper"]
