"""The scripts that look behind a curve: its evaluation states (curve_states.py), its noise (best_noise.py), its metrics
(training_log.py)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]


def script(*args: str) -> str:
    result = subprocess.run(
        [sys.executable, *args], cwd=REPO / "benchmarks", capture_output=True, text=True, timeout=600, check=False
    )
    assert result.returncode == 0, result.stderr[-3000:]
    return result.stdout


@pytest.fixture
def curve_states(monkeypatch: pytest.MonkeyPatch):
    monkeypatch.syspath_prepend(str(REPO / "benchmarks"))
    import curve_states

    return curve_states


def test_curve_states_finds_curves_that_follow_their_states(curve_states, tmp_path):
    # A row whose points fall by 100 per radian of its states' mean |angle| correlates -1 with them; a row that
    # carries curve_states (its points started from the same states) is left out.
    hardness = curve_states.initial_state_hardness(0, 10)
    row = {"env_id": "Pendulum-v1", "seed": 0, "curve": [[2000 * (i + 1), -100.0 * h] for i, h in enumerate(hardness)]}
    fixed = {**row, "curve_states": "fixed", "curve": [[2000 * (i + 1), 100.0 * h] for i, h in enumerate(hardness)]}
    results = tmp_path / "grid.jsonl"
    results.write_text(json.dumps(row) + "\n" + json.dumps(fixed) + "\n")
    out = script("curve_states.py", "--results", str(results))
    assert "1 rows of Pendulum-v1" in out, out
    assert "with its states' mean |angle|: -1.00" in out and "return per radian of mean |angle|: -100" in out, out
    assert np.ptp(hardness) > 0.5  # the draws differ enough for the curve to follow them


def test_best_noise_prints_a_fixed_policys_points_and_best():
    out = script("best_noise.py", "--env", "CartPole-v1", "--bc-steps", "2000")
    (line,) = [line for line in out.splitlines() if line.startswith("| CartPole-v1")]
    points, mean, std, best, ratio = (float(cell) for cell in line.strip("|").split("|")[1:])
    assert points == 10 and best >= mean > 0.1 and std >= 0, line
    assert ratio == pytest.approx(mean / best, abs=0.01), line


def test_training_log_sets_the_metrics_beside_each_curve_point():
    out = script(
        "training_log.py",
        "--suite",
        "offline-report",
        "--env",
        "CartPole-v1",
        "--demos",
        "1",
        "--budget",
        "400",
        "--every",
        "200",
    )
    lines = [line for line in out.splitlines() if line.startswith("| 200") or line.startswith("| 400")]
    assert len(lines) == 2, out
    cells = lines[1].strip("|").split("|")
    assert len(cells) == 9 and np.isfinite(float(cells[2])), lines  # the expert's reward is logged offline too
