"""A stand-in for an SB3 model in tests: anything with ``predict`` can be recorded by ``ExpertData.collect``."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np


class RandomPolicy:
    """Uniform random actions, seeded; works with dict observations too."""

    def __init__(self, action_space: gym.Space, seed: int = 0) -> None:
        self.action_space = action_space
        self.action_space.seed(seed)

    def predict(self, obs: Any, state: Any = None, episode_start: Any = None, deterministic: bool = False) -> Any:
        n = len(next(iter(obs.values()))) if isinstance(obs, dict) else len(obs)
        return np.array([self.action_space.sample() for _ in range(n)]), None
