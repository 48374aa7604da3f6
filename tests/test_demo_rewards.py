"""benchmarks/demo_rewards.py: a model's implicit reward on the demos it learned from and on the file's others."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np

from sb3_iq import IQLearn, expert_data_path
from sb3_iq.data import ExpertData

REPO = Path(__file__).resolve().parents[1]


def test_the_run_s_demos_are_told_apart_from_the_file_s_others(tmp_path):
    demos = ExpertData.load(expert_data_path("CartPole-v1_ppo"), n_trajectories=2, seed=3)
    model = IQLearn("MlpPolicy", "CartPole-v1", expert_data=demos, online=False, seed=0)
    model.learn(500)
    model.save(tmp_path / "model.zip")
    result = subprocess.run(
        [sys.executable, "benchmarks/demo_rewards.py", str(tmp_path / "model.zip"), "--demos", "CartPole-v1_ppo",
         "--n", "2", "--seed", "3", "--episodes", "1"],
        cwd=REPO, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr[-3000:]
    own = re.search(r"the run's 2 demos: (\d+) transitions, implicit reward per step ([-+.\d]+)", result.stdout)
    others = re.search(r"the file's (\d+) other demos: (\d+) transitions", result.stdout)
    assert own and others, result.stdout
    every = ExpertData.load(expert_data_path("CartPole-v1_ppo"))
    assert int(own[1]) == len(demos) and int(others[2]) == len(every) - len(demos)
    assert int(others[1]) == every.n_trajectories - 2
    expected = model.recover_reward(demos.obs, demos.acts, demos.next_obs, demos.terminated).mean()
    assert abs(float(own[2]) - expected) < 1e-3
    assert re.search(r"accuracy \d\.\d{3}", result.stdout) and "episode 0: return" in result.stdout
    ends = re.search(r"(\d+) of them end in a termination", result.stdout)
    assert ends and int(ends[1]) == int(demos.terminated.sum()), result.stdout


def test_the_agent_s_terminations_are_scored_from_its_replay_buffer(tmp_path):
    demos = ExpertData.load(expert_data_path("CartPole-v1_ppo"), n_trajectories=1, seed=0)
    model = IQLearn("MlpPolicy", "CartPole-v1", expert_data=demos, learning_starts=100, seed=0)
    assert model.terminal_value == "learned"
    model.learn(600)
    model.save(tmp_path / "model.zip")
    model.save_replay_buffer(tmp_path / "buffer.pkl")
    results = tmp_path / "figures.jsonl"
    result = subprocess.run(
        [sys.executable, "benchmarks/demo_rewards.py", str(tmp_path / "model.zip"), "--demos", "CartPole-v1_ppo",
         "--n", "1", "--seed", "0", "--episodes", "1", "--replay-buffer", str(tmp_path / "buffer.pkl"),
         "--agent-transitions", "400", "--results", str(results)],
        cwd=REPO, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr[-3000:]
    (row,) = [json.loads(line) for line in results.read_text().splitlines()]
    buffer = model.replay_buffer
    rows = slice(200, 600)  # the latest 400 of the 600 transitions
    terminated = buffer.dones[rows, 0] * (1 - buffer.timeouts[rows, 0])
    rewards = model.recover_reward(
        buffer.observations[rows, 0], buffer.actions[rows, 0], buffer.next_observations[rows, 0], terminated
    )
    assert row["agent_transitions"] == 400 and row["terminations"] == int(terminated.sum()) > 0
    assert abs(row["absorbing_reward"] - model.absorbing_reward()) < 1e-6
    assert abs(row["reward_terminating"] - rewards[terminated > 0].mean()) < 1e-4
    assert abs(row["reward_agent"] - rewards.mean()) < 1e-4
    assert row["reward_before_termination"] is not None
    assert len(row["episode_returns"]) == 1 and "Q(s0, pi(s0))" in result.stdout


def test_the_steps_before_a_termination_stay_in_its_episode(monkeypatch):
    monkeypatch.syspath_prepend(str(REPO / "benchmarks"))
    import demo_rewards

    class Model:
        def absorbing_reward(self):
            return -0.5

    rewards = np.arange(10, dtype=float)
    terminated = np.zeros(10)
    terminated[[3, 9]] = 1
    dones = terminated.copy()
    dones[5] = 1  # a truncation: the episode that ends at 9 starts at 6
    figures = demo_rewards.termination_figures(Model(), rewards, terminated, dones)
    assert figures == {
        "absorbing_reward": -0.5,
        "terminations": 2,
        "reward_terminating": 6.0,  # (3 + 9) / 2
        "reward_before_termination": 4.0,  # steps 0-2 and 6-8
    }


def test_the_run_s_demos_that_end_in_a_termination_are_counted(tmp_path):
    # Acrobot's demos end at the goal, a termination; CartPole's above end by the time limit
    demos = ExpertData.load(expert_data_path("Acrobot-v1_ppo"), n_trajectories=3, seed=0)
    assert 0 < int(demos.terminated.sum()) <= 3
    model = IQLearn("MlpPolicy", "Acrobot-v1", expert_data=demos, online=False, seed=0)
    model.learn(200)
    model.save(tmp_path / "model.zip")
    results = tmp_path / "figures.jsonl"
    result = subprocess.run(
        [sys.executable, "benchmarks/demo_rewards.py", str(tmp_path / "model.zip"), "--demos", "Acrobot-v1_ppo",
         "--n", "3", "--seed", "0", "--episodes", "1", "--results", str(results)],
        cwd=REPO, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr[-3000:]
    (row,) = [json.loads(line) for line in results.read_text().splitlines()]
    assert row["own_demos_terminated"] == int(demos.terminated.sum())
    assert f"{row['own_demos_terminated']} of them end in a termination" in result.stdout
