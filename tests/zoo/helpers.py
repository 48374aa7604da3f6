"""Helpers of the RL Zoo integration's tests: tiny demo files and in-process launcher runs."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import torch as th

from sb3_iq import ExpertData
from sb3_iq.zoo.__main__ import main
from tests.random_policy import RandomPolicy

th.set_num_threads(1)


def random_demo_file(path: Path, env_id: str, n_episodes: int = 3, max_episode_steps: int = 50) -> Path:
    """Record random-policy episodes of ``env_id`` into ``path`` (native ``.npz``)."""
    env = gym.make(env_id, max_episode_steps=max_episode_steps)
    try:
        ExpertData.collect(RandomPolicy(env.action_space), env, n_episodes, seed=0).save(path)
    finally:
        env.close()
    return path


def run_zoo(*args: str) -> None:
    """``python -m sb3_iq.zoo ARGS`` in-process, one torch thread."""
    main([*args, *(("--num-threads", "1") if args[0] in ("train", "enjoy", "record_video", "record-expert") else ())])


#: Offline CartPole from hyperparams/iq.yml: 64 gradient steps, evaluated every 32.
CARTPOLE_OFFLINE = ("--algo", "iq", "--env", "CartPole-v1", "-n", "64", "--seed", "0", "--eval-freq", "32")


def iq_cartpole_params(demo: Path, *extra: str) -> tuple[str, ...]:
    """``-params`` of a tiny offline CartPole run on ``demo``."""
    return ("-params", f"expert_data:'{demo}'", "n_expert_trajectories:None", "expert_subsample:1", *extra)
