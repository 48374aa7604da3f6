"""Turning what ``expert_data=`` was given into the demonstrations an algorithm trains on."""

from __future__ import annotations

import dataclasses
import pathlib
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from stable_baselines3.common.preprocessing import is_image_space
from stable_baselines3.common.type_aliases import GymEnv

from sb3_iq.data import ExpertData
from sb3_iq.data.io import PICKLE_SUFFIXES
from sb3_iq.paths import resolve_path

#: What ``expert_data=`` accepts: a file path, an :class:`ExpertData`, or imitation-style trajectories.
ExpertDataLike = str | pathlib.Path | ExpertData | Sequence[Any]


def time_limit_of(env: GymEnv | str | None) -> int | None:
    """The env's ``max_episode_steps`` (from its spec), if it can tell."""
    if env is None:
        return None
    if isinstance(env, str):
        return gym.spec(env).max_episode_steps
    try:
        spec = env.get_attr("spec", indices=[0])[0] if hasattr(env, "get_attr") else env.spec  # type: ignore[union-attr]
    except Exception:  # not every VecEnv can tell
        return None
    return getattr(spec, "max_episode_steps", None)


def load_expert_data(
    expert_data: ExpertDataLike,
    n_trajectories: int | None = None,
    subsample: int = 1,
    seed: int = 0,
    jitter: bool = False,
    max_episode_steps: int | None = None,
) -> ExpertData:
    """Turn whatever ``expert_data=`` was given into an :class:`ExpertData`.

    :param expert_data: a path to a demo file, an :class:`ExpertData`, or imitation-style trajectories
    :param n_trajectories: keep this many whole trajectories, chosen at random by ``seed`` (None: all)
    :param subsample: keep every ``subsample``-th transition of each trajectory
    :param seed: seed of the trajectory choice (and of the jittered subsampling)
    :param jitter: keep a random transition in each window of ``subsample`` instead of its first
    :param max_episode_steps: the env's time limit, to tell time-limit ends from terminations in formats that do not
        record them (imitation trajectories without infos, the authors' pickles)
    :return: the selected demonstrations
    """
    data = select_expert_data(expert_data, n_trajectories, seed, max_episode_steps)
    if subsample != 1:
        data = data.subsample(subsample, jitter=jitter, seed=seed)
    return data


def select_expert_data(
    expert_data: ExpertDataLike, n_trajectories: int | None, seed: int, max_episode_steps: int | None = None
) -> ExpertData:
    """`load_expert_data` without the subsampling: the chosen whole trajectories."""
    if isinstance(expert_data, str | pathlib.Path):
        if pathlib.Path(expert_data).suffix.lower() in PICKLE_SUFFIXES:
            raise ValueError(
                f"expert_data: {expert_data} is a pickle (the IQ-Learn authors' format), and unpickling executes code "
                "on load, so it is not opened from a path here. If you trust the file, load it yourself with "
                "ExpertData.load(path, allow_pickle=True, env=env) and pass the ExpertData, or .save() it as .npz once"
            )
        try:
            path = resolve_path(expert_data)
        except FileNotFoundError as err:
            raise FileNotFoundError(
                f"expert_data={str(expert_data)!r}: {err}. Record demos with `python -m sb3_iq.zoo record-expert` (or "
                "ExpertData.collect) and pass their file; through RL Zoo: -params expert_data:\"'path/to/demos.npz'\""
            ) from err
        return ExpertData.load(path, n_trajectories=n_trajectories, seed=seed, max_episode_steps=max_episode_steps)
    if isinstance(expert_data, ExpertData):
        data = expert_data
    elif isinstance(expert_data, Sequence) and len(expert_data) > 0 and hasattr(expert_data[0], "acts"):
        data = ExpertData.from_trajectories(expert_data, max_episode_steps=max_episode_steps)
    else:
        raise ValueError(
            f"expert_data must be a path, an ExpertData or a sequence of trajectories, got {type(expert_data).__name__}"
        )
    if n_trajectories is not None:
        data = data.select_trajectories(n_trajectories, seed=seed)
    return data


def spaces_from(
    env: GymEnv | str | None,
    expert_data: ExpertDataLike | None,
    observation_space: spaces.Space | None,
    action_space: spaces.Space | None,
) -> tuple[spaces.Space, spaces.Space]:
    """The observation and action spaces, from the env, the explicit spaces, or the demo's ``env_id``."""
    env_id = env if isinstance(env, str) else None
    if env is not None and env_id is None:
        return env.observation_space, env.action_space  # type: ignore[union-attr]
    if env_id is None and observation_space is not None and action_space is not None:
        return observation_space, action_space
    if env_id is None and expert_data is not None:
        data = expert_data if isinstance(expert_data, ExpertData) else load_expert_data(expert_data)
        env_id = data.metadata.get("env_id")
    if env_id is None:
        raise ValueError(
            "IQLearn needs the observation and action spaces: pass an env, or observation_space= and action_space=, "
            "or expert data whose metadata names its env_id"
        )
    probe = gym.make(env_id)
    try:
        return probe.observation_space, probe.action_space
    finally:
        probe.close()


def channel_first_like(data: ExpertData, observation_space: spaces.Space) -> ExpertData:
    """Transpose channel-last image demos when SB3 has wrapped the env in ``VecTransposeImage``.

    Demos are recorded from the env as it is (H, W, C); SB3 feeds CNN policies channel-first frames.
    """

    def transpose(obs: np.ndarray, space: spaces.Space) -> np.ndarray:
        shape = space.shape or ()
        channel_last = obs.ndim == 4 and len(shape) == 3 and obs.shape[1:] == (shape[1], shape[2], shape[0])
        if is_image_space(space, check_channels=False) and obs.shape[1:] != shape and channel_last:
            return np.transpose(obs, (0, 3, 1, 2))  # (N, H, W, C) -> (N, C, H, W)
        return obs

    obs: np.ndarray | dict[str, np.ndarray]
    next_obs: np.ndarray | dict[str, np.ndarray]
    if isinstance(observation_space, spaces.Dict) != isinstance(data.obs, dict):
        held = f"a dict (keys {sorted(data.obs)})" if isinstance(data.obs, dict) else f"an array of shape {data.obs_shape}"
        raise ValueError(f"expert_data: field 'obs' holds {held}, but the observation space is {observation_space}")
    if isinstance(observation_space, spaces.Dict):
        assert isinstance(data.obs, dict) and isinstance(data.next_obs, dict)
        if set(data.obs) != set(observation_space.spaces):
            raise ValueError(
                f"expert_data: field 'obs' has the keys {sorted(data.obs)}, the observation space"
                f" {sorted(observation_space.spaces)}"
            )
        obs = {key: transpose(value, observation_space[key]) for key, value in data.obs.items()}
        next_obs = {key: transpose(value, observation_space[key]) for key, value in data.next_obs.items()}
        changed = any(obs[key] is not data.obs[key] for key in obs)
    else:
        assert isinstance(data.obs, np.ndarray) and isinstance(data.next_obs, np.ndarray)
        obs, next_obs = transpose(data.obs, observation_space), transpose(data.next_obs, observation_space)
        changed = obs is not data.obs
    return dataclasses.replace(data, obs=obs, next_obs=next_obs) if changed else data


__all__ = [
    "ExpertDataLike",
    "channel_first_like",
    "load_expert_data",
    "select_expert_data",
    "spaces_from",
    "time_limit_of",
]
