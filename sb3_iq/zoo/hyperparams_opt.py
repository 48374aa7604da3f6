"""Optuna sampler of IQ-Learn hyperparameters, in RL Zoo's format (``rl_zoo3/hyperparams_opt.py``).

RL Zoo calls ``HYPERPARAMS_SAMPLER[algo](trial, n_actions, n_envs, additional_args)`` once per trial and
passes the result, on top of the run's fixed hyperparameters (the YAML entry and ``-params``), to the model's
constructor. ``n_actions`` is the dimension of a ``Box`` action space and 0 otherwise. The sampler also needs
to know whether the run is online (the ``"mixture"`` value term needs agent samples) and whether its inputs
are images (``"w1"``'s gradient penalty needs flat observations), which that signature does not carry: they
are read from ``additional_args`` when present (``online``, ``policy``), else from the study's user
attributes, where RL Zoo stores the run's fixed hyperparameters when it creates the study.
"""

from __future__ import annotations

import functools
from typing import Any

import optuna

#: Divergences tried on any observation space.
DIVERGENCES: tuple[str, ...] = ("chi2", "hellinger", "js", "reverse_kl", "tv")
#: Added for flat (``MlpPolicy``) observations only: its gradient penalty interpolates flat inputs.
FLAT_ONLY_DIVERGENCES: tuple[str, ...] = ("w1",)
#: Estimators of the value term; "mixture" needs the agent's samples (online).
OFFLINE_VALUE_TERMS: tuple[str, ...] = ("expert", "v0", "v0_expert")
ONLINE_VALUE_TERMS: tuple[str, ...] = ("mixture", "expert", "v0", "v0_expert")

BATCH_SIZES: tuple[int, ...] = (32, 64, 128, 256, 512)
TAUS: tuple[float, ...] = (0.005, 0.01, 0.05, 1.0)
TARGET_UPDATE_INTERVALS: tuple[int, ...] = (1, 4, 100, 1000)
WEIGHT_DECAYS: tuple[float, ...] = (0.0, 1e-5, 1e-4, 1e-3)


def _as_bool(value: Any) -> bool:
    if isinstance(value, str):
        return value.strip().lower() in ("true", "1", "yes")
    return bool(value)


def run_settings(trial: optuna.Trial, additional_args: dict[str, Any]) -> tuple[bool | None, bool]:
    """Whether the run is online, and whether its observations are flat (``MlpPolicy``).

    :param trial: the trial being sampled
    :param additional_args: RL Zoo's ``additional_args``; ``online`` and ``policy`` keys win if present
    :return: ``(online, flat_observations)``. ``online`` is None when nothing tells (no ``online`` key, and the
        study holds no saved hyperparameters); with saved hyperparameters but no ``online`` key it is IQLearn's
        default, True. Observations count as flat only for a known ``MlpPolicy``.
    """
    known: dict[str, Any] = {}
    study = getattr(trial, "study", None)
    if study is not None:
        known.update(study.user_attrs)
    known.update({key: additional_args[key] for key in ("online", "policy") if key in additional_args})
    online: bool | None = None
    if "online" in known:
        online = _as_bool(known["online"])
    elif "policy" in known:
        online = True
    policy = known.get("policy")
    flat = (policy if isinstance(policy, str) else getattr(policy, "__name__", "")) == "MlpPolicy"
    return online, flat


