"""Tables and plots of ``benchmarks/irl.py`` and the state-only and ablation cells of the grid, into ``docs/irl.md``.

Made from ``benchmarks/results/irl.jsonl`` and ``benchmarks/results/grid.jsonl`` alone; the block between
``<!-- irl:begin -->`` and ``<!-- irl:end -->`` of ``docs/irl.md`` is rewritten, the plots go to ``docs/images/``.
"""

from __future__ import annotations

import json
import textwrap
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np
from grid import PAPER_STATE_ONLY, PAPER_STATE_ONLY_STD

from sb3_iq.envs.point_maze import PointMaze
from sb3_iq.iq import IQLearnSAC
from sb3_iq.iq.options import STATE_ONLY_EXPERT_TERMS

DOC = Path(__file__).resolve().parents[1] / "docs" / "irl.md"
GRID = Path(__file__).resolve().parent / "results" / "grid.jsonl"
BEGIN, END = "<!-- irl:begin -->", "<!-- irl:end -->"


def _rows(path: Path) -> list[dict[str, Any]]:
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()] if path.exists() else []


def _mean_std(values: list[float]) -> str:
    return f"{np.mean(values):.1f} +- {np.std(values):.1f}" if values else "-"


def loop_table(rows: list[dict[str, Any]]) -> list[str]:
    runs = [r for r in rows if r["experiment"] == "loop"]
    if not runs:
        return []
    lines = ["| method | return over 20 episodes (mean +- std over seeds) | action in s2 (per seed) | seeds | paper |",
             "|---|---|---|---|---|"]  # fmt: skip
    paper = {"bc": "54 +- 5", "sqil": "100 +- 0", "iq": "100 +- 0"}
    names = {"bc": "BC", "sqil": "SQIL", "iq": "IQ-Learn (online, chi^2)"}
    settings = sorted({_iq_setting(r) for r in runs if r["method"] == "iq"} - {"default"})
    for method, setting in [("bc", "default"), ("sqil", "default"), ("iq", "default"), *(("iq", name) for name in settings)]:
        ms = [r for r in runs if r["method"] == method and _iq_setting(r) == setting]
        if ms:
            actions = ", ".join(f"a{r['action_in_s2']}" for r in sorted(ms, key=lambda r: r["seed"]))
            name, reported = (names[method], paper[method]) if setting == "default" else (f"{names[method]}, {setting}", "-")
            lines.append(f"| {name} | {_mean_std([r['mean_return'] for r in ms])} | {actions} | {len(ms)} | {reported} |")
    return lines


#: The grid world rows' timing: both solvers timed after an untimed first call (earlier rows timed the first call too,
#: which carried the process's torch start-up)
WARM_TIMING = "after a warm-up call"


def gridworld_table(rows: list[dict[str, Any]], images: Path) -> list[str]:
    # rows of the current form only: earlier ones averaged IQ-Learn's r(s, a) over the true expert's policy, or timed
    # each process's first torch call (its start-up) as IQ-Learn's
    runs = [r for r in rows if r["experiment"] == "gridworld" and r.get("iq_state_reward") == "own policy"]
    runs = [r for r in runs if r.get("timing") == WARM_TIMING] or runs
    if not runs:
        return []
    lines = ["| demos | method | correlation with the cells' rewards | with the expert's expected reward | seconds | seeds |",
             "|---|---|---|---|---|---|"]  # fmt: skip
    for demos in ("exact occupancy", "20 episodes"):
        rs = [r for r in runs if r.get("demos", "20 episodes") == demos]
        if not rs:
            continue
        for name, key in (("tabular IQ-Learn", "iq"), ("MaxEnt IRL", "maxent")):
            lines.append(f"| {demos} | {name} | {np.mean([r[f'{key}_correlation'] for r in rs]):.2f} | "
                         f"{np.mean([r[f'{key}_correlation_expected'] for r in rs]):.2f} | "
                         f"{np.mean([r[f'{key}_seconds'] for r in rs]):.2f} | {len(rs)} |")  # fmt: skip
        lines.append(
            f"| {demos} | (IQ-Learn against MaxEnt IRL) | {np.mean([r['iq_maxent_correlation'] for r in rs]):.2f} | | | |"
        )
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    first = next((r for r in runs if r.get("demos") == "exact occupancy"), runs[0])["rewards"]
    size = round(len(first["true"]) ** 0.5)
    fig, axes = plt.subplots(1, 3, figsize=(10, 3.2))
    for ax, (name, title) in zip(axes, (("true", "true reward"), ("iq", "IQ-Learn"), ("maxent", "MaxEnt IRL")), strict=True):
        image = ax.imshow(np.array(first[name]).reshape(size, size), cmap="viridis")
        ax.set_title(title)
        ax.set_xticks([])
        ax.set_yticks([])
        fig.colorbar(image, ax=ax, fraction=0.046)
    fig.tight_layout()
    fig.savefig(images / "irl_gridworld.png", dpi=110)
    plt.close(fig)
    return [*lines, "", "![Grid world rewards](images/irl_gridworld.png)"]


