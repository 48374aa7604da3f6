"""A screening rule over the last evaluations of runs in the results file, for settings tried before any default changes.

A setting tried with ``grid.py run ... --set KEY=VALUE`` is kept for more seeds only if its evaluations late in
training are high enough and never too low, a rule written down before the run has any evaluation. This script applies
such a rule to the rows of ``grid.jsonl`` (one per run), so that the figures quoted for it come from the results file
and not from reading a curve by hand::

    python benchmarks/screen.py --env Hopper-v5 --split tune --method iq --seed 0 \\
        --window 210000 300000 --min-normalised 0.5 --mean-normalised 0.83

prints, for every variant of that env, split, method and seed, the final and best-of-training returns, the mean and
the minimum normalised evaluation in the window (``(return - random) / (expert - random)``, the run's demo file being
the expert) and whether the rule holds, as a markdown table. ``--variants`` limits it to some variants.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np
from grid import read_results

RESULTS = Path(__file__).parent / "results" / "grid.jsonl"


def normalised(value: float, row: dict[str, Any]) -> float:
    """A return as a fraction of the way from the uniform random policy's to the demo file's."""
    return (value - row["random_return"]) / (row["expert_return"] - row["random_return"])


def window_figures(row: dict[str, Any], start: int, stop: int) -> dict[str, Any]:
    """The evaluations of one run with ``start <= step <= stop``: their returns, normalised mean and minimum.

    :raises ValueError: when the run has no evaluation in the window
    """
    returns = [float(value) for step, value in row["curve"] if start <= step <= stop]
    if not returns:
        raise ValueError(
            f"{row['env_id']} {row['method']} {row['variant']} seed {row['seed']}: no evaluation between step {start}"
            f" and {stop} (its curve runs from {row['curve'][0][0]} to {row['curve'][-1][0]})"
        )
    scores = np.array([normalised(value, row) for value in returns])
    return {"returns": returns, "mean": float(scores.mean()), "min": float(scores.min())}


def screen(
    rows: list[dict[str, Any]],
    env: str,
    split: str,
    method: str,
    seed: int,
    window: tuple[int, int],
    min_normalised: float,
    mean_normalised: float,
    variants: list[str] | None = None,
) -> list[dict[str, Any]]:
    """One entry per matching run (the last row where a run appears twice): its figures and whether the rule holds."""
    runs: dict[str, dict[str, Any]] = {}
    for row in rows:
        if (row["env_id"], row["split"], row["method"], row["seed"]) != (env, split, method, seed):
            continue
        if variants is not None and row["variant"] not in variants:
            continue
        runs[row["variant"]] = row
    if not runs:
        raise ValueError(f"no run of {method} on {env} ({split} demos) with seed {seed} in the results")
    entries = []
    for variant, row in runs.items():
        figures = window_figures(row, *window)
        entries.append(
            {
                "variant": variant,
                "final": row["final_return"],
                "normalised_final": normalised(row["final_return"], row),
                "best": row["best_return"],
                "best_step": row["best_step"],
                **figures,
                "passes": figures["min"] >= min_normalised and figures["mean"] >= mean_normalised,
            }
        )
    return entries


def markdown(entries: list[dict[str, Any]], window: tuple[int, int]) -> list[str]:
    span = f"{window[0] // 1000}k-{window[1] // 1000}k"
    lines = [
        f"| setting | final (normalised) | best-of-training (step) | evaluations {span}: mean / min (normalised) | rule |"
        " returns |",
        "|---|---|---|---|---|---|",
    ]
    for entry in entries:
        returns = ", ".join(f"{value:.0f}" for value in entry["returns"])
        lines.append(
            f"| {entry['variant']} | {entry['final']:.1f} ({entry['normalised_final']:.2f}) | {entry['best']:.1f}"
            f" ({entry['best_step'] // 1000}k) | {entry['mean']:.2f} / {entry['min']:.2f} | "
            f"{'holds' if entry['passes'] else 'not met'} | {returns} |"
        )
    return lines


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--results", type=Path, default=RESULTS, help="the results file (default: %(default)s)")
    parser.add_argument("--env", required=True)
    parser.add_argument("--split", choices=("tune", "report"), default="tune")
    parser.add_argument("--method", default="iq")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--window", type=int, nargs=2, metavar=("FIRST_STEP", "LAST_STEP"), required=True)
    parser.add_argument("--min-normalised", type=float, required=True, help="the lowest evaluation allowed")
    parser.add_argument("--mean-normalised", type=float, required=True, help="the mean the window must reach")
    parser.add_argument("--variants", nargs="+", help="only these variants (as in the tables' setting column)")
    args = parser.parse_args(argv)
    if args.window[0] > args.window[1]:
        parser.error(f"--window: the first step ({args.window[0]}) is after the last ({args.window[1]})")
    try:
        entries = screen(
            read_results(args.results),
            args.env,
            args.split,
            args.method,
            args.seed,
            tuple(args.window),
            args.min_normalised,
            args.mean_normalised,
            args.variants,
        )
    except ValueError as error:
        parser.exit(2, f"{parser.prog}: error: {args.results}: {error}\n")
    print("\n".join(markdown(entries, tuple(args.window))))


if __name__ == "__main__":
    main()
