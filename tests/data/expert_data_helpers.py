"""Helpers of the ``sb3_iq.data`` tests: an independent writer of native files, a toy env, a stand-in model."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

#: Trajectories of the reference file: lengths and how each ends.
LENGTHS = (7, 3, 10, 4, 6)
ENDS = ("terminated", "truncated", "terminated", "both", "truncated")
STARTS = (0, 7, 10, 20, 24)
N_ROWS = sum(LENGTHS)


def reference_arrays(lengths: tuple[int, ...] = LENGTHS, ends: tuple[str, ...] = ENDS) -> dict[str, np.ndarray]:
    """The arrays of a native file, built independently of ``sb3_iq``.

    ``obs[r] = [r, trajectory, position]``; ``next_obs[r] = [r + 0.5, trajectory, position + 1]``;
    ``acts[r] = r % 2``; ``rews[r] = 0.25 * r``.
    """
    n = sum(lengths)
    traj = np.repeat(np.arange(len(lengths)), lengths)
    starts = np.concatenate([[0], np.cumsum(lengths)[:-1]])
    pos = np.arange(n) - starts[traj]
    obs = np.stack([np.arange(n), traj, pos], axis=1).astype(np.float32)
    next_obs = np.stack([np.arange(n) + 0.5, traj, pos + 1], axis=1).astype(np.float32)
    terminated = np.zeros(n, dtype=bool)
    truncated = np.zeros(n, dtype=bool)
    for k, end in enumerate(ends):
        last = starts[k] + lengths[k] - 1
        terminated[last] = end in ("terminated", "both")
        truncated[last] = end in ("truncated", "both")
    return {
        "obs": obs,
        "acts": (np.arange(n) % 2).astype(np.int64),
        "next_obs": next_obs,
        "rews": (0.25 * np.arange(n)).astype(np.float32),
        "terminated": terminated,
        "truncated": truncated,
        "env_id": np.array("Toy-v0"),
    }


def write_native(path: Path, arrays: dict[str, Any]) -> Path:
    """Write ``arrays`` (entries that are None left out) with plain ``np.savez_compressed``."""
    np.savez_compressed(path, **{key: value for key, value in arrays.items() if value is not None})
    return path


class ToyEnv(gym.Env):
    """Deterministic counter env: ``obs = [t, episode, tag]``, reward 1 per step.

    Episode ``e`` terminates after ``term_lengths[e % len(term_lengths)]`` steps; wrap it in a ``TimeLimit``
    to get truncations.
    """

    def __init__(self, term_lengths: tuple[int, ...] = (3, 8, 5), tag: int = 0) -> None:
        super().__init__()
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(3,), dtype=np.float32)
        self.action_space = spaces.Discrete(2)
        self.term_lengths = term_lengths
        self.tag = tag
        self.episode = -1
        self.t = 0

    def _obs(self) -> np.ndarray:
        return np.array([self.t, self.episode, self.tag], dtype=np.float32)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        self.episode += 1
        self.t = 0
        return self._obs(), {}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict]:
        self.t += 1
        terminated = self.t >= self.term_lengths[self.episode % len(self.term_lengths)]
        return self._obs(), 1.0, terminated, False, {}


def make_toy(term_lengths: tuple[int, ...] = (3, 8, 5), tag: int = 0, max_episode_steps: int = 6) -> gym.Env:
    """``TimeLimit(ToyEnv(term_lengths, tag), max_episode_steps)``."""
    return gym.wrappers.TimeLimit(ToyEnv(term_lengths, tag), max_episode_steps=max_episode_steps)


class CountingModel:
    """A stand-in for an SB3 model: action ``t % 2``; remembers the observations it was given."""

    def __init__(self) -> None:
        self.seen: list[np.ndarray] = []

    def predict(self, obs: np.ndarray, deterministic: bool = True) -> tuple[np.ndarray, None]:
        self.seen.append(np.array(obs))
        return (np.round(obs[:, 0]).astype(np.int64) % 2), None


def flat(obs: Any) -> np.ndarray:
    """Narrow an observation field to a single array (for the type checker)."""
    assert isinstance(obs, np.ndarray), type(obs)
    return obs
