"""RL Baselines3 Zoo integration of IQ-Learn.

RL Zoo has no plugin mechanism: its scripts check ``--algo`` against the one shared dict
``rl_zoo3.utils.ALGOS`` and look up Optuna samplers in ``rl_zoo3.hyperparams_opt.HYPERPARAMS_SAMPLER``.
:func:`register` adds ``iq`` to both (the pattern SBX documents); ``python -m sb3_iq.zoo`` (see
:mod:`sb3_iq.zoo.__main__`) registers it and then hands over to RL Zoo's own ``train`` / ``enjoy`` /
``record_video``, and adds ``record-expert`` (:mod:`sb3_iq.zoo.record_expert`).
"""

from __future__ import annotations

from sb3_iq.paths import REPO_ROOT, hyperparams_path

#: The name of IQ-Learn in RL Zoo's ``--algo``.
ALGO_NAME = "iq"

#: The hyperparameters ``--algo iq`` reads when no ``--conf-file`` is given.
DEFAULT_CONFIG = hyperparams_path(ALGO_NAME)


def register() -> None:
    """Add IQ-Learn to RL Zoo's shared registries (idempotent).

    ``ALGOS["iq"]`` is :class:`sb3_iq.IQLearn`; ``HYPERPARAMS_SAMPLER["iq"]`` and ``HYPERPARAMS_CONVERTER["iq"]``
    are :func:`sb3_iq.zoo.hyperparams_opt.sample_iq_params` and :func:`~sb3_iq.zoo.hyperparams_opt.convert_iq_params`;
    ``--save-freq`` and ``-i`` of ``--algo iq`` save and resume whole checkpoints (:mod:`sb3_iq.zoo.resume`), and
    ``-optimize`` prunes a trial whose sampled hyperparameters the model refuses (:func:`~sb3_iq.zoo.hyperparams_opt.install`).
    """
    from rl_zoo3.hyperparams_opt import HYPERPARAMS_CONVERTER, HYPERPARAMS_SAMPLER
    from rl_zoo3.utils import ALGOS

    from sb3_iq.iq import IQLearn
    from sb3_iq.zoo import hyperparams_opt, resume

    ALGOS[ALGO_NAME] = IQLearn
    HYPERPARAMS_SAMPLER[ALGO_NAME] = hyperparams_opt.sample_iq_params
    HYPERPARAMS_CONVERTER[ALGO_NAME] = hyperparams_opt.convert_iq_params
    resume.install(ALGO_NAME)
    hyperparams_opt.install(ALGO_NAME)


__all__ = ["ALGO_NAME", "DEFAULT_CONFIG", "REPO_ROOT", "register"]