def _iq_setting(row: dict[str, Any]) -> str:
    overrides = row.get("iq_overrides") or {}
    return ", ".join(f"{key}={value}" for key, value in sorted(overrides.items())) or "default"


def _reward_setting(row: dict[str, Any]) -> str:
    """The IQ-Learn setting of a row that used recovered rewards (or of the model they came from), and their form:
    relative to the absorbing state's reward (the wrapper's default), or Eq. 11 as it is (rows recorded before the
    wrapper offered the first)."""
    setting = row.get("model_source") or _iq_setting(row)  # a model trained elsewhere: how, in its own words
    return setting + ("" if row.get("relative_to_absorbing") else " (Eq. 11 as is)")


def transfer_table(rows: list[dict[str, Any]]) -> list[str]:
    runs = [r for r in rows if r["experiment"] == "transfer"]
    if not runs:
        return []
    lines = ["| env | IQ-Learn setting | IQ-Learn's own policy | algorithm, budget | on the recovered reward "
             "| on the true reward (seeds) | seeds |", "|---|---|---|---|---|---|---|"]  # fmt: skip
    for env in sorted({r["env"] for r in runs}):
        true = [r["mean_return"] for r in runs if r["env"] == env and r["reward"] == "true"]
        # rows land as runs finish: an env may have its IQ-Learn policy scored before any learner has run
        learners = [r for r in runs if r["env"] == env and r["reward"] in ("recovered", "true")]
        learner = f"{learners[0]['algo']}, {learners[0]['budget']:,} steps" if learners else "-"
        recovered = [r for r in runs if r["env"] == env and r["reward"] == "recovered"]
        settings = {_reward_setting(r) for r in runs if r["env"] == env and r["reward"] in ("recovered", "source")}
        for setting in sorted(settings, key=lambda name: (not name.startswith("default"), name)):
            rec = [r["mean_return"] for r in recovered if _reward_setting(r) == setting]
            source = [
                r["mean_return"] for r in runs if r["env"] == env and r["reward"] == "source" and _reward_setting(r) == setting
            ]
            lines.append(f"| {env} | {setting} | {_mean_std(source)} | {learner} | "
                         f"{_mean_std(rec)} | {_mean_std(true)} ({len(true)}) | {len(rec)} |")  # fmt: skip
    return lines


def policies_of(row: dict[str, Any]) -> str:
    """Where a correlation row's policies come from, when not from an RL run on the true reward of this script."""
    return f" ({row['policy_source']})" if row.get("policy_source") else ""


def _model_and_policies(row: dict[str, Any]) -> tuple[str, str]:
    """A correlation row's line in the table: the model's setting and the spread of policies it scored."""
    return _reward_setting(row), row.get("policy_source", "")


def _table_order(line: tuple[str, str]) -> tuple[bool, tuple[str, str]]:
    """The defaults' lines first, then the others by name."""
    return not line[0].startswith("default"), line


