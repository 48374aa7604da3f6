"""The online probe benchmark (benchmarks/online_probe.py) at a tiny budget: one row with a point per probe."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def test_the_probe_records_the_q_functions_statistics(tmp_path):
    results = tmp_path / "probe.jsonl"
    command = [sys.executable, "online_probe.py", "--steps", "1200", "--every", "600", "--results", str(results),
               "--set", "learning_starts=100", "--set", "policy_kwargs={'net_arch': [16, 16]}"]  # fmt: skip
    done = subprocess.run(command, cwd=REPO / "benchmarks", capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    (row,) = [json.loads(line) for line in results.read_text().splitlines()]
    assert row["demos"] == "CartPole-v1" and row["overrides"]["learning_starts"] == 100
    assert [point["step"] for point in row["points"]] == [600, 1200]
    for point in row["points"]:
        assert all(math.isfinite(value) for value in point.values())
        assert 0 <= point["greedy_left"] <= 1 and point["episode_length"] > 0 and point["eval"] >= 8
