"""Tables and plots of the benchmark grid, made from its results file alone (``python benchmarks/grid.py report``).

- the block between ``<!-- grid:begin -->`` and ``<!-- grid:end -->`` of ``docs/benchmarks.md``: the summary table
  (report demos, default settings: final, best-of-training, normalised, their ratio, the paper's figure) and tables of
  the tune demos and of every other variant run;
- ``docs/images/offline_<split>.png`` (normalised score against the number of demos, final and best-of-training) and
  ``docs/images/online_curves.png`` (learning curves of the online cells);
- ``benchmarks/results/grid_checks.md``: the comparisons the grid was built to make (IQ-Learn against BC and SQIL
  cell by cell, final against best-of-training), for the developers' notes.
"""

from __future__ import annotations

import argparse
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np
from grid import PAPER, PAPER_STATE_ONLY, read_results

METHOD_ORDER = ("iq", "sqil", "bc", "gail")
METHOD_NAMES = {"iq": "IQ-Learn", "sqil": "SQIL", "bc": "BC", "gail": "GAIL"}
ENV_ORDER = (
    "CartPole-v1",
    "Acrobot-v1",
    "LunarLander-v3",
    "Pendulum-v1",
    "Hopper-v5",
    "HalfCheetah-v5",
    "Walker2d-v5",
    "Ant-v5",
    "InvertedDoublePendulum-v5",
    "MountainCarContinuous-v0",
    "Reacher-v5",
)
BEGIN, END = "<!-- grid:begin -->", "<!-- grid:end -->"


def _format_steps(value: float, _position: int) -> str:
    """Env steps as tick labels: 50k, not 50000 (wide numbers run into each other)."""
    return f"{value / 1000:g}k" if value >= 1000 else f"{value:g}"


def cell_key(row: dict[str, Any]) -> tuple[Any, ...]:
    return (row["env_id"], row["split"], row["demos"], row["n_demos"], row["subsample"], row["online"], row["budget"],
            row["config"], row["jitter"], row.get("state_only", False))  # fmt: skip


def sort_key(key: tuple[Any, ...]) -> tuple[Any, ...]:
    env, split, _, n_demos, *_ = key
    return (ENV_ORDER.index(env) if env in ENV_ORDER else len(ENV_ORDER), env, split != "report", n_demos)


def grouped(
    rows: list[dict[str, Any]], include_quick: bool = False
) -> dict[tuple[Any, ...], dict[tuple[str, str], list[dict[str, Any]]]]:
    """cell -> (method, variant) -> runs (``--quick`` runs left out unless asked for)."""
    groups: dict[tuple[Any, ...], dict[tuple[str, str], list[dict[str, Any]]]] = defaultdict(lambda: defaultdict(list))
    for row in rows:
        if include_quick or not row.get("quick"):
            groups[cell_key(row)][(row["method"], row["variant"])].append(row)
    return groups


def stats(runs: list[dict[str, Any]]) -> dict[str, float]:
    final = np.array([r["final_return"] for r in runs])
    best = np.array([r["best_return"] for r in runs])
    nfinal = np.array([r["normalised_final"] for r in runs])
    nbest = np.array([r["normalised_best"] for r in runs])
    return dict(
        final=final.mean(),
        final_std=final.std(),
        best=best.mean(),
        nfinal=nfinal.mean(),
        nfinal_std=nfinal.std(),
        nbest=nbest.mean(),
        ratio=nfinal.mean() / nbest.mean() if nbest.mean() > 0 else float("nan"),
        seeds=len(runs),
        nselected=(
            float(np.mean([r["normalised_selected"] for r in runs])) if all("normalised_selected" in r for r in runs) else None
        ),
    )


def describe(key: tuple[Any, ...]) -> str:
    env, _, demos, n_demos, subsample, online, budget, config, jitter, state_only = key
    stride = "whole" if subsample == 1 else f"every {subsample}th step" + (" (jittered)" if jitter else "")
    if state_only:
        stride += ", states only"
    mode = f"online, {budget // 1000}k env steps" if online else f"offline, {budget // 1000}k updates"
    settings = "library defaults" if config == "defaults" else "hyperparams/iq.yml"
    return f"{env} | {n_demos} {'demo' if n_demos == 1 else 'demos'}, {stride} | {mode}, {settings} | `{demos}`"


def paper_figure(env: str, n_demos: int, online: bool, method: str, state_only: bool = False) -> str:
    """The paper's figure for a cell: Table 8 for imitation from states alone (the paper has no baselines there)."""
    if state_only:
        value = PAPER_STATE_ONLY.get((env, n_demos)) if online and method == "iq" else None
    else:
        iq, bc = PAPER.get((env, n_demos, online), (None, None))
        value = iq if method == "iq" else bc if method == "bc" else None
    return "" if value is None else f"{value:g}"