def correlation_table(rows: list[dict[str, Any]], images: Path) -> list[str]:
    runs = [r for r in rows if r["experiment"] == "correlation"]
    if not runs:
        return []
    paper = {"CartPole-v1": "0.99", "LunarLander-v3": "0.92", "Hopper-v5": "0.99", "HalfCheetah-v5": "0.86"}
    lines = [
        "| env | IQ-Learn setting | Pearson correlation (per seed) | without the actions, r(s, s') | policies x episodes "
        "| paper |",
        "|---|---|---|---|---|---|",
    ]
    by_env: dict[str, list[dict[str, Any]]] = defaultdict(list)
    for r in runs:
        by_env[r["env"]].append(r)
    for env, env_rows in sorted(by_env.items()):
        # one line per model setting and spread of policies (the same model over other policies is another row)
        for setting, source in sorted({_model_and_policies(r) for r in env_rows}, key=_table_order):
            rs = [r for r in env_rows if _model_and_policies(r) == (setting, source)]
            per_seed = ", ".join(f"{r['pearson']:.2f}" for r in sorted(rs, key=lambda r: r["seed"]))
            mean = np.mean([r["pearson"] for r in rs])
            # rows recorded before r(s, s') was measured have no such column
            states = [r["pearson_states"] for r in rs if "pearson_states" in r]
            from_states = f"{np.mean(states):.2f} ({len(states)} seeds)" if states else "-"
            policies = f"{rs[0]['n_policies']} x 5{policies_of(rs[0])}"
            lines.append(f"| {env} | {setting} | {mean:.2f} ({per_seed}) | {from_states} | {policies} "
                         f"| {paper.get(env, '-')} |")  # fmt: skip
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    columns = min(3, len(by_env))
    rows_of_panels = -(-len(by_env) // columns)
    fig, axes = plt.subplots(rows_of_panels, columns, figsize=(4.6 * columns, 3.9 * rows_of_panels), squeeze=False)
    for ax, (env, rs) in zip(axes.flat, sorted(by_env.items()), strict=False):  # spare panels stay empty
        first_row = min({_model_and_policies(r) for r in rs}, key=_table_order)  # the env's first row in the table
        rs = sorted((r for r in rs if _model_and_policies(r) == first_row), key=lambda r: r["seed"])
        sums = rs[0]["sums"]
        ax.scatter(sums["true"], sums["recovered"], s=10, label=f"r(s, a, s'): r = {rs[0]['pearson']:.2f}")
        if "recovered_states" in sums:  # the same episodes scored by the reward of states alone, on a second axis
            twin = ax.twinx()
            twin.scatter(sums["true"], sums["recovered_states"], s=10, marker="x", color="tab:orange",
                         label=f"r(s, s'): r = {rs[0]['pearson_states']:.2f}")  # fmt: skip
            twin.set_ylabel("recovered return, r(s, s')")
            handles = ax.get_legend_handles_labels()[0] + twin.get_legend_handles_labels()[0]
            ax.legend(handles=handles, fontsize=7, loc="best")
        else:
            ax.legend(fontsize=7, loc="best")
        ax.set_title(textwrap.fill(f"{env} ({_reward_setting(rs[0])}), seed {rs[0]['seed']}", 48), fontsize=8)
        ax.set_xlabel("true return")
        ax.set_ylabel("recovered return")
    for ax in list(axes.flat)[len(by_env) :]:
        ax.axis("off")
    fig.tight_layout()
    fig.savefig(images / "irl_correlation.png", dpi=110)
    plt.close(fig)
    caption = (
        "Each panel is the first seed of the env's first model in the table: each point an episode, its true return"
        " against its recovered return, dots with r(s, a, s') (left axis), crosses with r(s, s') (right axis)."
    )
    return [*lines, "", "![Recovered against true returns](images/irl_correlation.png)", "", caption]


def pointmaze_section(rows: list[dict[str, Any]], images: Path) -> list[str]:
    every = [r for r in rows if r["experiment"] == "pointmaze"]
    if not every:
        return []

    # The episode ends at the goal, so the value after a termination matters, and the demos hold states alone, so the
    # form of the expert term does: the plot and the first line are the runs of the library's current defaults, the
    # runs of any other setting follow.
    def setting_of(r: dict[str, Any]) -> str:
        # rows written before a setting was recorded ran with V = 0, and with one action drawn from the policy
        terminal_value, expert_term = r.get("terminal_value", "zero"), r.get("state_only_expert_term", "sample")
        return f"`terminal_value={terminal_value}`, `state_only_expert_term={expert_term}`"

    maze_defaults = IQLearnSAC("MlpPolicy", PointMaze(), _init_setup_model=False)
    current = setting_of(dict(terminal_value=maze_defaults.terminal_value,
                              state_only_expert_term=maze_defaults._state_only_expert_term_in_use()))  # fmt: skip
    # until the current defaults have run, the plot and the first line are of the latest setting that did
    shown = current if any(setting_of(r) == current for r in every) else setting_of(every[-1])
    runs = [r for r in every if setting_of(r) == shown]
    others = [r for r in every if r not in runs]
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    run = runs[0]
    xs = np.array(run["axis"])
    fig, ax = plt.subplots(figsize=(4.2, 3.6))
    image = ax.imshow(np.array(run["reward_map"]), origin="lower", extent=(xs[0], xs[-1], xs[0], xs[-1]), cmap="viridis")
    ax.plot([0.75, 0.75], [-0.6, 0.7], color="white", linewidth=3)
    ax.plot([0.5], [0.5], marker="*", color="red", markersize=14)
    ax.plot([-0.7], [-0.7], marker="o", color="white", markersize=8)
    ax.set_title(f"state-only reward r(s, s), seed {run['seed']}")
    fig.colorbar(image, ax=ax, fraction=0.046)
    fig.tight_layout()
    fig.savefig(images / "irl_pointmaze.png", dpi=110)
    plt.close(fig)

    def returns(rs: list[dict[str, Any]]) -> str:
        return ", ".join(f"{r['mean_return']:.1f} (seed {r['seed']})" for r in sorted(rs, key=lambda r: r["seed"]))

    setting = setting_of(runs[0])
    lines = [] if shown == current else [f"No run with the current defaults ({current}) yet."]
    lines.append(f"Final returns of the state-only policy, {setting}: {returns(runs)}; "
                 f"the scripted expert: {run['expert_return']:.1f}.")  # fmt: skip
    for value in sorted({setting_of(r) for r in others}):
        lines.append(f"With {value}: {returns([r for r in others if setting_of(r) == value])}.")
    return [*lines, "", f"![PointMaze state reward, {setting.replace('`', '')}](images/irl_pointmaze.png)"]


def shifted_table(rows: list[dict[str, Any]]) -> list[str]:
    runs = [r for r in rows if r["experiment"] == "shifted"]
    if not runs:
        return []
    lines = ["| mode | shifted start (mean +- std over seeds) | unshifted start | seeds | paper |", "|---|---|---|---|---|"]
    for mode, paper in (("offline", "fails to recover"), ("online", "about 250")):
        rs = [r for r in runs if r["mode"] == mode]
        if rs:
            lines.append(f"| {mode} | {_mean_std([r['mean_return'] for r in rs])} | "
                         f"{_mean_std([r['unshifted_return'] for r in rs])} | {len(rs)} | {paper} |")  # fmt: skip
    return lines


def setting_name(rows: list[dict[str, Any]]) -> str:
    """An ablation's label; the defaults' says which gamma, temperature and divergence they resolved to (the YAML may
    set them), the temperature only where it is not the paper's 0.01."""
    variant = rows[0]["variant"]
    if variant != "default":
        return str(variant)
    resolved = rows[0].get("resolved") or {}
    ent_coef = resolved.get("ent_coef", 0.01)
    temperature = f", ent_coef {ent_coef:g}" if ent_coef != 0.01 else ""
    return f"defaults (gamma {resolved.get('gamma', 0.99):g}{temperature}, {resolved.get('divergence', 'chi2')})"


def same_seed_subsets(ablation: list[dict[str, Any]], rows: list[dict[str, Any]]) -> list[tuple[set[int], str]]:
    """The seed sets a setting's rows are shown over: all of them, and for the defaults also each smaller set of seeds
    that another setting of the cell ran, so that every setting has the defaults on its own seeds beside it."""
    seeds = {r["seed"] for r in rows}
    subsets: list[tuple[set[int], str]] = [(seeds, "")]
    if rows[0]["variant"] != "default":
        return subsets
    cell = (rows[0]["env_id"], rows[0]["n_demos"], rows[0]["split"])
    others = {
        frozenset(r["seed"] for r in ablation if (r["env_id"], r["n_demos"], r["split"], r["variant"]) == (*cell, variant))
        for variant in {r["variant"] for r in ablation if (r["env_id"], r["n_demos"], r["split"]) == cell} - {"default"}
    }
    for other in sorted(others, key=lambda o: (len(o), sorted(o))):
        if other < seeds:
            listed = sorted(other)
            contiguous = listed == list(range(listed[0], listed[-1] + 1)) and len(listed) > 2
            named = f"{listed[0]}-{listed[-1]}" if contiguous else ", ".join(map(str, listed))
            subsets.append((set(other), f", seeds {named}"))
    return subsets


def plot_ablation(ablation: list[dict[str, Any]], path: Path) -> bool:
    """Mean evaluation curve of each ablated setting beside the defaults' (Fig. 15), one panel per cell."""
    cells = sorted({(r["env_id"], r["n_demos"], r["split"]) for r in ablation})
    if not cells:
        return False
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    fig, axes = plt.subplots(1, len(cells), figsize=(4.5 * len(cells), 3.2), squeeze=False)
    for ax, cell in zip(axes[0], cells, strict=True):
        rs = [r for r in ablation if (r["env_id"], r["n_demos"], r["split"]) == cell]
        for variant in sorted({r["variant"] for r in rs}):
            same = [r for r in rs if r["variant"] == variant]
            curves = [r["curve"] for r in same]
            length = min(len(c) for c in curves)
            steps = [point[0] for point in curves[0][:length]]
            mean = np.mean([[point[1] for point in c[:length]] for c in curves], axis=0)
            name = setting_name(same)
            ax.plot(steps, mean, label=f"{name} ({len(curves)} seeds)")
        ax.xaxis.set_major_formatter(matplotlib.ticker.FuncFormatter(lambda x, _: f"{x / 1000:.0f}k"))
        ax.set_title(f"{cell[0]}, {cell[1]} demo(s), {cell[2]} demos", fontsize=9)
        ax.set_xlabel("gradient steps" if not rs[0]["online"] else "env steps")
        ax.set_ylabel("return (10 episodes)")
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return True


#: The rule for the state-only default, fixed before any run on the tuning demos (``grid.py run state-only-tune``): the
#: inferred actions replace the one-action form if, in every cell, their mean normalised final score over the cell's
#: seeds is at most ``RULE_NOT_WORSE`` below the one-action form's, and in one cell at least ``RULE_LEAD`` above it.
RULE_SEEDS = {("CartPole-v1", 1): 5, ("LunarLander-v3", 10): 3}
RULE_NOT_WORSE, RULE_LEAD = 0.05, 0.10
RULE_CANDIDATE = "inverse_dynamics"


def _demos(n: int) -> str:
    return f"{n} demo" if n == 1 else f"{n} demos"


def expert_term_of(row: dict[str, Any]) -> str | None:
    """The form of the state-only expert term of a run of the library defaults, or of the defaults with only that form
    named; None for a run of any other setting."""
    variant = row["variant"]
    # rows written before the form was recorded ran with the default of their time, or with the form their name gives
    named = variant.removeprefix("state_only_expert_term=") if variant != "default" else "sample"
    if named not in STATE_ONLY_EXPERT_TERMS:  # another setting, alone or beside the form ("...,target_clip=None")
        return None
    return (row.get("resolved") or {}).get("state_only_expert_term", named)


def state_only_rule(tune_rows: list[dict[str, Any]]) -> str:
    """Where the rule for the state-only default stands on the tuning runs: met, not met, or what is left to run."""
    leads, missing = {}, []
    for (env_id, n_demos), n_seeds in RULE_SEEDS.items():
        means = {}
        for form in ("sample", RULE_CANDIDATE):
            scores = {r["seed"]: r["normalised_final"] for r in tune_rows
                      if (r["env_id"], r["n_demos"]) == (env_id, n_demos) and expert_term_of(r) == form
                      and r["seed"] < n_seeds}  # fmt: skip
            if len(scores) < n_seeds:
                missing.append(f"{env_id} {_demos(n_demos)} `{form}` seeds {sorted(set(range(n_seeds)) - set(scores))}")
            else:
                means[form] = float(np.mean(list(scores.values())))
        if len(means) == 2:
            # to two decimals, as the tables show the scores
            leads[f"{env_id}, {_demos(n_demos)}"] = round(means[RULE_CANDIDATE] - means["sample"], 2)
    measured = "; ".join(f"{cell}: {lead:+.2f}" for cell, lead in leads.items()) or "no cell complete"
    # one complete cell too far behind decides it before the others have run
    behind = any(lead < -RULE_NOT_WORSE for lead in leads.values())
    if missing and not behind:
        verdict = "Not decided yet; to run: " + ", ".join(missing)
    elif not behind and any(lead >= RULE_LEAD for lead in leads.values()):
        verdict = "Met: `inverse_dynamics` replaces `sample` as the default (`auto` on flat observations)"
    else:
        verdict = "Not met, the default stays `sample`"
    return (f"The rule (inferred actions against the one-action form, mean normalised final; at most {RULE_NOT_WORSE:.2f} "
            f"behind in every cell, {RULE_LEAD:.2f} ahead in one): {measured}. {verdict}.")  # fmt: skip


def grid_tables(grid_rows: list[dict[str, Any]], images: Path | None = None) -> dict[str, list[str]]:
    """State-only cells (Table 8) and the divergence / gamma ablations, from the benchmark grid's results."""
    out: dict[str, list[str]] = {}
    state = [r for r in grid_rows if r.get("state_only") and not r.get("quick") and r.get("split") == "report"]
    if state:
        paper = {
            cell: f"{value:g} +- {PAPER_STATE_ONLY_STD[cell]:g}" if cell in PAPER_STATE_ONLY_STD else f"{value:g}"
            for cell, value in PAPER_STATE_ONLY.items()
        }
        lines = [
            "| env | demos | setting | final return | best-of-training | normalised final | seeds | paper |",
            "|---|---|---|---|---|---|---|---|",
        ]

        def cell_of(row: dict[str, Any]) -> tuple[Any, ...]:
            # the variant of a run with the demos' actions sorts after every state-only setting of its cell
            variant = row["variant"] if row.get("state_only") else f"~with actions:{row['variant']}"
            return row["env_id"], row["n_demos"], row["budget"], variant, row.get("config", "defaults")

        # Beside each cell, IQ-Learn on the same demos, budget and settings with their actions kept (its current
        # defaults): how much of a shortfall is the states-only objective's and how much the online settings'.
        def demos_of(row: dict[str, Any]) -> tuple[Any, ...]:
            return row["env_id"], row.get("demos"), row["n_demos"], row["budget"], row.get("config")

        same_cell = {demos_of(r) for r in state}
        state += [
            r
            for r in grid_rows
            if r["method"] == "iq" and r["online"] and not r.get("state_only") and not r.get("quick")
            and r["variant"] == "default" and demos_of(r) in same_cell
        ]  # fmt: skip

        # the library defaults first in each cell, then runs of other settings (or of earlier defaults), by name
        for key in sorted({cell_of(r) for r in state}, key=lambda k: (*k[:3], k[3] != "default", k[3])):
            rs = [r for r in state if cell_of(r) == key]
            best, normalised = np.mean([r["best_return"] for r in rs]), np.mean([r["normalised_final"] for r in rs])
            variant, with_actions = key[3].removeprefix("~with actions:"), key[3].startswith("~with actions:")
            if key[4] == "defaults":  # the library defaults, or a setting that differs from them
                setting = "defaults" if variant == "default" else f"`{variant}`"
            else:  # the env's hyperparams/iq.yml entry, or a setting that differs from it
                setting = "hyperparams/iq.yml" if variant == "default" else f"hyperparams/iq.yml, `{variant}`"
            if with_actions:
                setting = f"{setting}, **with the demos' actions**"
            lines.append(f"| {key[0]} | {key[1]} | {setting} | {_mean_std([r['final_return'] for r in rs])} | {best:.1f} | "
                         f"{normalised:.2f} | {len(rs)} | {'-' if with_actions else paper.get(key[:2], '-')} |")  # fmt: skip
        out["state"] = lines
    # the same settings on the tuning experts' demos, where the state-only default is chosen: each form of the
    # expert term, seed by seed
    tune = [r for r in grid_rows if r.get("state_only") and not r.get("quick") and r.get("split") == "tune"]
    if tune:
        lines = [
            "| env | demos | demo file | setting | final return | normalised final, seed by seed | normalised final | seeds |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for key in sorted({(r["env_id"], r["n_demos"], r["demos"], r["variant"]) for r in tune},
                          key=lambda k: (*k[:3], k[3] != "default", k[3])):  # fmt: skip
            rs = sorted((r for r in tune if (r["env_id"], r["n_demos"], r["demos"], r["variant"]) == key),
                        key=lambda r: r["seed"])  # fmt: skip
            setting = "defaults" if key[3] == "default" else f"`{key[3]}`"
            by_seed = ", ".join(f"{r['normalised_final']:.2f}" for r in rs)
            lines.append(f"| {key[0]} | {key[1]} | `{key[2]}` | {setting} | {_mean_std([r['final_return'] for r in rs])} | "
                         f"{by_seed} | {np.mean([r['normalised_final'] for r in rs]):.2f} | {len(rs)} |")  # fmt: skip
        out["state_tune"] = [*lines, "", state_only_rule(tune)]
    ablation = [
        r
        for r in grid_rows
        if r["variant"].startswith(("divergence=", "gamma=", "ent_coef="))
        and "holdout" not in r["variant"]
        and not r.get("quick")
    ]
    # beside each ablated cell, IQ-Learn's own runs there with the defaults
    ablated = {(r["env_id"], r["n_demos"], r["split"], r["online"]) for r in ablation}
    ablation += [
        r
        for r in grid_rows
        if r["method"] == "iq"
        and r["variant"] == "default"
        and not r.get("quick")
        and (r["env_id"], r["n_demos"], r["split"], r["online"]) in ablated
    ]
    if ablation:
        lines = ["| env | demos | setting | final return | best-of-training | seeds |", "|---|---|---|---|---|---|"]
        for key in sorted({(r["env_id"], r["n_demos"], r["split"], r["variant"]) for r in ablation}):
            rs = [r for r in ablation if (r["env_id"], r["n_demos"], r["split"], r["variant"]) == key]
            for seeds, label in same_seed_subsets(ablation, rs):
                chosen = [r for r in rs if r["seed"] in seeds]
                final = _mean_std([r["final_return"] for r in chosen])
                lines.append(f"| {key[0]} ({key[2]} demos) | {key[1]} | {setting_name(rs)}{label} | {final} | "
                             f"{np.mean([r['best_return'] for r in chosen]):.1f} | {len(chosen)} |")  # fmt: skip
        if images is not None and plot_ablation(ablation, images / "irl_ablation.png"):
            lines += ["", "![Ablations: mean evaluation curves](images/irl_ablation.png)"]
        out["ablation"] = lines
    return out


def report(results: Path, images: Path) -> None:
    rows = _rows(results)
    images.mkdir(parents=True, exist_ok=True)
    from_grid = grid_tables(_rows(GRID), images)
    block: list[str] = []
    for title, lines in (
        ("### The Loop MDP (Appendix E.1, Table 9)", loop_table(rows)),
        ("### Tabular IQ-Learn against Maximum-Entropy IRL (Appendix D.3)", gridworld_table(rows, images)),
        ("### Reward transfer", transfer_table(rows)),
        ("### Reward correlation (Table 7)", correlation_table(rows, images)),
        ("### State-only imitation (Table 8)", from_grid.get("state", [])),
        ("### State-only imitation on the tuning demos", from_grid.get("state_tune", [])),
        ("### State-only rewards in a maze (Fig. 5)", pointmaze_section(rows, images)),
        ("### Initial-state shift (Appendix F.1.1)", shifted_table(rows)),
        ("### Ablations (Appendix B.2, C.3, E.2)", from_grid.get("ablation", [])),
    ):
        block += [title, "", *(lines or ["Not run yet."]), ""]
    text = DOC.read_text()
    head, rest = text.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    DOC.write_text(head + BEGIN + "\n" + "\n".join(block) + END + tail)
    print(f"wrote {DOC}")


__all__ = ["report"]
