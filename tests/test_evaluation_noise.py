"""The scripts that look behind a curve: its evaluation states (curve_states.py), its noise (best_noise.py), its metrics
(training_log.py), its episodes state by state (per_state.py)."""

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


class _ConstantTorque:
    """A policy that always pushes with the same torque: its return depends only on where the episodes start."""

    def predict(self, obs, state=None, episode_start=None, deterministic=False):
        return np.full((len(obs), 1), 0.5, dtype=np.float32), None


def test_per_state_rolls_out_from_the_curves_own_states(monkeypatch: pytest.MonkeyPatch):
    monkeypatch.syspath_prepend(str(REPO / "benchmarks"))
    import grid
    import per_state

    curve = grid.Curve("Pendulum-v1", 3, 10)
    curve(_ConstantTorque(), 0)
    episodes = per_state.roll_out(_ConstantTorque(), "Pendulum-v1", curve.env_seed, 10)
    assert episodes.obs.shape == (10, 200, 3) and episodes.actions.shape == (10, 200, 1)
    # the same 10 starts as the curve's point: the same mean return, episode by episode summed
    assert episodes.returns.mean() == pytest.approx(curve.points[0][1], rel=1e-6)
    assert len(set(np.round(episodes.obs[:, 0, 2], 6))) == 10  # ten different initial states
    # each transition's next state is the following one's state, also at the end (the true last observation)
    np.testing.assert_allclose(episodes.next_obs[:, :-1], episodes.obs[:, 1:])
    angle, velocity, torque, upright = per_state.pendulum_behaviour(episodes)
    assert torque == pytest.approx(0.5) and 0 <= upright <= 1 and angle > 0 and velocity > 0


def test_pusher_behaviour_reads_the_arm_object_and_goal_from_the_observation(monkeypatch: pytest.MonkeyPatch):
    monkeypatch.syspath_prepend(str(REPO / "benchmarks"))
    import per_state

    next_obs = np.zeros((1, 2, 23), dtype=np.float32)
    next_obs[0, :, 14:17] = [[0.0, 0.0, 0.0], [0.3, 0.0, 0.0]]  # fingertip
    next_obs[0, :, 17:20] = [[0.3, 0.4, 0.0], [0.3, 0.0, 0.0]]  # object: 0.5 from the tip, then at it
    next_obs[0, :, 20:23] = [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]  # goal at the origin: 0.5, then 0.3 from the object
    actions = np.array([[[1.0] * 7, [0.0] * 7]], dtype=np.float32)
    episodes = per_state.Episodes(next_obs, actions, next_obs, np.zeros((1, 2)))
    to_goal, last, to_puck, control = per_state.pusher_behaviour(episodes)
    assert (to_goal, last, to_puck, control) == pytest.approx((0.4, 0.3, 0.25, 3.5))
