"""``record-expert``: RL Zoo runs of any algorithm rolled out into ExpertData files."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from sb3_iq import ExpertData
from tests.zoo.helpers import run_zoo


def record(folder: Path, out: Path, *args: str, algo: str = "ppo", env_id: str = "CartPole-v1") -> ExpertData:
    run_zoo("record-expert", "--algo", algo, "--env", env_id, "-f", str(folder), "-o", str(out), *args)
    return ExpertData.load(out)


def test_record_expert_from_an_rl_zoo_ppo_run(
    ppo_cartpole_run: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    data = record(ppo_cartpole_run, tmp_path / "demos.npz", "--n-episodes", "4", "--deterministic", "--seed", "1")
    assert data.n_trajectories == 4
    assert data.metadata["zoo_algo"] == "ppo" and data.metadata["env_id"] == "CartPole-v1"
    assert data.metadata["model_path"].endswith("CartPole-v1_1/CartPole-v1.zip")
    out = capsys.readouterr().out
    assert f"mean return {np.mean(np.asarray(data.episode_returns)):.2f}" in out and str(tmp_path / "demos.npz") in out


def test_record_expert_min_return(ppo_cartpole_run: Path, tmp_path: Path) -> None:
    args = ("--stochastic", "--env-kwargs", "max_episode_steps:40", "--n-episodes", "3")
    data = record(ppo_cartpole_run, tmp_path / "good.npz", *args, "--min-return", "15")
    assert data.n_trajectories == 3
    assert np.all(np.asarray(data.episode_returns) >= 15)
    # Returns cannot exceed the 40-step time limit.
    with pytest.raises(ValueError, match="min_return"):
        record(ppo_cartpole_run, tmp_path / "none.npz", *args, "--min-return", "41", "--max-episodes", "3")
    assert not (tmp_path / "none.npz").exists()


def test_record_expert_checkpoints(ppo_cartpole_run: Path, tmp_path: Path) -> None:
    short = ("--n-episodes", "1", "--env-kwargs", "max_episode_steps:10")
    for flags, name in (
        (("--load-checkpoint", "128"), "rl_model_128_steps.zip"),
        (("--load-last-checkpoint",), "rl_model_256_steps.zip"),
    ):
        data = record(ppo_cartpole_run, tmp_path / "ckpt.npz", *flags, *short)
        assert data.metadata["model_path"].endswith(name)


def test_record_expert_from_a_normalized_iq_run(iq_pendulum_run: Path, tmp_path: Path) -> None:
    args = ("--n-episodes", "2", "--env-kwargs", "max_episode_steps:25")
    data = record(iq_pendulum_run, tmp_path / "pendulum.npz", *args, algo="iq", env_id="Pendulum-v1")
    assert data.metadata["algo"] == "IQLearnSAC"
    assert data.n_trajectories == 2 and len(data) == 50
    # Ended by the env's own TimeLimit: truncated, not terminated.
    assert data.truncated.sum() == 2 and not data.terminated.any()
    # Raw observations (cos, sin, angular velocity), not VecNormalize's.
    obs = np.asarray(data.obs)
    np.testing.assert_allclose(obs[:, 0] ** 2 + obs[:, 1] ** 2, 1.0, rtol=1e-5)
