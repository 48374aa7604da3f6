"""benchmarks/screen.py: a screening rule applied to the late evaluations of runs in a results file."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def run_row(variant: str, curve: list[tuple[int, float]], seed: int = 0, final: float = 50.0) -> dict:
    return {
        "env_id": "Hopper-v5",
        "split": "tune",
        "method": "iq",
        "variant": variant,
        "seed": seed,
        "curve": [list(point) for point in curve],
        "final_return": final,
        "best_return": max(value for _, value in curve),
        "best_step": max(curve, key=lambda point: point[1])[0],
        "expert_return": 110.0,
        "random_return": 10.0,
    }


@pytest.fixture
def screen_module(monkeypatch):
    monkeypatch.syspath_prepend(str(REPO / "benchmarks"))
    import screen

    return screen


def test_the_window_s_mean_and_minimum_are_normalised_by_the_run_s_own_expert_and_random_returns(screen_module):
    # Normalised (return - 10) / 100: the window 20-40 holds 60, 110 and 90, i.e. 0.5, 1.0 and 0.8.
    row = run_row("default", [(10, 210.0), (20, 60.0), (30, 110.0), (40, 90.0)])
    figures = screen_module.window_figures(row, 20, 40)
    assert figures["returns"] == [60.0, 110.0, 90.0]
    assert figures["mean"] == pytest.approx((0.5 + 1.0 + 0.8) / 3)
    assert figures["min"] == pytest.approx(0.5)


def test_the_rule_needs_both_the_minimum_and_the_mean(screen_module):
    rows = [
        run_row("steady", [(10, 10.0), (20, 70.0), (30, 70.0)]),  # min 0.6, mean 0.6
        run_row("swinging", [(10, 10.0), (20, 110.0), (30, 20.0)]),  # min 0.1, mean 0.55
        run_row("other seed", [(10, 10.0), (20, 110.0), (30, 110.0)], seed=1),
    ]
    screened = screen_module.screen(rows, "Hopper-v5", "tune", "iq", 0, (20, 30), 0.5, 0.55)
    entries = {entry["variant"]: entry for entry in screened}
    assert set(entries) == {"steady", "swinging"}
    assert entries["steady"]["passes"] and not entries["swinging"]["passes"]
    strict = screen_module.screen(rows, "Hopper-v5", "tune", "iq", 0, (20, 30), 0.5, 0.65, variants=["steady"])
    assert [entry["passes"] for entry in strict] == [False]
    assert entries["steady"]["normalised_final"] == pytest.approx(0.4)


def test_a_run_written_twice_counts_once_and_the_later_row_wins(screen_module):
    rows = [run_row("default", [(10, 20.0)], final=20.0), run_row("default", [(10, 110.0)], final=110.0)]
    [entry] = screen_module.screen(rows, "Hopper-v5", "tune", "iq", 0, (0, 10), 0.9, 0.9)
    assert entry["final"] == 110.0 and entry["passes"]


def test_no_run_or_no_evaluation_in_the_window_is_an_error_naming_what_is_missing(screen_module):
    rows = [run_row("default", [(10, 20.0), (20, 30.0)])]
    with pytest.raises(ValueError, match="seed 3"):
        screen_module.screen(rows, "Hopper-v5", "tune", "iq", 3, (10, 20), 0.5, 0.5)
    with pytest.raises(ValueError, match=r"no evaluation between step 30 and 40.*from 10 to 20"):
        screen_module.screen(rows, "Hopper-v5", "tune", "iq", 0, (30, 40), 0.5, 0.5)


def test_the_command_line_prints_a_markdown_table_and_names_the_file_on_error(tmp_path, screen_module, capsys):
    results = tmp_path / "grid.jsonl"
    results.write_text(json.dumps(run_row("default", [(10000, 60.0), (20000, 110.0)])) + "\n")
    command = ["--results", str(results), "--env", "Hopper-v5", "--min-normalised", "0.5", "--mean-normalised", "0.7"]
    screen_module.main([*command, "--window", "10000", "20000"])
    assert "| default | 50.0 (0.40) | 110.0 (20k) | 0.75 / 0.50 | holds | 60, 110 |" in capsys.readouterr().out
    for window, messages in ((["30000", "40000"], [str(results), "no evaluation"]), (["20000", "10000"], ["--window"])):
        with pytest.raises(SystemExit) as exited:
            screen_module.main([*command, "--window", *window])
        error = capsys.readouterr().err
        assert exited.value.code == 2 and all(message in error for message in messages), error


def test_across_seeds_a_setting_must_hold_on_every_seed_and_beat_the_baseline_over_the_same_seeds(screen_module):
    # Normalised (return - 10) / 100 over the window 20-30
    rows = [
        run_row("default", [(20, 60.0), (30, 60.0)], seed=0),  # 0.5
        run_row("default", [(20, 80.0), (30, 80.0)], seed=1),  # 0.7
        run_row("steady", [(20, 90.0), (30, 90.0)], seed=0),  # 0.8
        run_row("steady", [(20, 70.0), (30, 70.0)], seed=1),  # 0.6
        run_row("one seed", [(20, 110.0), (30, 110.0)], seed=0),
    ]
    per_seed = {seed: screen_module.screen(rows, "Hopper-v5", "tune", "iq", seed, (20, 30), 0.55, 0.55) for seed in (0, 1)}
    summary = {entry["variant"]: entry for entry in screen_module.across_seeds(per_seed)}
    steady = summary["steady"]
    assert steady["seeds"] == [0, 1] and steady["holds_on"] == [0, 1] and steady["complete"]
    assert steady["mean_of_means"] == pytest.approx(0.7) and steady["baseline_mean"] == pytest.approx(0.6)
    assert steady["beats_baseline"]
    assert summary["default"]["holds_on"] == [1] and not summary["default"]["beats_baseline"]
    assert not summary["one seed"]["complete"] and summary["one seed"]["baseline_mean"] == pytest.approx(0.5)
    lines = screen_module.summary_markdown(list(summary.values()), [0, 1], "default")
    assert "| steady | 0, 1 | 0, 1 | 0.70 | 0.60 | yes |" in lines
    assert "| one seed | 0 | 0 | 1.00 | 0.50 | not all seeds run |" in lines


def test_several_seeds_on_the_command_line_show_a_seed_not_run_yet_and_draw_the_plot(tmp_path, screen_module, capsys):
    results = tmp_path / "grid.jsonl"
    rows = [run_row("default", [(10000, 60.0), (20000, 110.0)], seed=0), run_row("default", [(10000, 60.0)], seed=1)]
    results.write_text("".join(json.dumps(row) + "\n" for row in rows))
    plot = tmp_path / "images" / "screen.png"
    command = ["--results", str(results), "--env", "Hopper-v5", "--min-normalised", "0.5", "--mean-normalised", "0.7"]
    screen_module.main([*command, "--window", "10000", "20000", "--seed", "0", "1", "2", "--plot", str(plot)])
    out = capsys.readouterr().out
    assert "Seed 2: no run yet." in out
    assert "| default | 0, 1 | 0 | 0.62 | 0.62 | not all seeds run |" in out
    assert plot.stat().st_size > 0 and list(plot.parent.iterdir()) == [plot]


def test_on_fresh_seeds_a_setting_must_beat_the_baseline_s_window_on_each_and_its_mean_final_over_all(screen_module):
    # Normalised (return - 10) / 100; window 20-30; finals normalised the same way
    def row(variant, seed, window_return, final):
        return run_row(variant, [(20, window_return), (30, window_return)], seed=seed, final=final)

    rows = [
        row("default", 0, 60.0, 60.0),  # window 0.5, final 0.5
        row("default", 1, 60.0, 60.0),
        row("default", 2, 60.0, 60.0),
        row("wins", 0, 50.0, 90.0),  # worse window on the old seed does not matter; final 0.8
        row("wins", 1, 70.0, 90.0),  # 0.6 > 0.5 on fresh seed 1
        row("wins", 2, 80.0, 90.0),
        row("better", 0, 70.0, 110.0),  # finals 1.0
        row("better", 1, 70.0, 110.0),
        row("better", 2, 70.0, 110.0),
        row("one fresh seed short", 0, 90.0, 110.0),
        row("one fresh seed short", 1, 90.0, 110.0),
        row("one fresh seed short", 2, 55.0, 110.0),  # 0.45 < 0.5 on seed 2
        row("not run everywhere", 1, 110.0, 110.0),
        row("not run everywhere", 2, 110.0, 110.0),
        row("already short", 0, 90.0, 110.0),  # seed 2 not run yet, but seed 1 already decides: 0.5 is not above 0.5
        row("already short", 1, 60.0, 110.0),
    ]
    per_seed = {seed: screen_module.screen(rows, "Hopper-v5", "tune", "iq", seed, (20, 30), 0.0, 0.0) for seed in (0, 1, 2)}
    results = {entry["variant"]: entry for entry in screen_module.fresh_seed_test(per_seed, [1, 2], [0, 1, 2])}
    assert "default" not in results
    assert results["wins"]["passes"] and results["wins"]["mean_final"] == pytest.approx(0.8)
    assert results["wins"]["windows"][1] == (pytest.approx(0.6), pytest.approx(0.5))
    assert results["better"]["passes"]
    assert not results["one fresh seed short"]["passes"] and results["one fresh seed short"]["above_final"]
    assert not results["not run everywhere"]["complete"] and not results["not run everywhere"]["passes"]
    lines = screen_module.fresh_seed_markdown(list(results.values()), [1, 2], [0, 1, 2], "default")
    assert "| wins | 0.60 (0.50) | 0.70 (0.50) | 0.80 (0.50) | yes |" in lines
    assert "| not run everywhere | 1.00 (0.50) | 1.00 (0.50) | 1.00 (0.50) | not all seeds run |" in lines
    assert results["one fresh seed short"]["failed_on"] == [2] and results["wins"]["failed_on"] == []
    assert "| one fresh seed short | 0.80 (0.50) | 0.45 (0.50) | 1.00 (0.50) | no: window at or below on seed 2 |" in lines
    assert not results["already short"]["complete"] and results["already short"]["failed_on"] == [1]
    assert "| already short | 0.50 (0.50) | - (0.50) | 1.00 (0.50) | no: window at or below on seed 1 |" in lines
    assert lines[-1] == "Passes with the highest mean final: better (1.00)."


def test_fresh_seeds_must_be_among_the_seeds_screened(tmp_path, screen_module, capsys):
    results = tmp_path / "grid.jsonl"
    results.write_text(json.dumps(run_row("default", [(10000, 60.0)])) + "\n")
    command = ["--results", str(results), "--env", "Hopper-v5", "--min-normalised", "0.5", "--mean-normalised", "0.7"]
    with pytest.raises(SystemExit) as exited:
        screen_module.main([*command, "--window", "0", "10000", "--seed", "0", "1", "--fresh-seeds", "3"])
    assert exited.value.code == 2 and "--fresh-seeds: [3] not among --seed" in capsys.readouterr().err
