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

``--fresh-seeds 3 4`` adds the test on seeds no setting was chosen on: a setting passes when its window mean is above
the baseline's on each of those seeds and its mean normalised final over all the ``--seed`` seeds is above the
baseline's over the same seeds; where several pass, the one with the highest mean final is named::

    python benchmarks/screen.py --env Hopper-v5 --window 210000 300000 --min-normalised 0.5 --mean-normalised 0.83 \\
        --seed 0 1 2 3 4 --fresh-seeds 3 4 --variants default q_layer_norm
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


def entries_by_variant(per_seed: dict[int, list[dict[str, Any]]]) -> dict[str, dict[int, dict[str, Any]]]:
    """The screened entries regrouped: variant -> seed -> entry."""
    by_variant: dict[str, dict[int, dict[str, Any]]] = {}
    for seed, entries in per_seed.items():
        for entry in entries:
            by_variant.setdefault(entry["variant"], {})[seed] = entry
    return by_variant


def across_seeds(
    per_seed: dict[int, list[dict[str, Any]]], baseline: str = "default", seeds: list[int] | None = None
) -> list[dict[str, Any]]:
    """One entry per variant over the seeds screened: the seeds it has run and holds on, and its mean window mean
    beside the baseline's over the same seeds (None where the baseline lacks one of them)."""
    by_variant = entries_by_variant(per_seed)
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


def fresh_seed_test(
    per_seed: dict[int, list[dict[str, Any]]], fresh_seeds: list[int], seeds: list[int], baseline: str = "default"
) -> list[dict[str, Any]]:
    """One entry per variant but the baseline: its window mean beside the baseline's on each fresh seed, its mean
    normalised final beside the baseline's over all of ``seeds``, and whether it passes. Until the variant and the
    baseline have run every seed the entry is incomplete and does not pass; a fresh seed where its window mean is
    already at or below the baseline's decides that it fails (``failed_on``), whatever the seeds still to run."""
    by_variant = entries_by_variant(per_seed)
    base = by_variant.get(baseline, {})
    results = []
    for variant, runs in by_variant.items():
        if variant == baseline:
            continue
        complete = all(seed in runs and seed in base for seed in seeds)
        windows = {
            seed: (runs[seed]["mean"] if seed in runs else None, base[seed]["mean"] if seed in base else None)
            for seed in fresh_seeds
        }
        finals = [runs[seed]["normalised_final"] for seed in seeds if seed in runs]
        base_finals = [base[seed]["normalised_final"] for seed in seeds if seed in base]
        mean_final = float(np.mean(finals)) if finals else None
        base_final = float(np.mean(base_finals)) if base_finals else None
        above_on_each = complete and all(
            mine is not None and theirs is not None and mine > theirs for mine, theirs in windows.values()
        )
        above_final = complete and mean_final is not None and base_final is not None and mean_final > base_final
        failed_on = [seed for seed, (mine, theirs) in windows.items() if None not in (mine, theirs) and mine <= theirs]
        results.append(
            {
                "variant": variant,
                "windows": windows,
                "mean_final": mean_final,
                "baseline_final": base_final,
                "complete": complete,
                "above_on_each": above_on_each,
                "above_final": above_final,
                "failed_on": failed_on,
                "passes": above_on_each and above_final,
            }
        )
    return results


def fresh_seed_markdown(results: list[dict[str, Any]], fresh_seeds: list[int], seeds: list[int], baseline: str) -> list[str]:
    def figure(value: float | None) -> str:
        return "-" if value is None else f"{value:.2f}"

    over = ", ".join(map(str, seeds))
    header = "".join(f" window mean, seed {seed} ({baseline}'s) |" for seed in fresh_seeds)
    lines = [
        f"| setting |{header} mean normalised final, seeds {over} ({baseline}'s) | passes |",
        "|---|" + "---|" * (len(fresh_seeds) + 2),
    ]
    for entry in results:
        cells = "".join(f" {figure(mine)} ({figure(theirs)}) |" for mine, theirs in entry["windows"].values())
        if entry["passes"]:
            verdict = "yes"
        elif entry["failed_on"]:
            verdict = "no: window at or below on seed " + ", ".join(map(str, entry["failed_on"]))
        else:
            verdict = "not all seeds run" if not entry["complete"] else "no"
        lines.append(
            f"| {entry['variant']} |{cells} {figure(entry['mean_final'])} ({figure(entry['baseline_final'])}) | {verdict} |"
        )
    passing = [entry for entry in results if entry["passes"]]
    if passing:
        best = max(passing, key=lambda entry: entry["mean_final"])
        lines += ["", f"Passes with the highest mean final: {best['variant']} ({best['mean_final']:.2f})."]
    return lines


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
    parser.add_argument(
        "--fresh-seeds",
        type=int,
        nargs="+",
        help="also test each setting against the baseline on these seeds (they must be among --seed)",
    )
    args = parser.parse_args(argv)
    if args.window[0] > args.window[1]:
        parser.error(f"--window: the first step ({args.window[0]}) is after the last ({args.window[1]})")
    if args.fresh_seeds and not set(args.fresh_seeds) <= set(args.seed):
        parser.error(f"--fresh-seeds: {sorted(set(args.fresh_seeds) - set(args.seed))} not among --seed {args.seed}")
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
    if args.fresh_seeds:
        fresh = list(dict.fromkeys(args.fresh_seeds))
        results = fresh_seed_test(per_seed, fresh, seeds, args.baseline)
        title = f"Test on fresh seeds {', '.join(map(str, fresh))}:"
        blocks.append("\n".join([title, "", *fresh_seed_markdown(results, fresh, seeds, args.baseline)]))
    print("\n\n".join(blocks))
    if args.plot is not None:
        plot(per_seed, args)


if __name__ == "__main__":
    main()
