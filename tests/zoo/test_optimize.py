"""``train --algo iq -optimize``: the Optuna sampler in RL Zoo's format and a run on a shared SQLite storage."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import optuna
import pytest
from optuna.trial import TrialState

from sb3_iq import IQLearn
from sb3_iq.zoo.hyperparams_opt import OFFLINE_VALUE_TERMS, ONLINE_VALUE_TERMS, run_settings, sample_iq_params
from tests.zoo.helpers import iq_cartpole_params, run_zoo

ZOO_ARGS: dict[str, Any] = {"using_her_replay_buffer": False, "her_kwargs": {}}


def trials(user_attrs: dict[str, str], n: int = 8) -> list[optuna.Trial]:
    """``n`` trials of a study whose user attributes are RL Zoo's saved fixed hyperparameters."""
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=0))
    for key, value in user_attrs.items():
        study.set_user_attr(key, value)
    return [study.ask() for _ in range(n)]


def test_offline_discrete_sampling(cartpole_demo: Path) -> None:
    for trial in trials({"online": "False", "policy": "MlpPolicy"}):
        params = sample_iq_params(trial, 0, 1, ZOO_ARGS)
        assert params["value_term"] in OFFLINE_VALUE_TERMS
        assert "actor_learning_rate" not in params
        assert ("alpha_chi" in params) == (params["divergence"] == "chi2")
        assert ("tau" in params) == params["use_target_network"]
        assert "w1" in trial.distributions["divergence"].choices  # type: ignore[attr-defined]
        IQLearn("MlpPolicy", "CartPole-v1", expert_data=cartpole_demo, online=False, **params)


def test_online_continuous_image_sampling() -> None:
    for trial in trials({"online": "True", "policy": "CnnPolicy"}, n=4):
        params = sample_iq_params(trial, 2, 1, ZOO_ARGS)
        assert "actor_learning_rate" in params
        assert trial.distributions["value_term"].choices == ONLINE_VALUE_TERMS  # type: ignore[attr-defined]
        assert "w1" not in trial.distributions["divergence"].choices  # type: ignore[attr-defined]


def test_additional_args_win_over_the_study() -> None:
    (trial,) = trials({"online": "True"}, n=1)
    sample_iq_params(trial, 0, 1, {**ZOO_ARGS, "online": False})
    assert trial.distributions["value_term"].choices == OFFLINE_VALUE_TERMS  # type: ignore[attr-defined]


def test_optimize_on_a_shared_sqlite_storage(cartpole_demo: Path, tmp_path: Path) -> None:
    storage = f"sqlite:///{tmp_path / 'study.db'}"
    run_zoo(
        "train",
        *("--algo", "iq", "--env", "CartPole-v1", "-f", str(tmp_path / "logs"), "--seed", "0", "-optimize"),
        *("--n-trials", "2", "--n-timesteps", "200", "--storage", storage, "--study-name", "iq-test"),
        *("--n-startup-trials", "1", "--n-evaluations", "1", "--pruner", "none", "--no-optim-plots", "--eval-episodes", "2"),
        *iq_cartpole_params(cartpole_demo),
    )
    study = optuna.load_study(study_name="iq-test", storage=storage)
    complete = study.get_trials(states=[TrialState.COMPLETE])
    assert len(complete) == 2
    assert all(trial.params["value_term"] in OFFLINE_VALUE_TERMS for trial in complete)  # offline run


def test_a_trial_the_model_refuses_is_pruned_and_the_study_goes_on(
    cartpole_demo: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # A fixed target_clip "auto" has no bound for the divergences other than chi2 and tv: the trials that sample one
    # are refused when the model is built, which RL Zoo alone would let end the study.
    storage = f"sqlite:///{tmp_path / 'study.db'}"
    run_zoo(
        "train",
        *("--algo", "iq", "--env", "CartPole-v1", "-f", str(tmp_path / "logs"), "--seed", "0", "-optimize"),
        *("--n-trials", "6", "--n-timesteps", "100", "--storage", storage, "--study-name", "iq-refused"),
        *("--sampler", "random", "--n-evaluations", "1", "--pruner", "none", "--no-optim-plots", "--eval-episodes", "2"),
        *iq_cartpole_params(cartpole_demo, "target_clip:'auto'"),
    )
    trials = optuna.load_study(study_name="iq-refused", storage=storage).trials
    pruned = [trial for trial in trials if trial.state == TrialState.PRUNED]
    complete = [trial for trial in trials if trial.state == TrialState.COMPLETE]
    assert len(trials) == 6 and pruned and complete
    assert all(trial.params["divergence"] not in ("chi2", "tv") for trial in pruned)
    assert all(trial.params["divergence"] in ("chi2", "tv") for trial in complete)
    assert "pruned: the model refused its hyperparameters: no reward bound is known for divergence=" in capsys.readouterr().out


def test_run_settings_without_an_online_key() -> None:
    # RL Zoo saved the fixed hyperparameters but the YAML left `online` to IQLearn's default (True).
    (trial,) = trials({"policy": "MlpPolicy"}, n=1)
    assert run_settings(trial, ZOO_ARGS) == (True, True)
    # Nothing known: only the value terms valid both online and offline are sampled.
    (trial,) = trials({}, n=1)
    assert run_settings(trial, ZOO_ARGS) == (None, False)
    sample_iq_params(trial, 0, 1, ZOO_ARGS)
    assert trial.distributions["value_term"].choices == OFFLINE_VALUE_TERMS  # type: ignore[attr-defined]
