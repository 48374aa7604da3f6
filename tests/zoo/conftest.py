"""Fixtures of the RL Zoo integration's tests: tiny demo files and tiny runs, made once per test session."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from tests.zoo.helpers import CARTPOLE_OFFLINE, iq_cartpole_params, random_demo_file, run_zoo


@pytest.fixture(scope="session")
def cartpole_demo(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return random_demo_file(tmp_path_factory.mktemp("demos") / "CartPole-v1.npz", "CartPole-v1")


@pytest.fixture(scope="session")
def pendulum_demo(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return random_demo_file(tmp_path_factory.mktemp("demos") / "Pendulum-v1.npz", "Pendulum-v1", max_episode_steps=40)


@pytest.fixture(scope="session")
def iq_cartpole_run(tmp_path_factory: pytest.TempPathFactory, cartpole_demo: Path) -> Path:
    """The log folder (``-f``) of a tiny offline IQ-Learn CartPole run."""
    folder = tmp_path_factory.mktemp("logs")
    run_zoo("train", *CARTPOLE_OFFLINE, "-f", str(folder), "--eval-episodes", "2", *iq_cartpole_params(cartpole_demo))
    return folder


@pytest.fixture(scope="session")
def ppo_cartpole_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The log folder of a tiny RL Zoo PPO CartPole run (one 8 x 32 rollout), with checkpoints at 128 and 256 steps."""
    folder = tmp_path_factory.mktemp("logs")
    run_zoo(
        "train",
        *("--algo", "ppo", "--env", "CartPole-v1", "-n", "256", "-f", str(folder), "--seed", "0"),
        *("--eval-freq", "-1", "--save-freq", "128"),
    )
    return folder


@pytest.fixture()
def replay_buffers_built(monkeypatch: pytest.MonkeyPatch) -> list[int]:
    """The ``buffer_size`` of every SB3 replay buffer constructed while the test runs."""
    from stable_baselines3.common.buffers import ReplayBuffer

    sizes: list[int] = []
    original: Callable[..., None] = ReplayBuffer.__init__

    def counting_init(self: ReplayBuffer, buffer_size: int, *args: Any, **kwargs: Any) -> None:
        sizes.append(buffer_size)
        original(self, buffer_size, *args, **kwargs)

    monkeypatch.setattr(ReplayBuffer, "__init__", counting_init)
    return sizes


@pytest.fixture(scope="session")
def iq_pendulum_run(tmp_path_factory: pytest.TempPathFactory, pendulum_demo: Path) -> Path:
    """The log folder of a tiny online IQ-Learn Pendulum run with ``normalize: true`` (300 env steps)."""
    folder = tmp_path_factory.mktemp("logs")
    run_zoo(
        "train",
        *("--algo", "iq", "--env", "Pendulum-v1", "-n", "300", "-f", str(folder), "--seed", "0", "--eval-freq", "-1"),
        *("-params", f"expert_data:'{pendulum_demo}'", "n_expert_trajectories:2", "normalize:True"),
        *("learning_starts:100", "batch_size:32", "policy_kwargs:dict(net_arch=[32, 32])"),
    )
    return folder
