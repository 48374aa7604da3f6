"""``python -m sb3_iq.zoo SUBCOMMAND ...`` (console script ``sb3-iq-zoo``): RL Zoo with IQ-Learn registered.

Subcommands:

- ``train``, ``enjoy``, ``record_video``: RL Zoo's own scripts, with RL Zoo's own flags, after
  :func:`sb3_iq.zoo.register` has added ``iq`` to ``ALGOS`` and ``HYPERPARAMS_SAMPLER``. ``train --algo iq``
  without ``--conf-file`` reads the project's ``hyperparams/iq.yml``. ``record_video`` also takes
  ``--num-threads N`` (RL Zoo's script has no such flag). ``train --resumable-checkpoints`` makes ``--save-freq``
  checkpoints of another off-policy algorithm resumable with ``-i`` as those of ``--algo iq`` are (replay buffer and
  state beside each; every model zip kept), :mod:`sb3_iq.zoo.resume`.
- ``record-expert``: roll out a trained agent of any algorithm into a demo file (see
  :mod:`sb3_iq.zoo.record_expert`).

Examples::

    python -m sb3_iq.zoo train --algo iq --env CartPole-v1 --num-threads 1
    python -m sb3_iq.zoo enjoy --algo iq --env CartPole-v1 -f logs --no-render
    python -m sb3_iq.zoo record-expert --algo ppo --env CartPole-v1 -f logs --n-episodes 50 -o demos.npz
"""

from __future__ import annotations

import argparse
import runpy
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager

from sb3_iq.zoo import ALGO_NAME, DEFAULT_CONFIG, register

PROG = "python -m sb3_iq.zoo"
USAGE = f"""usage: {PROG} {{train,enjoy,record_video,record-expert}} [RL Zoo's flags ...]

RL Baselines3 Zoo with IQ-Learn registered as --algo {ALGO_NAME}.

  train          rl_zoo3's train (--algo {ALGO_NAME} reads {DEFAULT_CONFIG} unless --conf-file is given;
                 --resumable-checkpoints: --save-freq checkpoints of any off-policy --algo resume whole with -i)
  enjoy          rl_zoo3's enjoy
  record_video   rl_zoo3's record_video (also takes --num-threads)
  record-expert  roll out a trained agent into an ExpertData demo file (.npz)

'{PROG} SUBCOMMAND -h' lists the flags of each.
"""


@contextmanager
def _argv(prog: str, args: list[str]) -> Iterator[None]:
    """Run RL Zoo's argparse-based scripts on ``args``, restoring ``sys.argv`` afterwards."""
    saved = sys.argv
    sys.argv = [prog, *args]
    try:
        yield
    finally:
        sys.argv = saved


def _train_options(args: list[str]) -> argparse.Namespace:
    """The few ``train`` flags the launcher looks at, parsed the way RL Zoo's parser reads them."""
    parser = argparse.ArgumentParser(add_help=False)
    parser.add_argument("--algo", default="ppo")
    parser.add_argument("-conf", "--conf-file", default=None)
    parser.add_argument("-optimize", "--optimize-hyperparameters", action="store_true", default=False)
    parser.add_argument("--storage", default=None)
    known, _ = parser.parse_known_args(args)
    return known


def train_args(args: list[str]) -> list[str]:
    """``args`` with ``--conf-file hyperparams/iq.yml`` (of the repository) added for ``--algo iq`` without one.

    :param args: the arguments of ``train``
    :return: the arguments handed to RL Zoo's ``train``
    :raises FileNotFoundError: when the project's ``hyperparams/iq.yml`` is needed and missing
    """
    options = _train_options(args)
    if options.algo != ALGO_NAME or options.conf_file is not None:
        return list(args)
    if not DEFAULT_CONFIG.is_file():
        raise FileNotFoundError(
            f"--algo {ALGO_NAME} reads {DEFAULT_CONFIG} when no --conf-file is given, and that file does not exist "
            "(a broken install of sb3-iq?): pass --conf-file"
        )
    return [*args, "--conf-file", str(DEFAULT_CONFIG)]