def _differences(variant: str) -> int:
    """How many settings a relabelled variant's name says differ from today's defaults (``a=1+b=2``: 2)."""
    return len(variant.replace(",", "+").split("+"))


def superseded(methods: dict[tuple[str, str], list[dict[str, Any]]], method: str, variant: str) -> bool:
    """Runs of a method's most recent defaults of their time, relabelled when a default changed, in a cell not yet
    re-run: of several generations of earlier defaults, those that differ from today's in the fewest settings."""

    def is_earlier_default(name: str) -> bool:
        return all(r.get("superseded_default") for r in methods[(method, name)])

    if (method, "default") in methods or not is_earlier_default(variant):
        return False
    earlier = [name for (m, name) in methods if m == method and name != "default" and is_earlier_default(name)]
    return _differences(variant) == min(_differences(name) for name in earlier)


def table(groups: dict, keys: list, variants: set[str] | None, with_variant: bool = False) -> list[str]:
    """One line per (cell, method, variant); with ``variants={"default"}``, a method whose defaults changed after its
    runs in a cell shows those runs, named for the setting that differs from today's defaults."""
    head = "| env | demos | setting | demo file | method |" + (" variant |" if with_variant else "")
    head += " final return | best-of-training | normalised final | normalised best | final / best | seeds | paper |"
    if with_variant:
        head += " chosen on held-out demos (normalised) |"
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    for key in keys:
        methods = groups[key]
        for (method, variant), runs in sorted(methods.items(), key=lambda item: (METHOD_ORDER.index(item[0][0]), item[0][1])):
            name = METHOD_NAMES[method]
            if variants == {"default"} and variant != "default" and superseded(methods, method, variant):
                name += f" (earlier defaults: {variant})"
            elif variants is not None and variant not in variants:
                continue
            s = stats(runs)
            cells = describe(key) + f" | {name} |" + (f" {variant} |" if with_variant else "")
            lines.append(
                f"| {cells} {s['final']:.1f} +- {s['final_std']:.1f} | {s['best']:.1f} "
                f"| {s['nfinal']:.2f} +- {s['nfinal_std']:.2f} | {s['nbest']:.2f} | {s['ratio']:.2f} | {s['seeds']} "
                f"| {paper_figure(key[0], key[3], key[5], method, key[9])} |"
                + ((f" {s['nselected']:.2f} |" if s["nselected"] is not None else " - |") if with_variant else "")
            )
    return lines


def plot_offline(groups: dict, split: str, path: Path) -> bool:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    envs = [env for env in ENV_ORDER if any(k[0] == env and k[1] == split and not k[5] for k in groups)]
    if not envs:
        return False
    fig, axes = plt.subplots(1, len(envs), figsize=(4.2 * len(envs), 3.4), squeeze=False)
    for ax, env in zip(axes[0], envs, strict=True):
        keys = sorted((k for k in groups if k[0] == env and k[1] == split and not k[5] and not k[8]), key=lambda k: k[3])
        for method, color in (("iq", "tab:blue"), ("bc", "tab:orange")):
            xs, finals, final_stds, bests = [], [], [], []
            for key in keys:
                runs = groups[key].get((method, "default"))
                if runs:
                    s = stats(runs)
                    xs.append(key[3])
                    finals.append(s["nfinal"])
                    final_stds.append(s["nfinal_std"])
                    bests.append(s["nbest"])
            if xs:
                ax.errorbar(
                    xs, finals, yerr=final_stds, color=color, marker="o", capsize=3, label=f"{METHOD_NAMES[method]}, final"
                )
                ax.plot(xs, bests, color=color, linestyle="--", marker="x", label=f"{METHOD_NAMES[method]}, best of training")
        ax.set_title(env)
        ax.set_xscale("log")
        ax.set_xticks([1, 3, 10], ["1", "3", "10"])
        ax.set_xlabel("expert trajectories")
        ax.set_ylabel("normalised return")
        ax.axhline(1.0, color="grey", linewidth=0.8)
        ax.set_ylim(-0.2, 1.15)
    axes[0][0].legend(fontsize=7, loc="lower right")
    fig.suptitle(f"Offline, {'demos of an expert no setting was chosen on' if split == 'report' else 'tuning demos'}")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return True


