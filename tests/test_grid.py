"""The benchmark grid end to end in its --quick mode: runs of every method, a resumed run skipped, tables and plots."""

from __future__ import annotations

import importlib
import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

import sb3_iq

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture
def benchmarks_on_path(monkeypatch: pytest.MonkeyPatch) -> None:
    """The benchmark scripts import as modules (``grid``, ``baselines``) for as long as the test runs."""
    monkeypatch.syspath_prepend(str(REPO / "benchmarks"))


@pytest.fixture
def grid_module(benchmarks_on_path: None):
    return importlib.import_module("grid")


def grid(*args: str) -> str:
    result = subprocess.run(
        [sys.executable, "grid.py", *args], cwd=REPO / "benchmarks", capture_output=True, text=True, timeout=900
    )
    assert result.returncode == 0, result.stderr[-3000:]
    return result.stdout


def test_quick_grid_runs_every_method_resumes_and_reports(tmp_path):
    results = tmp_path / "grid.jsonl"
    grid("run", "offline-report", "--quick", "--env", "CartPole-v1", "--demos", "1", "--seeds", "0", "--results", str(results))
    out = grid("run", "online-report", "--quick", "--seeds", "0", "--jobs", "2", "--results", str(results))
    rows = [json.loads(line) for line in results.read_text().splitlines()]
    methods = sorted({(row["env_id"], row["method"]) for row in rows})
    expected = {
        ("CartPole-v1", "iq"),
        ("CartPole-v1", "bc"),
        ("Pendulum-v1", "iq"),
        ("Pendulum-v1", "sqil"),
        ("Pendulum-v1", "bc"),
    }
    assert expected <= set(methods)
    assert ("Pendulum-v1", "gail") in methods or "GAIL skipped" in out
    for row in rows:
        assert row["quick"] and row["split"] == "report" and row["curve"], row
        assert row["curve"][-1][0] == row["budget_run"]  # the final policy is a point of the curve
        assert row["best_return"] == max(value for _, value in row["curve"])
        assert "machine" in row and "versions" in row
        # the code a row came from: the package folder the run imported, and its commit where it is a git checkout
        assert row["source"]["path"] == str(Path(sb3_iq.__file__).resolve().parent), row["source"]
    # a second call finds everything done
    again = grid("run", "online-report", "--quick", "--seeds", "0", "--results", str(results))
    assert "0 runs to do" in again
    doc = tmp_path / "page.md"
    doc.write_text("before\n<!-- grid:begin -->\nold\n<!-- grid:end -->\nafter\n")
    grid("report", "--include-quick", "--results", str(results), "--images", str(tmp_path / "images"), "--doc", str(doc))
    page = doc.read_text()
    assert page.startswith("before\n") and page.endswith("after\n") and "old" not in page
    assert "| CartPole-v1 | 1 demo, every 20th step |" in page and "SQIL" in page
    assert (tmp_path / "images" / "offline_report.png").stat().st_size > 1000
    assert (tmp_path / "images" / "online_curves.png").stat().st_size > 1000
    checks = (tmp_path / "grid_checks.md").read_text()
    assert checks.count("| CartPole-v1 | 1 demo, every 20th step | offline, ") == 1  # the offline cell, once
    cells = [line for line in checks.splitlines() if line.startswith("| ") and not line.startswith("| env ")]
    assert cells and all(" | offline, " in line or " | online, " in line for line in cells)  # each says its setting


def test_every_benchmark_command_prints_its_help():
    # argparse formats help strings with %, so an unescaped percent sign crashes --help only when it is asked for.
    for script in sorted((REPO / "benchmarks").glob("*.py")):
        source = script.read_text()
        if "argparse" not in source:
            continue
        for command in [[], *([name] for name in re.findall(r'add_parser\("([\w-]+)"', source))]:
            result = subprocess.run(
                [sys.executable, script.name, *command, "--help"], cwd=script.parent, capture_output=True, text=True
            )
            assert result.returncode == 0, (script.name, command, result.stderr[-2000:])


def test_every_suite_names_shipped_demos_and_settings_that_resolve(grid_module):
    # A cell whose demo file is missing or whose env has no YAML entry would only fail hours into a suite run.
    for name, (cells, methods) in grid_module.SUITES.items():
        assert cells and methods, name
        for cell in cells:
            assert grid_module.expert_data_path(cell.demos).is_file(), (name, cell)
            assert cell.split in ("tune", "report"), (name, cell)
            if cell.config == "yaml":
                assert grid_module.yaml_settings(cell.env_id), (name, cell)
            else:
                assert cell.config == "defaults" and grid_module.settings_of(cell, {}) == {}, (name, cell)


