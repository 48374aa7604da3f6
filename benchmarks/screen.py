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

With several seeds (``--seed 0 1 2``) it prints one such table per seed and then one line per variant across them: the
seeds it has run, those where the rule holds, and the mean over seeds of the window means, beside the ``--baseline``
variant's (``default`` unless told) over the same seeds, which a setting must beat to become a default. ``--plot
PATH`` draws every variant's normalised evaluations against env steps, one panel per seed, the window shaded.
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
                "row": row,
            }
        )
    return entries


def across_seeds(
    per_seed: dict[int, list[dict[str, Any]]], baseline: str = "default", seeds: list[int] | None = None
) -> list[dict[str, Any]]:
    """One entry per variant over the seeds screened: the seeds it has run and holds on, and its mean window mean
    beside the baseline's over the same seeds (None where the baseline lacks one of them)."""
    by_variant: dict[str, dict[int, dict[str, Any]]] = {}
    for seed, entries in per_seed.items():
        for entry in entries:
            by_variant.setdefault(entry["variant"], {})[seed] = entry
    base = by_variant.get(baseline, {})
    summary = []
    for variant, runs in by_variant.items():
        run = sorted(runs)
        baseline_mean = None
        if all(seed in base for seed in run):
            baseline_mean = float(np.mean([base[seed]["mean"] for seed in run]))
        mean = float(np.mean([runs[seed]["mean"] for seed in run]))
        summary.append(
            {
                "variant": variant,
                "seeds": run,
                "holds_on": [seed for seed in run if runs[seed]["passes"]],
                "mean_of_means": mean,
                "baseline_mean": baseline_mean,
                "complete": run == sorted(per_seed if seeds is None else seeds),
                "beats_baseline": baseline_mean is not None and variant != baseline and mean > baseline_mean,
            }
        )
    return summary


def summary_markdown(summary: list[dict[str, Any]], seeds: list[int], baseline: str) -> list[str]:
    lines = [
        f"| setting | seeds run (of {', '.join(map(str, sorted(seeds)))}) | rule holds on | mean of window means |"
        f" {baseline}'s over the same seeds | holds on every seed and beats {baseline} |",
        "|---|---|---|---|---|---|",
    ]
    for entry in summary:
        base = "-" if entry["baseline_mean"] is None else f"{entry['baseline_mean']:.2f}"
        verdict = "yes" if entry["complete"] and entry["holds_on"] == entry["seeds"] and entry["beats_baseline"] else "no"
        if not entry["complete"]:
            verdict = "not all seeds run"
        lines.append(
            f"| {entry['variant']} | {', '.join(map(str, entry['seeds']))} | {', '.join(map(str, entry['holds_on'])) or '-'}"
            f" | {entry['mean_of_means']:.2f} | {base} | {verdict} |"
        )
    return lines


def plot(per_seed: dict[int, list[dict[str, Any]]], args: argparse.Namespace) -> None:
    """Each screened variant's normalised evaluations, one panel per seed, the rule's window shaded."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    seeds = sorted(seed for seed, entries in per_seed.items() if entries)
    # one colour per variant in every panel, and one legend for all of them
    variants = list(dict.fromkeys(entry["variant"] for seed in seeds for entry in per_seed[seed]))
    colours = {variant: f"C{i % 10}" for i, variant in enumerate(variants)}
    fig, axes = plt.subplots(1, len(seeds), figsize=(5.5 * len(seeds), 3.8), squeeze=False, sharey=True)
    for ax, seed in zip(axes[0], seeds, strict=True):
        for entry in per_seed[seed]:
            row = entry["row"]
            steps = [step for step, _ in row["curve"]]
            scores = [normalised(value, row) for _, value in row["curve"]]
            ax.plot(steps, scores, linewidth=1.2, color=colours[entry["variant"]], label=entry["variant"])
        ax.axvspan(*args.window, color="grey", alpha=0.12)
        ax.axhline(args.min_normalised, color="grey", linestyle=":", linewidth=0.8)
        ax.axhline(1.0, color="grey", linewidth=0.8)
        ax.set_title(f"{args.env}, {args.split} demos, {args.method}, seed {seed}", fontsize=9)
        ax.set_xlabel("env steps")
        ax.xaxis.set_major_formatter(matplotlib.ticker.FuncFormatter(lambda value, _: f"{value / 1000:g}k"))
    axes[0][0].set_ylabel("normalised return")
    handles = [matplotlib.lines.Line2D([], [], color=colours[variant], linewidth=1.2) for variant in variants]
    fig.legend(handles, variants, fontsize=7, loc="lower center", ncol=min(4, len(variants)), frameon=False)
    fig.tight_layout(rect=(0, 0.06 * ((len(variants) + 3) // 4), 1, 1))
    args.plot.parent.mkdir(parents=True, exist_ok=True)
    partial = args.plot.with_name(f".{args.plot.name}.partial{args.plot.suffix}")
    fig.savefig(partial, dpi=110)  # written whole, then renamed over the old plot
    plt.close(fig)
    partial.replace(args.plot)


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
    parser.add_argument("--seed", type=int, nargs="+", default=[0], help="one or more seeds (default: 0)")
    parser.add_argument("--baseline", default="default", help="the variant to beat across seeds (default: %(default)s)")
    parser.add_argument("--plot", type=Path, help="also draw the screened runs' curves to this PNG")
    parser.add_argument("--window", type=int, nargs=2, metavar=("FIRST_STEP", "LAST_STEP"), required=True)
    parser.add_argument("--min-normalised", type=float, required=True, help="the lowest evaluation allowed")
    parser.add_argument("--mean-normalised", type=float, required=True, help="the mean the window must reach")
    parser.add_argument("--variants", nargs="+", help="only these variants (as in the tables' setting column)")
    args = parser.parse_args(argv)
    if args.window[0] > args.window[1]:
        parser.error(f"--window: the first step ({args.window[0]}) is after the last ({args.window[1]})")
    rows = read_results(args.results)
    seeds = list(dict.fromkeys(args.seed))
    per_seed: dict[int, list[dict[str, Any]]] = {}
    seeds_run = {
        row["seed"] for row in rows if (row["env_id"], row["split"], row["method"]) == (args.env, args.split, args.method)
    }

    # Across several seeds one not run yet is shown as such; a single seed with no run is an error
    missing = [seed for seed in seeds if len(seeds) > 1 and seed not in seeds_run]
    try:
        for seed in seeds:
            if seed in missing:
                continue
            per_seed[seed] = screen(
                rows,
                args.env,
                args.split,
                args.method,
                seed,
                tuple(args.window),
                args.min_normalised,
                args.mean_normalised,
                args.variants,
            )
    except ValueError as error:
        parser.exit(2, f"{parser.prog}: error: {args.results}: {error}\n")
    blocks = []
    for seed, entries in per_seed.items():
        title = [f"Seed {seed}:", ""] if len(seeds) > 1 else []
        blocks.append("\n".join(title + markdown(entries, tuple(args.window))))
    blocks += [f"Seed {seed}: no run yet." for seed in missing]
    if len(seeds) > 1:
        summary = across_seeds(per_seed, args.baseline, seeds)
        blocks.append("\n".join(["Across seeds:", "", *summary_markdown(summary, seeds, args.baseline)]))
    print("\n\n".join(blocks))
    if args.plot is not None:
        plot(per_seed, args)


if __name__ == "__main__":
    main()