def sample_iq_params(trial: optuna.Trial, n_actions: int, n_envs: int, additional_args: dict) -> dict[str, Any]:
    """Sampler for IQ-Learn hyperparameters.

    Learning rates (critic, and the actor's for ``Box`` actions), batch size, temperature ``ent_coef``,
    divergence (``alpha_chi`` for chi^2; ``"w1"`` only for flat observations), value term (``"mixture"`` only
    when the run is known to be online) and target network (``use_target_network``, then ``tau`` and
    ``target_update_interval``) and the optimisers' ``weight_decay``.

    :param trial: the Optuna trial
    :param n_actions: dimension of a ``Box`` action space, 0 for discrete actions
    :param n_envs: number of parallel environments (unused)
    :param additional_args: RL Zoo's extra arguments (see :func:`run_settings`)
    :return: keyword arguments of :class:`sb3_iq.IQLearn`
    """
    online, flat = run_settings(trial, additional_args)
    params: dict[str, Any] = {"learning_rate": trial.suggest_float("learning_rate", 1e-5, 1e-3, log=True)}
    if n_actions > 0:
        params["actor_learning_rate"] = trial.suggest_float("actor_learning_rate", 1e-6, 1e-3, log=True)
    params["batch_size"] = trial.suggest_categorical("batch_size", BATCH_SIZES)
    params["ent_coef"] = trial.suggest_float("ent_coef", 1e-3, 1.0, log=True)
    divergences = DIVERGENCES + FLAT_ONLY_DIVERGENCES if flat else DIVERGENCES
    params["divergence"] = trial.suggest_categorical("divergence", divergences)
    if params["divergence"] == "chi2":
        params["alpha_chi"] = trial.suggest_float("alpha_chi", 0.05, 5.0, log=True)
    value_terms = ONLINE_VALUE_TERMS if online is True else OFFLINE_VALUE_TERMS
    params["value_term"] = trial.suggest_categorical("value_term", value_terms)
    params["use_target_network"] = trial.suggest_categorical("use_target_network", (True, False))
    if params["use_target_network"]:
        params["tau"] = trial.suggest_categorical("tau", TAUS)
        params["target_update_interval"] = trial.suggest_categorical("target_update_interval", TARGET_UPDATE_INTERVALS)
    params["weight_decay"] = trial.suggest_categorical("weight_decay", WEIGHT_DECAYS)
    return convert_iq_params(params)


def build_or_prune(algo_class: type, *args: Any, **kwargs: Any) -> Any:
    """``algo_class(*args, **kwargs)``, a ``ValueError`` (hyperparameters the model refuses) made a pruned trial."""
    try:
        return algo_class(*args, **kwargs)
    except ValueError as err:
        if kwargs.get("env") is not None:
            kwargs["env"].close()  # RL Zoo closes a trial's env only after learn()
        print(f"Trial pruned: the model refused its hyperparameters: {err}")
        raise optuna.TrialPruned(str(err)) from err


def install(algo_name: str) -> None:
    """Make RL Zoo's ``-optimize`` prune a trial whose sampled hyperparameters the model refuses (idempotent).

    The sampler does not know every fixed setting of the run (a ``target_clip: auto`` in the YAML, state-only demos,
    a weight decay in ``policy_kwargs``), so some combinations it draws are refused with a ``ValueError`` when the
    model is built. RL Zoo prunes errors raised while a trial *learns* and lets one raised while it is *built* end the
    whole study; for ``algo_name`` the latter are pruned too, with the refusal printed, as RL Zoo prints its own.
    During the optimisation (its trials may run in threads, ``--n-jobs``) the entry ``ALGOS[algo_name]`` is
    :func:`build_or_prune` of the class, from which RL Zoo's ``objective`` builds every trial's model.
    """
    from rl_zoo3.exp_manager import ExperimentManager
    from rl_zoo3.utils import ALGOS

    if getattr(ExperimentManager, "_sb3_iq_pruning_installed", False):
        return
    optimize = ExperimentManager.hyperparameters_optimization

    @functools.wraps(optimize)
    def optimize_pruning_refusals(self: Any) -> None:
        if self.algo != algo_name:
            return optimize(self)
        algo_class = ALGOS[algo_name]
        ALGOS[algo_name] = functools.partial(build_or_prune, algo_class)  # type: ignore[assignment]
        try:
            return optimize(self)
        finally:
            ALGOS[algo_name] = algo_class

    ExperimentManager.hyperparameters_optimization = optimize_pruning_refusals  # type: ignore[method-assign]
    ExperimentManager._sb3_iq_pruning_installed = True  # type: ignore[attr-defined]


def convert_iq_params(sampled_params: dict[str, Any]) -> dict[str, Any]:
    """Turn a trial's parameters into :class:`sb3_iq.IQLearn` keyword arguments (RL Zoo's ``--trial-id``).

    The sampler's parameters are named and valued as the constructor's arguments, so this is a copy.

    :param sampled_params: ``trial.params``
    :return: the hyperparameters
    """
    return dict(sampled_params)


__all__ = ["build_or_prune", "convert_iq_params", "install", "run_settings", "sample_iq_params"]