def test_the_envs_the_library_defaults_are_checked_on_were_not_tuned_on(grid_module):
    # A carry-over claim ("the defaults hold where nothing was tuned") is void if a default was chosen on that env.
    tuned = {cell.env_id for cells, _ in grid_module.SUITES.values() for cell in cells if cell.split == "tune"}
    checked = {cell.env_id for cell in grid_module.UNLISTED}
    assert "InvertedPendulum-v5" in tuned
    assert not tuned & checked, tuned & checked
    listed = set(yaml.safe_load((REPO / "hyperparams" / "iq.yml").read_text()))
    assert not checked & listed, checked & listed


class _ConstantPolicy:
    """A policy that always pushes with the same torque: its return depends only on where the episodes start."""

    def predict(self, obs, state=None, episode_start=None, deterministic=False):
        return np.full((len(obs), 1), 0.5, dtype=np.float32), None


def test_every_point_of_a_curve_starts_from_the_same_states(grid_module):
    # On Pendulum the return of one fixed policy moves by hundreds with the initial states: points drawing new states
    # would move with the draw. Seeded afresh before each evaluation, the same policy scores the same at every point.
    curve = grid_module.Curve("Pendulum-v1", 3, 10)
    for step in (1, 2, 3):
        curve(_ConstantPolicy(), step)
    values = [value for _, value in curve.points]
    assert values[0] == values[1] == values[2], values
    other_seed = grid_module.Curve("Pendulum-v1", 4, 10)
    other_seed(_ConstantPolicy(), 1)
    assert other_seed.points[0][1] != values[0]  # another run's seed draws its own states


def test_the_bc_baseline_takes_its_own_weight_decay_and_iq_learn_ignores_it(grid_module):
    # The YAML's weight_decay is IQ-Learn's: the plain baseline must not pick it up, and BC's key must not reach IQLearn.
    cell = next(cell for cell in grid_module.SUITES["offline-report"][0] if cell.env_id == "CartPole-v1")
    curve = grid_module.Curve(cell.env_id, 0, 1)
    settings = grid_module.settings_of(cell, {})
    assert settings.get("weight_decay", 0) > 0  # the YAML writes IQ-Learn's out
    plain = grid_module.train(cell, "bc", settings, 0, 4, curve, 100)
    assert [group["weight_decay"] for group in plain.optimizer.param_groups] == [0.0]
    decayed = grid_module.train(cell, "bc", {**settings, "bc_weight_decay": 0.01}, 0, 4, curve, 100)
    assert [group["weight_decay"] for group in decayed.optimizer.param_groups] == [0.01]
    iq = grid_module.train(cell, "iq", {**settings, "bc_weight_decay": 0.01, "learning_starts": 0}, 0, 4, curve, 100)
    assert iq.weight_decay == settings["weight_decay"]


def test_state_only_cells_train_on_demos_without_actions(grid_module):
    cells = grid_module.SUITES["state-only"][0]
    assert cells and all(cell.state_only and cell.split == "report" for cell in cells)
    # the same settings on the tuning experts' demos, where the state-only default is chosen
    tune = grid_module.SUITES["state-only-tune"][0]
    assert tune and all(cell.state_only and cell.split == "tune" for cell in tune)
    assert {cell.demos for cell in tune}.isdisjoint(cell.demos for cell in cells)
    cells = cells + tune
    for cell in cells:
        assert not grid_module.load_demos(cell, 0).has_actions, cell
    with_actions = next(cell for cell in grid_module.SUITES["online-discrete-report"][0] if cell.env_id == "CartPole-v1")
    assert grid_module.load_demos(with_actions, 0).has_actions


def test_zero_action_return_is_the_return_of_never_acting(benchmarks_on_path):
    # MountainCarContinuous pays -0.1 * action^2 per step and 100 at the goal, which the car never reaches without
    # pushing: zero actions score exactly 0 over the 999-step time limit.
    from baselines import zero_action_return

    assert zero_action_return("MountainCarContinuous-v0", 2, seed=0) == 0.0
    assert zero_action_return("Pendulum-v1", 2, seed=0) < 0.0


