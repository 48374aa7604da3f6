"""``benchmarks/irl.py correlation --model``: the reward correlation of a model trained elsewhere, over given checkpoints."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest
from stable_baselines3 import PPO

from sb3_iq import IQLearn, expert_data_path
from sb3_iq.data import ExpertData

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture
def irl(monkeypatch, tmp_path):
    monkeypatch.syspath_prepend(str(REPO / "benchmarks"))
    import irl

    monkeypatch.setattr(irl, "RESULTS", tmp_path / "irl.jsonl")
    monkeypatch.setattr(irl, "MODELS", tmp_path / "models")
    monkeypatch.setattr(irl, "CORRELATION_SOURCE", {})
    monkeypatch.setattr(irl, "ENVS", [])
    return irl


def run(irl, monkeypatch, *args: str) -> None:
    monkeypatch.setattr(sys, "argv", ["irl.py", *args])
    irl.CORRELATION_SOURCE.clear()
    irl.main()


def test_a_given_model_is_scored_over_the_given_checkpoints_and_the_random_policy(tmp_path, monkeypatch, irl):
    demos = ExpertData.load(expert_data_path("CartPole-v1_ppo"), n_trajectories=1, seed=0)
    IQLearn("MlpPolicy", "CartPole-v1", expert_data=demos, learning_starts=100, seed=0).learn(300).save(tmp_path / "iq.zip")
    for steps in (0, 64):
        learner = PPO("MlpPolicy", "CartPole-v1", n_steps=64, batch_size=32, n_epochs=1, seed=0)
        learner.learn(steps).save(tmp_path / f"rl_model_{steps}_steps.zip")
    args = ["correlation", "--env", "CartPole-v1", "--seeds", "0", "--model", str(tmp_path / "iq.zip"),
            "--policies", str(tmp_path / "rl_model_*_steps.zip"), "--policy-algo", "ppo", "--demos", "CartPole-v1_ppo",
            "--label", "300 steps; PPO checkpoints"]  # fmt: skip
    run(irl, monkeypatch, *args)
    [row] = [json.loads(line) for line in irl.RESULTS.read_text().splitlines()]
    assert row["model_source"] == "300 steps" and row["policy_source"] == "PPO checkpoints"
    assert row["policy_files"] == ["rl_model_0_steps.zip", "rl_model_64_steps.zip"]  # in training order
    assert row["n_policies"] == 3 and len(row["sums"]["true"]) == 15  # the two checkpoints and the random policy
    assert -1.0 <= row["pearson"] <= 1.0
    run(irl, monkeypatch, *args)  # the row is there: nothing is added
    assert len(irl.RESULTS.read_text().splitlines()) == 1
    run(irl, monkeypatch, *args, "--deterministic")  # the same policies' modes: a row of its own
    stochastic, deterministic = [json.loads(line) for line in irl.RESULTS.read_text().splitlines()]
    assert deterministic["policy_source"] == "PPO checkpoints, deterministic actions" and deterministic["deterministic"]
    assert not stochastic["deterministic"] and deterministic["sums"]["true"] != stochastic["sums"]["true"]


def test_a_missing_model_file_or_a_model_without_its_policies_is_refused(tmp_path, monkeypatch, irl):
    base = ["correlation", "--env", "CartPole-v1", "--seeds", "0", "--model", str(tmp_path / "none.zip")]
    with pytest.raises(SystemExit, match=r"none\.zip: no such file"):
        run(irl, monkeypatch, *base, "--policies", "x", "--demos", "d", "--label", "l")
    with pytest.raises(SystemExit, match="--policies, --demos and --label"):
        run(irl, monkeypatch, *base)
    with pytest.raises(SystemExit, match="--deterministic goes with correlation --model"):
        run(irl, monkeypatch, "correlation", "--env", "CartPole-v1", "--deterministic")
    with pytest.raises(SystemExit, match="--iq-set"):
        run(irl, monkeypatch, *base, "--policies", "x", "--demos", "d", "--label", "l", "--iq-set", "gamma=0.9")