#: ``train`` flag (not RL Zoo's): resumable ``--save-freq`` checkpoints for an off-policy algorithm other than iq.
RESUMABLE_FLAG = "--resumable-checkpoints"


def _train(args: list[str]) -> None:
    from rl_zoo3.train import train
    from rl_zoo3.utils import ALGOS
    from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm

    from sb3_iq.zoo import resume

    if RESUMABLE_FLAG in args:
        args = [arg for arg in args if arg != RESUMABLE_FLAG]
        algo = _train_options(args).algo
        if algo not in ALGOS or not issubclass(ALGOS[algo], OffPolicyAlgorithm):
            raise SystemExit(
                f"{PROG} train: {RESUMABLE_FLAG} needs an off-policy --algo (its checkpoints hold the replay buffer), "
                f"got --algo {algo}"
            )
        if algo != ALGO_NAME:
            # RL Zoo keeps every checkpoint's model zip: so do these (the buffers and state files of the newest two)
            resume.install(algo, keep_models=True)
    args = train_args(args)
    with _argv(f"{PROG} train", args):
        try:
            train()
        except ImportError as error:
            # RL Zoo writes its optimisation report with study.trials_dataframe(), which needs pandas (which
            # rl_zoo3 does not declare). By then every trial has finished and the best one has been printed; the
            # others are kept only in a --storage database.
            options = _train_options(args)
            if not (options.optimize_hyperparameters and "pandas" in str(error)):
                raise
            kept = (
                f"every trial is kept in {options.storage}"
                if options.storage
                else "the other trials are lost (pass --storage to keep them)"
            )
            print(
                f"{PROG} train: the optimisation finished and its best trial is printed above, but RL Zoo could not "
                f"write its report ({error}; `pip install pandas` gives it); {kept}",
                file=sys.stderr,
            )


def _enjoy(args: list[str]) -> None:
    from rl_zoo3.enjoy import enjoy

    with _argv(f"{PROG} enjoy", args):
        enjoy()


def _record_video(args: list[str]) -> None:
    parser = argparse.ArgumentParser(add_help=False)
    parser.add_argument("--num-threads", type=int, default=-1)
    options, rest = parser.parse_known_args(args)
    if options.num_threads > 0:
        import torch as th

        th.set_num_threads(options.num_threads)
    # rl_zoo3.record_video is a script: its code runs under `if __name__ == "__main__"`.
    with _argv(f"{PROG} record_video", rest):
        runpy.run_module("rl_zoo3.record_video", run_name="__main__", alter_sys=False)


def _record_expert(args: list[str]) -> None:
    from sb3_iq.zoo.record_expert import record_expert

    record_expert(args)


COMMANDS: dict[str, Callable[[list[str]], None]] = {
    "train": _train,
    "enjoy": _enjoy,
    "record_video": _record_video,
    "record-video": _record_video,
    "record-expert": _record_expert,
    "record_expert": _record_expert,
}


def main(argv: list[str] | None = None) -> None:
    """Entry point of ``python -m sb3_iq.zoo`` and ``sb3-iq-zoo``.

    :param argv: ``[SUBCOMMAND, *flags]`` (default: ``sys.argv[1:]``)
    """
    argv = sys.argv[1:] if argv is None else list(argv)
    if not argv or argv[0] in ("-h", "--help"):
        print(USAGE, end="")
        if not argv:
            raise SystemExit(2)
        return
    command, args = argv[0], argv[1:]
    if command not in COMMANDS:
        print(USAGE, end="", file=sys.stderr)
        raise SystemExit(f"{PROG}: unknown subcommand {command!r}; choose from {', '.join(COMMANDS)}")
    register()
    COMMANDS[command](args)


if __name__ == "__main__":
    main()