def test_a_checkpointed_run_goes_on_from_its_checkpoint_with_its_curve(grid_module, tmp_path, monkeypatch):
    # An interrupted run is stood in for by the same run with a shorter budget: it leaves its checkpoint at step 100
    # (with the curve up to there); the run with the whole budget goes on from it instead of starting over.
    cell = next(cell for cell in grid_module.SUITES["online-report"][0] if cell.env_id == "Pendulum-v1")
    folder = grid_module.run_folder(tmp_path, cell, "iq", "default", 0, True)
    monkeypatch.setattr(grid_module, "budget_of", lambda cell, quick: 150)
    stopped = grid_module.run_one(cell, "iq", "default", {}, 0, True, checkpoints=str(tmp_path), checkpoint_every=100)
    assert stopped["resumed_at"] == [] and [step for step, _ in stopped["curve"]] == [75, 150]
    assert (folder / "rl_model_100_steps.zip").is_file()
    monkeypatch.setattr(grid_module, "budget_of", lambda cell, quick: 300)
    resumed = grid_module.run_one(cell, "iq", "default", {}, 0, True, checkpoints=str(tmp_path), checkpoint_every=100)
    assert resumed["resumed_at"] == [100]
    # the point taken before the checkpoint is kept, not re-run; the rest are the resumed run's own
    assert resumed["curve"][0] == stopped["curve"][0]
    assert [step for step, _ in resumed["curve"]] == [75, 150, 300]
    with pytest.raises(ValueError, match="--checkpoints does not resume --holdout"):
        grid_module.run_one(cell, "iq", "default", {}, 0, True, holdout=True, checkpoints=str(tmp_path))


def test_a_run_resumed_twice_goes_on_in_envs_of_different_seeds(grid_module, tmp_path, monkeypatch):
    from stable_baselines3.common.vec_env import DummyVecEnv

    seeds: list[int | None] = []
    seed_of_dummy_vec_env = DummyVecEnv.seed
    monkeypatch.setattr(DummyVecEnv, "seed", lambda env, seed=None: (seeds.append(seed), seed_of_dummy_vec_env(env, seed))[1])
    cell = next(cell for cell in grid_module.SUITES["online-report"][0] if cell.env_id == "Pendulum-v1")
    for budget in (150, 250, 350):  # stopped after its checkpoint at 100, then at 200, then run to the end
        monkeypatch.setattr(grid_module, "budget_of", lambda cell, quick, budget=budget: budget)
        row = grid_module.run_one(cell, "iq", "default", {}, 0, True, checkpoints=str(tmp_path), checkpoint_every=100)
    assert row["resumed_at"] == [100, 200]
    resumed_seeds = [seed for seed in seeds if seed is not None and seed >= 30_000]
    # the env of each resume is seeded apart from the other resume's (the first resume's seed is also the fresh run's)
    assert resumed_seeds[-1] == grid_module.resumed_env_seed(0, 2) != grid_module.resumed_env_seed(0, 1)
    assert grid_module.resumed_env_seed(0, 1) in resumed_seeds


def test_the_grid_removes_a_run_s_checkpoints_once_its_row_is_written(tmp_path):
    results, checkpoints = tmp_path / "grid.jsonl", tmp_path / "checkpoints"
    grid("run", "online-report", "--quick", "--env", "Pendulum-v1", "--methods", "iq", "--seeds", "0",
         "--results", str(results), "--checkpoints", str(checkpoints), "--checkpoint-every", "100")  # fmt: skip
    (row,) = [json.loads(line) for line in results.read_text().splitlines()]
    assert row["resumed_at"] == [] and row["curve"][-1][0] == row["budget_run"]
    assert checkpoints.is_dir() and not any(checkpoints.iterdir())


def test_keep_checkpoints_keeps_the_models_of_a_finished_run_and_not_its_buffers(tmp_path):
    results, checkpoints = tmp_path / "grid.jsonl", tmp_path / "checkpoints"
    grid("run", "online-report", "--quick", "--env", "Pendulum-v1", "--methods", "iq", "--seeds", "0", "--results",
         str(results), "--checkpoints", str(checkpoints), "--checkpoint-every", "100", "--keep-checkpoints")  # fmt: skip
    (row,) = [json.loads(line) for line in results.read_text().splitlines()]
    (folder,) = checkpoints.iterdir()
    steps = sorted(int(path.name.split("_")[2]) for path in folder.iterdir())
    assert all(path.suffix == ".zip" for path in folder.iterdir())
    assert steps[-1] == row["budget_run"] and len(steps) >= 2  # every checkpoint's model, then the final one


