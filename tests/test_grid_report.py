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
