"""One IQ-Learn run of the grid again, with its training metrics beside its curve: what moves when a curve falls.

The run is the grid's (same cell, settings and seed; training does not depend on the evaluations or on logging, so
its final policy is the grid row's to the last digit, which the script checks when the row is given), with SB3's
logger writing the ``train/`` metrics (docs/iq_learn.md, "Logged metrics") after every episode. Printed: per curve
point (every evaluation on the same states), the return and the means of the metrics over the steps since the point
before.

    python benchmarks/training_log.py --suite online-report --env Pendulum-v1 --seed 3
"""

from __future__ import annotations

import argparse
import csv
import tempfile
from pathlib import Path

import numpy as np
import torch as th
from grid import (
    CURVE_EPISODES,
    SUITES,
    Cell,
    Curve,
    CurveCallback,
    final_score,
    load_demos,
    make_model,
    settings_of,
)
from stable_baselines3.common.logger import configure

METRICS = ("reward_expert", "reward_agent", "q_expert", "q_agent", "value_expert", "value_agent", "chi2_loss")


def rerun_parser(description: str | None) -> argparse.ArgumentParser:
    """The arguments that name one grid run to run again: its suite, env, demo count and seed, and its row's final."""
    parser = argparse.ArgumentParser(description=description, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--suite", default="online-report")
    parser.add_argument("--env", default="Pendulum-v1")
    parser.add_argument("--demos", type=int, default=None, help="the cell's number of demos, where the suite has several")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--budget", type=int, default=None, help="default: the cell's")
    parser.add_argument("--expect-final", type=float, default=None, help="the grid row's final return, to check against")
    return parser


def named_cell(parser: argparse.ArgumentParser, args: argparse.Namespace) -> Cell:
    """The one cell that ``--suite``, ``--env`` and ``--demos`` name (a parser error otherwise)."""
    cells = [cell for cell in SUITES[args.suite][0] if cell.env_id == args.env and args.demos in (None, cell.n_demos)]
    if len(cells) != 1:
        parser.error(f"--suite {args.suite} --env {args.env} --demos {args.demos} names {len(cells)} cells, not one")
    return cells[0]


def print_final(cell: Cell, seed: int, final: float, expected: float | None) -> None:
    """The rerun's final return, and whether it is the grid row's (to the row's last digit that matters here)."""
    print(f"{cell.env_id}, {cell.split} demos `{cell.demos}`, {cell.n_demos} demos, seed {seed}: final {final:.2f}")
    if expected is not None:
        same = "the same" if abs(final - expected) < 0.005 else "NOT the same"
        print(f"the grid row's final: {expected:.2f} ({same})")


def main() -> None:
    parser = rerun_parser(__doc__)
    parser.add_argument("--every", type=int, default=None, help="steps between curve points (default: the cell's)")
    args = parser.parse_args()
    th.set_num_threads(1)
    cell = named_cell(parser, args)
    settings = settings_of(cell, {})
    model = make_model(cell, "iq", settings, args.seed, load_demos(cell, args.seed))
    curve = Curve(cell.env_id, args.seed, CURVE_EPISODES)
    with tempfile.TemporaryDirectory() as folder:
        model.set_logger(configure(folder, ["csv"]))
        budget, every = args.budget or cell.budget, args.every or cell.eval_every
        model.learn(budget, callback=[CurveCallback(curve, every)], log_interval=1)
        with open(Path(folder) / "progress.csv") as file:
            log = [row for row in csv.DictReader(file) if row.get("train/reward_expert")]
    final, _ = final_score(cell, model, args.seed)
    steps = np.array([float(row["time/total_timesteps"]) for row in log])
    print_final(cell, args.seed, final, args.expect_final)
    print("| steps | return | " + " | ".join(METRICS) + " |")
    print("|---" * (len(METRICS) + 2) + "|")
    previous = 0
    for step, value in curve.points:
        window = (steps > previous) & (steps <= step)
        means = [
            np.mean([float(log[i][f"train/{key}"]) for i in np.flatnonzero(window) if log[i].get(f"train/{key}")] or [np.nan])
            for key in METRICS
        ]
        print(f"| {step:,} | {value:.0f} | " + " | ".join(f"{mean:.3f}" for mean in means) + " |")
        previous = step


if __name__ == "__main__":
    main()