def test_keep_checkpoints_without_checkpoints_is_refused():
    result = subprocess.run(
        [sys.executable, "grid.py", "run", "online-report", "--quick", "--keep-checkpoints"],
        cwd=REPO / "benchmarks", capture_output=True, text=True,
    )  # fmt: skip
    assert result.returncode == 2 and "give --checkpoints too" in result.stderr


def test_num_threads_sets_the_torch_threads_of_a_run_and_its_row_says_so(tmp_path):
    results = tmp_path / "grid.jsonl"
    grid("run", "online-report", "--quick", "--env", "Pendulum-v1", "--methods", "iq", "--seeds", "0",
         "--results", str(results), "--num-threads", "2")  # fmt: skip
    (row,) = [json.loads(line) for line in results.read_text().splitlines()]
    assert row["machine"].endswith("torch threads 2")


def test_num_threads_below_one_is_refused():
    result = subprocess.run(
        [sys.executable, "grid.py", "run", "online-report", "--quick", "--num-threads", "0"],
        cwd=REPO / "benchmarks", capture_output=True, text=True,
    )  # fmt: skip
    assert result.returncode == 2 and "--num-threads must be at least 1, got 0" in result.stderr


def test_sqil_gets_its_own_terminal_value_and_none_of_iq_learn_s_options(grid_module):
    settings = {"terminal_value": "learned", "weight_decay": 1e-4, "actor_bc_weight": 0.4, "gamma": 0.99}
    assert grid_module.algorithm_kwargs("sqil", settings, True) == {"gamma": 0.99}  # a YAML entry's are IQ-Learn's
    with_own = grid_module.algorithm_kwargs("sqil", {**settings, "sqil_terminal_value": "learned"}, True)
    assert with_own == {"gamma": 0.99, "terminal_value": "learned"}
    iq = grid_module.algorithm_kwargs("iq", {**settings, "sqil_terminal_value": "learned", "bc_weight_decay": 0.1}, False)
    assert iq == {**settings, "online": False}


_run_one_of_the_grid = None


def _run_one_failing_on_seed_1(cell, method, variant, overrides, seed, *args, **kwargs):
    if seed == 1:
        raise RuntimeError("this run fails")
    return _run_one_of_the_grid(cell, method, variant, overrides, seed, *args, **kwargs)


def test_a_failed_run_keeps_the_rows_of_the_others_and_the_suite_exits_naming_it(grid_module, tmp_path, monkeypatch, capsys):
    # Before, the first failed run ended the loop that writes rows while the pool still ran every queued run: their rows
    # were lost. Now each finished run's row is written, the failure is told at once, and the suite exits non-zero.
    global _run_one_of_the_grid
    _run_one_of_the_grid = grid_module.run_one
    monkeypatch.setattr(grid_module, "run_one", _run_one_failing_on_seed_1)  # the pool's workers are forked from here
    results = tmp_path / "grid.jsonl"
    argv = ["grid.py", "run", "offline-report", "--quick", "--env", "CartPole-v1", "--demos", "1", "--methods", "bc"]
    monkeypatch.setattr(sys, "argv", [*argv, "--seeds", "1", "0", "--results", str(results)])
    with pytest.raises(SystemExit, match="1 of 2 runs failed") as failure:
        grid_module.main()
    assert "CartPole-v1 report 1 demos bc/default seed 1: RuntimeError: this run fails" in str(failure.value)
    assert "this run fails" in capsys.readouterr().err  # its traceback, told when it failed
    (row,) = [json.loads(line) for line in results.read_text().splitlines()]
    assert row["seed"] == 0 and row["method"] == "bc"


def test_gail_runs_from_a_demo_shorter_than_its_discriminator_batch(tmp_path):
    pytest.importorskip("imitation", reason="GAIL comes from the imitation library (pip install --no-deps imitation)")
    results = tmp_path / "grid.jsonl"
    # one MountainCarContinuous demo is 155 transitions, the batch 256: imitation refuses demo batches larger than its demos
    grid("run", "unlisted-report", "--quick", "--env", "MountainCarContinuous-v0", "--demos", "1", "--methods", "gail",
         "--seeds", "0", "--results", str(results))  # fmt: skip
    (row,) = [json.loads(line) for line in results.read_text().splitlines()]
    assert row["method"] == "gail" and row["demo_transitions"] < 256