def plot_online(groups: dict, path: Path) -> bool:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import FuncFormatter, MaxNLocator

    keys = sorted((k for k in groups if k[5] and k[1] == "report"), key=sort_key)
    if not keys:
        return False
    columns = min(4, len(keys))
    rows_n = (len(keys) + columns - 1) // columns
    fig, axes = plt.subplots(rows_n, columns, figsize=(4.2 * columns, 3.2 * rows_n), squeeze=False)
    colors = {"iq": "tab:blue", "sqil": "tab:green", "bc": "tab:orange", "gail": "tab:red"}
    for ax, key in zip(axes.flat, keys, strict=False):
        # Same method order (and so legend order) in every panel
        for method in METHOD_ORDER:
            runs = groups[key].get((method, "default"))
            if not runs:
                continue
            steps = sorted({step for run in runs for step, _ in run["curve"]})
            curves = []
            for run in runs:
                lookup = dict(map(tuple, run["curve"]))
                span = run["expert_return"] - run["random_return"]
                curves.append([(lookup.get(step, np.nan) - run["random_return"]) / span for step in steps])
            mean, std = np.nanmean(curves, axis=0), np.nanstd(curves, axis=0)
            ax.plot(steps, mean, color=colors[method], label=f"{METHOD_NAMES[method]} ({len(runs)})")
            ax.fill_between(steps, mean - std, mean + std, color=colors[method], alpha=0.15)
        state_only = ", state-only" if key[9] else ""
        ax.set_title(f"{key[0]}, {key[3]} {'demo' if key[3] == 1 else 'demos'}{state_only}", fontsize=9)
        ax.xaxis.set_major_formatter(FuncFormatter(_format_steps))
        ax.xaxis.set_major_locator(MaxNLocator(nbins=4))
        ax.set_xlabel("env steps")
        ax.set_ylabel("normalised return")
        ax.axhline(1.0, color="grey", linewidth=0.8)
        ax.legend(fontsize=7)
    for ax in list(axes.flat)[len(keys) :]:
        ax.axis("off")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return True


def checks(groups: dict) -> list[str]:
    """Cell by cell: IQ-Learn against BC and SQIL (default settings), and final against best-of-training."""
    lines = ["# Grid comparisons (made by `python benchmarks/grid.py report`)", ""]
    head = (
        "| env | demos | setting | demo file | split | IQ final (norm.) | IQ best (norm.) | final/best | BC final (norm.) "
        "| IQ >= BC | SQIL final (norm.) | seeds |"
    )
    lines += [head, "|" + "---|" * (head.count("|") - 1)]  # as table(): the separator follows the header
    for key in sorted(groups, key=sort_key):
        methods = groups[key]
        iq = methods.get(("iq", "default"))
        if not iq:
            continue
        s = stats(iq)
        bc = methods.get(("bc", "default"))
        sqil = methods.get(("sqil", "default"))
        bc_text = f"{stats(bc)['nfinal']:.2f}" if bc else "-"
        beats = "yes" if bc and s["nfinal"] >= stats(bc)["nfinal"] else ("no" if bc else "-")
        sqil_text = f"{stats(sqil)['nfinal']:.2f}" if sqil else "-"
        lines.append(
            f"| {describe(key)} | {key[1]} | {s['nfinal']:.2f} | {s['nbest']:.2f} | {s['ratio']:.2f} | {bc_text} "
            f"| {beats} | {sqil_text} | {s['seeds']} |"
        )
    return lines


def command_report(args: argparse.Namespace) -> None:
    rows = read_results(Path(args.results))
    groups = grouped(rows, include_quick=args.include_quick)
    images = Path(args.images)
    block = []
    report_keys = sorted((k for k in groups if k[1] == "report"), key=sort_key)
    tune_keys = sorted((k for k in groups if k[1] == "tune"), key=sort_key)
    block += ["### Summary: demos of an expert that no setting was chosen on", ""]
    block += table(groups, report_keys, {"default"})
    pictures = []
    for split in ("report", "tune"):
        if plot_offline(groups, split, images / f"offline_{split}.png"):
            pictures.append(f"![Offline, {split} demos](images/offline_{split}.png)")
    if plot_online(groups, images / "online_curves.png"):
        pictures.append("![Online learning curves](images/online_curves.png)")
    block += ["", *pictures, "", "### The tuning demos (the settings of hyperparams/iq.yml were chosen on these)", ""]
    block += table(groups, tune_keys, {"default"})
    others = {variant for key in groups for (_, variant) in groups[key] if variant != "default"}
    if others:
        block += ["", "### Other settings tried (with `--set`)", ""]
        block += table(groups, sorted(groups, key=sort_key), others, with_variant=True)
    doc = Path(args.doc)
    text = doc.read_text() if doc.exists() else f"{BEGIN}\n{END}\n"
    if BEGIN not in text or END not in text:
        raise SystemExit(f"{doc}: no {BEGIN} ... {END} block to write the tables into")
    head, rest = text.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    doc.write_text(head + BEGIN + "\n" + "\n".join(block) + "\n" + END + tail)
    checks_path = Path(args.results).parent / "grid_checks.md"
    checks_path.write_text("\n".join(checks(groups)) + "\n")
    print(f"wrote {doc}, {checks_path} and {len(pictures)} plots in {images}")


__all__ = ["command_report"]
