"""``record-expert``: roll out a trained RL Zoo agent and save its episodes as :class:`~sb3_iq.data.ExpertData`.

The run is found and its environment rebuilt as RL Zoo's ``enjoy`` does (``get_model_path``,
``get_saved_hyperparams``, ``create_test_env``): the saved ``config.yml`` (env wrappers, frame stack,
``normalize``), ``args.yml`` (``env_kwargs``) and ``vecnormalize.pkl`` statistics (frozen: ``training=False``,
``norm_reward=False``). Episodes end as the env's own ``TimeLimit`` and termination say, and the two are kept
apart in the file; observations are stored unnormalised. Image observations are stored channel-first, as
RL Zoo's training envs (``VecTransposeImage``) give them to a model trained on them, e.g. ``iq``'s ``atari``
entry.

Example::

    python -m sb3_iq.zoo record-expert --algo ppo --env CartPole-v1 -f logs --n-episodes 50 -o demos.npz
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib
import os
from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from huggingface_sb3 import EnvironmentName
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.preprocessing import is_image_space, is_image_space_channels_first
from stable_baselines3.common.utils import set_random_seed
from stable_baselines3.common.vec_env import VecEnv, VecNormalize, VecTransposeImage

from sb3_iq.data import ExpertData
from sb3_iq.zoo import register


def build_parser() -> argparse.ArgumentParser:
    """The arguments of ``record-expert``: RL Zoo ``enjoy``'s run selection and loading flags, plus the recording's.

    :return: the parser
    """
    from rl_zoo3.utils import ALGOS, StoreDict

    parser = argparse.ArgumentParser(
        prog="python -m sb3_iq.zoo record-expert",
        description="Roll out a trained RL Zoo agent and save its episodes as sb3_iq ExpertData (.npz).",
    )
    parser.add_argument("--env", help="environment ID", type=EnvironmentName, default="CartPole-v1")
    parser.add_argument("-f", "--folder", help="Log folder (RL Zoo's -f of train)", type=str, default="logs")
    parser.add_argument("--algo", help="RL Algorithm", default="ppo", type=str, required=False, choices=list(ALGOS.keys()))
    parser.add_argument("--exp-id", help="Experiment ID (default: 0: latest, -1: no exp folder)", default=0, type=int)
    parser.add_argument("-o", "--output", help="Demo file to write (.npz)", type=str, required=True)
    parser.add_argument("--n-episodes", help="Number of episodes to record", default=50, type=int)
    parser.add_argument("--min-return", help="Keep only the episodes whose return is at least this", default=None, type=float)
    parser.add_argument(
        "--max-episodes",
        help="The most episodes rolled out to find --n-episodes good ones (default: max(100, 10 * n-episodes))",
        default=None,
        type=int,
    )
    parser.add_argument("--n-envs", help="Number of environments", default=1, type=int)
    parser.add_argument("--deterministic", action="store_true", default=False, help="Use deterministic actions")
    parser.add_argument("--stochastic", action="store_true", default=False, help="Use stochastic actions")
    parser.add_argument("--seed", help="Random generator seed", type=int, default=0)
    parser.add_argument(
        "--load-best", action="store_true", default=False, help="Load best model instead of last model if available"
    )
    parser.add_argument(
        "--load-checkpoint",
        type=int,
        help="Load checkpoint instead of last model if available, you must pass the number of timesteps corresponding to it",
    )
    parser.add_argument(
        "--load-last-checkpoint",
        action="store_true",
        default=False,
        help="Load last checkpoint instead of last model if available",
    )
    parser.add_argument(
        "--env-kwargs", type=str, nargs="+", action=StoreDict, help="Optional keyword argument to pass to the env constructor"
    )
    parser.add_argument(
        "--custom-objects",
        action="store_true",
        default=False,
        help="Use custom objects to solve loading issues (always on, as in RL Zoo's enjoy on Python 3.8+)",
    )
    parser.add_argument("--device", help="PyTorch device to be use (ex: cpu, cuda...)", default="auto", type=str)
    parser.add_argument("--num-threads", help="Number of threads for PyTorch (-1 to use default)", default=-1, type=int)
    parser.add_argument(
        "--gym-packages",
        type=str,
        nargs="+",
        default=[],
        help="Additional external Gym environment package modules to import",
    )
    return parser


def _env_kwargs(hyperparams: dict[str, Any], run_params_path: str, cli_kwargs: dict[str, Any] | None) -> dict[str, Any]:
    """The env's keyword arguments, as RL Zoo's ``enjoy`` rebuilds them: config, then ``args.yml``, then the CLI."""
    import yaml

    env_kwargs: dict[str, Any] = dict(hyperparams.pop("env_kwargs", None) or {})
    args_path = os.path.join(run_params_path, "args.yml")
    if os.path.isfile(args_path):
        with open(args_path) as file:
            loaded_args = yaml.load(file, Loader=yaml.UnsafeLoader)
        if loaded_args.get("env_kwargs") is not None:
            env_kwargs = loaded_args["env_kwargs"]
    if cli_kwargs is not None:
        env_kwargs.update(cli_kwargs)
    return env_kwargs


def _frozen_vec_normalize(env: VecEnv) -> None:
    """Make sure loaded ``VecNormalize`` statistics are not updated and rewards are left raw."""
    current: Any = env
    while current is not None:
        if isinstance(current, VecNormalize):
            current.training = False
            current.norm_reward = False
        current = getattr(current, "venv", None)


def record_expert(argv: list[str] | None = None) -> ExpertData:
    """Run ``record-expert`` with command-line arguments ``argv`` (default: ``sys.argv[1:]``).

    :param argv: the arguments (see :func:`build_parser`)
    :return: the recorded data, also written to ``--output``
    """
    register()
    from rl_zoo3.exp_manager import ExperimentManager
    from rl_zoo3.utils import ALGOS, create_test_env, get_model_path, get_saved_hyperparams

    args = build_parser().parse_args(argv)
    for env_module in args.gym_packages:
        importlib.import_module(env_module)
    if not args.output.endswith(".npz"):
        raise SystemExit(f"record-expert: --output must end in .npz, got {args.output!r}")
    if args.num_threads > 0:
        th.set_num_threads(args.num_threads)

    env_name: EnvironmentName = args.env
    _, model_path, log_path = get_model_path(
        args.exp_id, args.folder, args.algo, env_name, args.load_best, args.load_checkpoint, args.load_last_checkpoint
    )
    print(f"Loading {model_path}")
    set_random_seed(args.seed)

    params_path = os.path.join(log_path, env_name)
    hyperparams, maybe_stats_path = get_saved_hyperparams(params_path, norm_reward=False, test_mode=True)
    env_kwargs = _env_kwargs(hyperparams, params_path, args.env_kwargs)
    env = create_test_env(
        env_name.gym_id,
        n_envs=args.n_envs,
        stats_path=maybe_stats_path,
        seed=args.seed,
        log_dir=None,
        should_render=False,
        hyperparams=hyperparams,
        env_kwargs=env_kwargs,
        vec_env_cls=ExperimentManager.default_vec_env_cls,
    )
    _frozen_vec_normalize(env)
    # RL Zoo's training envs are channel-first (ExperimentManager.create_envs); create_test_env's are not.
    space = env.observation_space
    if isinstance(space, spaces.Box) and is_image_space(space) and not is_image_space_channels_first(space):
        env = VecTransposeImage(env)

    algo_class = ALGOS[args.algo]
    kwargs: dict[str, Any] = {"seed": args.seed}
    if issubclass(algo_class, OffPolicyAlgorithm):
        # No replay memory is needed to act (RL Zoo's enjoy does this for a hard-coded list of algorithms).
        kwargs["buffer_size"] = 1
        if "optimize_memory_usage" in hyperparams:
            kwargs["optimize_memory_usage"] = False
    custom_objects = {"learning_rate": 0.0, "lr_schedule": lambda _: 0.0, "clip_range": lambda _: 0.0}
    is_atari = ExperimentManager.is_atari(env_name.gym_id)
    is_minigrid = ExperimentManager.is_minigrid(env_name.gym_id)
    # Deterministic by default except for Atari and MiniGrid, as in RL Zoo's enjoy.
    deterministic = not (args.stochastic or ((is_atari or is_minigrid) and not args.deterministic))
    try:
        model = algo_class.load(model_path, env=env, custom_objects=custom_objects, device=args.device, **kwargs)
        data = ExpertData.collect(
            model,
            env,
            args.n_episodes,
            deterministic=deterministic,
            seed=args.seed,
            progress_bar=True,
            min_return=args.min_return,
            max_episodes=args.max_episodes,
        )
    finally:
        env.close()
    metadata = {**data.metadata, "zoo_algo": args.algo, "model_path": str(model_path), "seed": str(args.seed)}
    data = dataclasses.replace(data, metadata=metadata)
    data.save(args.output)

    returns = np.asarray(data.episode_returns)
    n_truncated = int(np.count_nonzero(data.truncated))
    print(
        f"{data.n_trajectories} episodes ({len(data)} transitions, {n_truncated} truncated by the time limit): "
        f"mean return {returns.mean():.2f} +/- {returns.std():.2f}"
    )
    print(f"Wrote {args.output}")
    return data


__all__ = ["build_parser", "record_expert"]
