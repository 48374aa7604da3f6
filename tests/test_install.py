"""The shipped demos and ``hyperparams/iq.yml`` are found from any working directory, installed or not."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
import venv
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]

# What a new user runs first (the README's Quickstart with a tiny budget), plus where everything came from.
FIRST_DAY = textwrap.dedent("""
    import pathlib, sys
    import torch
    torch.set_num_threads(1)
    import sb3_iq
    from sb3_iq import ExpertData, IQLearn, expert_data_path
    from sb3_iq.zoo import DEFAULT_CONFIG
    from stable_baselines3.common.evaluation import evaluate_policy

    demos = ExpertData.load("expert_data/CartPole-v1_ppo.npz", n_trajectories=7, subsample=20, seed=0)
    assert expert_data_path("CartPole-v1_ppo").is_file() and DEFAULT_CONFIG.is_file()
    model = IQLearn("MlpPolicy", "CartPole-v1", expert_data=demos, online=False, seed=0)
    model.learn(total_timesteps=50)
    evaluate_policy(model, model.get_env(), n_eval_episodes=1)
    model = IQLearn("MlpPolicy", "CartPole-v1", expert_data="expert_data/CartPole-v1.npz", n_expert_trajectories=1)
    print(pathlib.Path(sb3_iq.__file__).resolve())
    print(expert_data_path("CartPole-v1_ppo").resolve())
    print(DEFAULT_CONFIG.resolve())
    """)


def run_first_day(python: str, cwd: Path, env: dict[str, str] | None = None) -> list[Path]:
    result = subprocess.run([python, "-c", FIRST_DAY], cwd=cwd, capture_output=True, text=True, env=env, timeout=600)
    assert result.returncode == 0, result.stderr[-3000:]
    return [Path(line) for line in result.stdout.strip().splitlines()[-3:]]


def test_the_quickstart_works_from_another_directory(tmp_path):
    package, demo, config = run_first_day(sys.executable, tmp_path)
    assert package.is_relative_to(REPO) and demo.is_relative_to(REPO) and config.is_relative_to(REPO)


@pytest.mark.slow
def test_a_non_editable_install_carries_the_demos_and_hyperparameters(tmp_path):
    # A venv that sees this machine's packages (torch, SB3, ...) but gets its own, non-editable copy of sb3_iq.
    env_dir = tmp_path / "venv"
    # No pip of its own: ensurepip's bundled setuptools would shadow this machine's newer one, which builds the wheel.
    venv.create(env_dir, system_site_packages=True, with_pip=False)
    python = str(env_dir / "bin" / "python")
    subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "--python",
            python,
            "install",
            "--quiet",
            "--no-deps",
            "--no-build-isolation",
            str(REPO),
        ],
        check=True,
        timeout=600,
        env={**os.environ, "PIP_DISABLE_PIP_VERSION_CHECK": "1"},
    )
    elsewhere = tmp_path / "somewhere-else"
    elsewhere.mkdir()
    package, demo, config = run_first_day(python, elsewhere)
    site = env_dir / "lib"
    assert package.is_relative_to(site), package
    assert demo.is_relative_to(site) and config.is_relative_to(site), (demo, config)
    # And RL Zoo's main job through the installed launcher, from that directory, on the shipped YAML and demos.
    result = subprocess.run(
        [python, "-m", "sb3_iq.zoo", "train", "--algo", "iq", "--env", "CartPole-v1", "-n", "200", "--num-threads", "1"],
        cwd=elsewhere,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert result.returncode == 0, result.stderr[-3000:]
    assert (elsewhere / "logs" / "iq" / "CartPole-v1_1" / "CartPole-v1.zip").is_file()
