"""benchmarks/demo_rewards.py: a model's implicit reward on the demos it learned from and on the file's others."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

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
