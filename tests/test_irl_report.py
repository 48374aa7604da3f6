"""The tables of ``docs/irl.md`` from results rows: runs of different IQ-Learn settings are never averaged together."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
irl_report = pytest.importorskip("irl_report")


def transfer_row(reward: str, seed: int, mean_return: float, overrides: dict | None = None, relative: bool = True) -> dict:
    row = dict(experiment="transfer", env="CartPole-v1", reward=reward, seed=seed, algo="PPO", budget=1000,
               mean_return=mean_return)  # fmt: skip
    if reward in ("recovered", "source"):
        row["iq_overrides"] = overrides
        if relative:
            row["relative_to_absorbing"] = True
    return row


def test_transfer_table_keeps_iq_settings_apart_and_shares_the_true_reward_runs():
    rows = [
        transfer_row("true", 0, 500.0),
        transfer_row("true", 1, 400.0),
        transfer_row("recovered", 0, 10.0),
        transfer_row("recovered", 1, 20.0),
        transfer_row("recovered", 0, 300.0, {"terminal_value": "learned"}),
        transfer_row("source", 0, 120.0),
    ]
    lines = irl_report.transfer_table(rows)
    default = next(line for line in lines if "| default |" in line)
    learned = next(line for line in lines if "terminal_value=learned" in line)
    assert "15.0 +- 5.0" in default and default.endswith("| 2 |")
    assert "| default | 120.0 +- 0.0 |" in default  # IQ-Learn's own policy
    assert "300.0 +- 0.0" in learned and learned.endswith("| 1 |")
    assert "450.0 +- 50.0 (2)" in default and "450.0 +- 50.0 (2)" in learned


def test_transfer_rows_of_eq_11_as_is_stay_apart_with_their_own_source_model():
    rows = [
        transfer_row("recovered", 0, 10.0, relative=False),
        transfer_row("recovered", 0, 400.0),
        transfer_row("source", 0, 120.0),
        transfer_row("source", 0, 30.0, relative=False),
    ]
    lines = irl_report.transfer_table(rows)
    assert lines[2].startswith("| CartPole-v1 | default | 120.0 +- 0.0 |") and "| 400.0 +- 0.0 |" in lines[2]
    assert lines[3].startswith("| CartPole-v1 | default (Eq. 11 as is) | 30.0 +- 0.0 |") and "| 10.0 +- 0.0 |" in lines[3]
    assert len(lines) == 4


def test_transfer_table_renders_an_env_whose_learners_have_not_run_yet():
    # the IQ-Learn policy is scored (and recorded) before the learners on its reward start
    lines = irl_report.transfer_table([transfer_row("source", 0, -740.0)])
    assert lines[2] == "| CartPole-v1 | default | -740.0 +- 0.0 | - | - | - (0) | 0 |"


def test_correlation_table_keeps_iq_settings_apart(tmp_path):
    sums = dict(recovered=[0.0, 1.0, 2.0], true=[0.0, 1.0, 3.0])
    learned = {"terminal_value": "learned"}
    rows = [
        dict(experiment="correlation", env="CartPole-v1", seed=0, pearson=0.5, n_policies=3, sums=sums),
        dict(experiment="correlation", env="CartPole-v1", seed=0, pearson=0.9, n_policies=3, sums=sums, iq_overrides=learned),
        dict(experiment="correlation", env="CartPole-v1", seed=0, pearson=-0.6, n_policies=3, sums=sums),
    ]
    for row in rows[:2]:
        row["relative_to_absorbing"] = True
    rows[1]["pearson_states"] = -0.25  # r(s, s'), measured on the later rows only
    lines = irl_report.correlation_table(rows, tmp_path)
    assert any("| default | 0.50 (0.50) | - |" in line for line in lines)
    assert any("| terminal_value=learned | 0.90 (0.90) | -0.25 (1 seeds) |" in line for line in lines)
    assert any("| default (Eq. 11 as is) | -0.60 (-0.60) | - |" in line for line in lines)  # an older row, kept apart
    assert (tmp_path / "irl_correlation.png").exists()


def test_a_model_trained_elsewhere_is_labelled_by_how_it_was_trained_and_where_its_policies_come_from(tmp_path):
    sums = dict(recovered=[0.0, 1.0, 2.0], true=[0.0, 1.0, 3.0])
    row = dict(experiment="correlation", env="Hopper-v5", seed=0, pearson=0.7, n_policies=13, sums=sums,
               relative_to_absorbing=True, model_source="grid run", policy_source="SQIL checkpoints")  # fmt: skip
    [line] = [line for line in irl_report.correlation_table([row], tmp_path) if line.startswith("| Hopper-v5")]
    assert line.startswith("| Hopper-v5 | grid run | 0.70 (0.70) |")
    assert "| 13 x 5 (SQIL checkpoints) | 0.99 |" in line


def test_the_same_model_over_other_policies_is_a_row_of_its_own_not_a_second_seed(tmp_path):
    sums = dict(recovered=[0.0, 1.0, 2.0], true=[0.0, 1.0, 3.0])
    row = dict(experiment="correlation", env="Hopper-v5", seed=0, pearson=0.7, n_policies=13, sums=sums,
               relative_to_absorbing=True, model_source="grid run", policy_source="SQIL checkpoints")  # fmt: skip
    modes = dict(row, pearson=-0.5, policy_source="SQIL checkpoints, deterministic actions")
    lines = [line for line in irl_report.correlation_table([row, modes], tmp_path) if line.startswith("| Hopper-v5")]
    assert len(lines) == 2
    assert any("| 0.70 (0.70) |" in line and "(SQIL checkpoints) |" in line for line in lines)
    assert any("| -0.50 (-0.50) |" in line and "deterministic actions) |" in line for line in lines)


def test_ablation_labels_name_what_the_defaults_resolved_to():
    resolved = dict(gamma=0.0, ent_coef=0.1, divergence="chi2")
    assert irl_report.setting_name([dict(variant="default", resolved=resolved)]) == "defaults (gamma 0, ent_coef 0.1, chi2)"
    # the paper's temperature goes unnamed
    assert irl_report.setting_name([dict(variant="default", resolved=resolved | {"ent_coef": 0.01})]) == (
        "defaults (gamma 0, chi2)"
    )
    assert irl_report.setting_name([dict(variant="gamma=0.99", resolved=resolved)]) == "gamma=0.99"


def test_the_ablation_table_sets_the_defaults_on_each_settings_own_seeds_beside_it():
    def row(variant: str, seed: int, final: float) -> dict:
        return dict(env_id="LunarLander-v3", n_demos=1, split="report", online=False, method="iq", variant=variant,
                    seed=seed, final_return=final, best_return=final, resolved=dict(gamma=0.0))  # fmt: skip

    # the defaults did well on seeds 5-9, which the divergence was not run on
    rows = [row("default", seed, -100.0 if seed < 5 else 200.0) for seed in range(10)]
    rows += [row("divergence=js", seed, -90.0) for seed in range(5)]
    lines = irl_report.grid_tables(rows)["ablation"]
    defaults = [line for line in lines if "defaults (gamma 0, chi2)" in line]
    assert len(defaults) == 2
    assert "| 50.0 +- 150.0 |" in defaults[0] and defaults[0].endswith("| 10 |")
    assert "defaults (gamma 0, chi2), seeds 0-4 |" in defaults[1] and "| -100.0 +- 0.0 |" in defaults[1]
    assert defaults[1].endswith("| 5 |")
    assert sum("divergence=js" in line for line in lines) == 1


def test_the_maze_section_shows_the_current_default_first_and_keeps_other_settings_apart(tmp_path):
    def maze_row(seed: int, mean_return: float, terminal_value: str | None, expert_term: str | None = None) -> dict:
        row = dict(experiment="pointmaze", seed=seed, mean_return=mean_return, expert_return=-13.7,
                   reward_map=[[0.0, 1.0], [2.0, 3.0]], axis=[-0.5, 0.5])  # fmt: skip
        row |= {} if terminal_value is None else {"terminal_value": terminal_value}
        return row | ({} if expert_term is None else {"state_only_expert_term": expert_term})

    # rows written before a setting was recorded ran with V = 0 after a termination and one action from the policy
    earlier = [maze_row(0, -97.8, None), maze_row(1, -14.8, "zero"), maze_row(0, -20.0, "learned")]
    lines = irl_report.pointmaze_section(earlier, tmp_path)
    current = "`terminal_value=learned`, `state_only_expert_term=inverse_dynamics`"
    assert lines[0] == f"No run with the current defaults ({current}) yet."
    assert lines[1].startswith(
        "Final returns of the state-only policy, `terminal_value=learned`, `state_only_expert_term=sample`: -20.0 (seed 0)"
    )
    assert lines[2] == "With `terminal_value=zero`, `state_only_expert_term=sample`: -97.8 (seed 0), -14.8 (seed 1)."
    rows = [*earlier, maze_row(1, -30.0, "learned", "inverse_dynamics"), maze_row(0, -40.0, "learned", "inverse_dynamics")]
    lines = irl_report.pointmaze_section(rows, tmp_path)
    assert lines[0].startswith(f"Final returns of the state-only policy, {current}: -40.0 (seed 0), -30.0 (seed 1)")
    assert lines[1] == "With `terminal_value=learned`, `state_only_expert_term=sample`: -20.0 (seed 0)."
    assert lines[2] == "With `terminal_value=zero`, `state_only_expert_term=sample`: -97.8 (seed 0), -14.8 (seed 1)."
    assert (tmp_path / "irl_pointmaze.png").is_file()


def test_the_state_only_table_keeps_the_defaults_apart_from_earlier_defaults():
    def row(variant: str, seed: int, final: float) -> dict:
        return dict(env_id="CartPole-v1", n_demos=1, budget=50_000, variant=variant, seed=seed, state_only=True,
                    split="report", online=True, final_return=final, best_return=final, normalised_final=final / 500,
                    method="iq")  # fmt: skip

    rows = [row("target_clip=none", 0, 100.0), row("default", 0, 500.0), row("default", 1, 400.0)]
    lines = irl_report.grid_tables(rows)["state"]
    assert lines[2].startswith("| CartPole-v1 | 1 | defaults | 450.0 +- 50.0 |") and "| 2 | 452 +- 50 |" in lines[2]
    assert lines[3].startswith("| CartPole-v1 | 1 | `target_clip=none` | 100.0 +- 0.0 |") and "| 1 |" in lines[3]
    assert len(lines) == 4


def test_the_state_only_table_sets_the_same_cell_with_actions_beside_it():
    def row(state_only: bool, final: float, **changes) -> dict:
        base = dict(env_id="LunarLander-v3", demos="LunarLander-v3_ppo-s1", n_demos=10, budget=300_000, variant="default",
                    seed=0, state_only=state_only, config="defaults", split="report", online=True, final_return=final,
                    best_return=final, normalised_final=final / 260, method="iq")  # fmt: skip
        return {**base, **changes}

    rows = [
        row(True, -100.0),
        row(False, 250.0),
        row(False, 1.0, demos="LunarLander-v3"),  # another expert's demos: not the same cell
        row(False, 2.0, variant="target_clip=none"),  # not the current defaults
        row(False, 3.0, online=False),  # offline
        row(False, 4.0, method="bc"),
    ]
    lines = irl_report.grid_tables(rows)["state"]
    assert len(lines) == 4
    assert lines[2].startswith("| LunarLander-v3 | 10 | defaults | -100.0 +- 0.0 |") and lines[2].endswith("| 220 +- 69 |")
    assert lines[3].startswith("| LunarLander-v3 | 10 | defaults, **with the demos' actions** | 250.0 +- 0.0 |")
    assert lines[3].endswith("| 1 | - |")  # the paper's figure is for states alone


def test_state_only_runs_on_the_tuning_demos_stay_out_of_table_8_and_show_each_form_seed_by_seed():
    def row(split: str, variant: str, seed: int, final: float) -> dict:
        demos = "CartPole-v1_ppo" if split == "tune" else "CartPole-v1_ppo-s1"
        return dict(env_id="CartPole-v1", demos=demos, n_demos=1, budget=50_000, variant=variant, seed=seed,
                    state_only=True, config="defaults", split=split, online=True, final_return=final, best_return=final,
                    normalised_final=final / 500, method="iq")  # fmt: skip

    rows = [row("report", "default", 0, 400.0), row("tune", "default", 1, 250.0), row("tune", "default", 0, 500.0),
            row("tune", "state_only_expert_term=inverse_dynamics", 0, 50.0)]  # fmt: skip
    tables = irl_report.grid_tables(rows)
    assert len(tables["state"]) == 3 and tables["state"][2].startswith("| CartPole-v1 | 1 | defaults | 400.0 +- 0.0 |")
    tune = tables["state_tune"]
    assert len(tune) == 6 and tune[5].startswith("The rule ")
    assert tune[2].startswith("| CartPole-v1 | 1 | `CartPole-v1_ppo` | defaults | 375.0 +- 125.0 | 1.00, 0.50 | 0.75 | 2 |")
    assert tune[3].startswith("| CartPole-v1 | 1 | `CartPole-v1_ppo` | `state_only_expert_term=inverse_dynamics` |")


def test_the_rule_for_the_state_only_default_waits_for_its_seeds_and_decides_on_the_margins():
    def rows(env_id: str, n_demos: int, variant: str, scores: list[float]) -> list[dict]:
        return [dict(env_id=env_id, n_demos=n_demos, variant=variant, seed=seed, normalised_final=score)
                for seed, score in enumerate(scores)]  # fmt: skip

    labels = "state_only_expert_term=inverse_dynamics"
    cartpole = rows("CartPole-v1", 1, "default", [0.8] * 5) + rows("CartPole-v1", 1, labels, [0.88] * 5)
    waiting = irl_report.state_only_rule(cartpole + rows("LunarLander-v3", 10, "default", [0.5]))
    assert "CartPole-v1, 1 demo: +0.08" in waiting
    assert "Not decided yet" in waiting and "LunarLander-v3 10 demos `sample` seeds [1, 2]" in waiting
    assert "LunarLander-v3 10 demos `inverse_dynamics` seeds [0, 1, 2]" in waiting
    # a lead of 0.10 in one cell and no more than 0.05 behind in the other
    lunar = rows("LunarLander-v3", 10, "default", [0.5] * 3)
    assert "Met: `inverse_dynamics`" in irl_report.state_only_rule(
        cartpole + lunar + rows("LunarLander-v3", 10, labels, [0.6] * 3)
    )
    assert "Not met" in irl_report.state_only_rule(cartpole + lunar + rows("LunarLander-v3", 10, labels, [0.55] * 3))
    # more than 0.05 behind in one complete cell decides it before the other cell has run
    behind = rows("CartPole-v1", 1, "default", [0.8] * 5) + rows("CartPole-v1", 1, labels, [0.7] * 5)
    assert "Not met" in irl_report.state_only_rule(behind)
    # rows relabelled when the default changed: the rule follows the form each run trained with, not its label
    relabelled = rows("CartPole-v1", 1, "state_only_expert_term=sample", [0.8] * 5)
    relabelled += [
        r | {"resolved": {"state_only_expert_term": "inverse_dynamics"}} for r in rows("CartPole-v1", 1, "default", [0.7] * 5)
    ]
    assert "CartPole-v1, 1 demo: -0.10" in irl_report.state_only_rule(relabelled)
    other = rows("CartPole-v1", 1, "policy-mean-expert-term", [0.1] * 5)  # any other setting is not a form compared
    assert irl_report.state_only_rule(cartpole + other) == irl_report.state_only_rule(cartpole)
    # nor is the one-action form with anything else changed, whatever it recorded
    both = rows("CartPole-v1", 1, "state_only_expert_term=sample,target_clip=None", [0.1] * 5)
    both = [r | {"resolved": {"state_only_expert_term": "sample"}} for r in both]
    assert irl_report.state_only_rule(cartpole + both) == irl_report.state_only_rule(cartpole)
    held_out = rows("CartPole-v1", 1, "state_only_expert_term=sample+holdout", [0.1] * 5)  # the grid's --holdout name
    held_out = [r | {"resolved": {"state_only_expert_term": "sample"}} for r in held_out]
    assert irl_report.state_only_rule(cartpole + held_out) == irl_report.state_only_rule(cartpole)


def test_the_state_only_table_names_an_entry_of_the_yaml_and_keeps_it_apart_from_the_defaults():
    def row(config: str, final: float) -> dict:
        return dict(env_id="Hopper-v5", n_demos=1, budget=300_000, variant="default", seed=0, state_only=True, config=config,
                    split="report", online=True, final_return=final, best_return=final, normalised_final=final / 3000,
                    method="iq")  # fmt: skip

    lines = irl_report.grid_tables([row("yaml", 2400.0), row("defaults", 600.0)])["state"]
    assert {line.split(" | ")[2] for line in lines[2:]} == {"hyperparams/iq.yml", "defaults"}
    assert any(
        line.startswith("| Hopper-v5 | 1 | hyperparams/iq.yml | 2400.0 +- 0.0 |") and "| 2507 |" in line for line in lines
    )


def test_the_loop_table_keeps_iq_learn_settings_apart():
    def row(method: str, seed: int, mean: float, action: int, overrides: dict | None = None) -> dict:
        extra = {"iq_overrides": overrides} if overrides else {}
        return dict(experiment="loop", method=method, seed=seed, mean_return=mean, action_in_s2=action, **extra)

    rows = [row("bc", 0, 54.0, 0), row("iq", 0, 100.0, 1), row("iq", 1, 100.0, 1),
            row("iq", 0, 62.0, 0, {"value_term": "expert"}), row("iq", 1, 100.0, 1, {"value_term": "expert"})]  # fmt: skip
    lines = irl_report.loop_table(rows)
    assert lines[2] == "| BC | 54.0 +- 0.0 | a0 | 1 | 54 +- 5 |"
    assert lines[3] == "| IQ-Learn (online, chi^2) | 100.0 +- 0.0 | a1, a1 | 2 | 100 +- 0 |"
    assert lines[4] == "| IQ-Learn (online, chi^2), value_term=expert | 81.0 +- 19.0 | a0, a1 | 2 | - |"
    assert len(lines) == 5
