"""The results page's tables from results rows: a cell's summary never mixes settings, and says which it shows."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
grid_report = pytest.importorskip("grid_report")

CELL = dict(env_id="InvertedDoublePendulum-v5", split="report", demos="InvertedDoublePendulum-v5", n_demos=1, subsample=1,
            online=True, budget=50_000, config="defaults", jitter=False)  # fmt: skip


def row(method: str, variant: str, final: float, **extra) -> dict:
    return dict(CELL, method=method, variant=variant, seed=0, final_return=final, best_return=final, normalised_final=final,
                normalised_best=final, **extra)  # fmt: skip


def test_the_summary_shows_a_cells_runs_of_earlier_defaults_only_until_it_is_re_run():
    old = row("iq", "terminal_value=zero", 0.7, superseded_default=True)
    tried = row("iq", "ent_coef=0.1", 0.5)  # a setting tried with --set: never in the summary
    groups = grid_report.grouped([old, tried, row("bc", "default", 0.1)])
    lines = grid_report.table(groups, list(groups), {"default"})
    assert any("| IQ-Learn (earlier defaults: terminal_value=zero) | 0.7 +- 0.0 |" in line for line in lines)
    assert not any("0.5 +- 0.0" in line for line in lines)
    assert any("| BC | 0.1 +- 0.0 |" in line for line in lines)

    groups = grid_report.grouped([old, tried, row("iq", "default", 0.9)])
    lines = grid_report.table(groups, list(groups), {"default"})
    assert any("| IQ-Learn | 0.9 +- 0.0 |" in line for line in lines)
    assert not any("earlier defaults" in line for line in lines)


def test_of_several_generations_of_earlier_defaults_the_summary_shows_the_latest():
    # Relabelled twice: once when one default changed, then again when a second one did
    oldest = row("iq", "target_clip=none+policy-mean-expert-term", 0.3, superseded_default=True)
    latest = row("iq", "policy-mean-expert-term", 0.6, superseded_default=True)
    groups = grid_report.grouped([oldest, latest, row("bc", "default", 0.1)])
    lines = grid_report.table(groups, list(groups), {"default"})
    assert any("| IQ-Learn (earlier defaults: policy-mean-expert-term) | 0.6 +- 0.0 |" in line for line in lines)
    assert not any("0.3 +- 0.0" in line for line in lines)


def test_the_paper_column_of_a_state_only_cell_is_table_8_and_not_the_figure_with_the_actions():
    hopper = dict(env_id="Hopper-v5", demos="Hopper-v5_sac-s1", n_demos=1, budget=300_000, config="iq.yml")
    with_actions = dict(row("iq", "default", 0.9), **hopper)
    states_only = dict(row("iq", "default", 0.8), **hopper, state_only=True)
    groups = grid_report.grouped([with_actions, states_only, dict(row("bc", "default", 0.1), **hopper)])
    lines = grid_report.table(groups, list(groups), {"default"})
    [iq_with_actions] = [line for line in lines if "| IQ-Learn | 0.9 +- 0.0 |" in line]
    [iq_states_only] = [line for line in lines if "| IQ-Learn | 0.8 +- 0.0 |" in line]
    [bc] = [line for line in lines if "| BC | 0.1 +- 0.0 |" in line]
    assert "states only" in iq_states_only and iq_states_only.endswith("| 2507 |")
    assert iq_with_actions.endswith("| 3546 |")
    assert bc.endswith("|  |")  # the paper has no cloning figure for this cell
