"""Checkpoints a killed run resumes from, exactly: :class:`ResumableCheckpointCallback`, :func:`load_checkpoint`,
:func:`learn_with_checkpoints`.

SB3's ``CheckpointCallback`` saves the model (and optionally the replay buffer and ``VecNormalize``), which is enough to
go on training but not to go on *the same run*: the random generators, the env's state, the demos and the total budget
are lost, and SB3 saves from inside ``on_step``, before the step's transition is stored. A checkpoint here is taken
where the run's state is whole (online: before a rollout, after the previous update; offline: after a gradient step)
and holds, for step N:

- ``<prefix>_<N>_steps.zip``: the model, optimisers and counters (written last: a checkpoint with its zip is complete);
- ``<prefix>_replay_buffer_<N>_steps.pkl``: the agent's replay buffer (online);
- ``<prefix>_state_<N>_steps.pkl``: the random generators (Python, NumPy, torch, the action space), the total budget,
  the demonstrations given to the model, ``VecNormalize``, when its state survives pickling the training env, and
  whatever ``extra_state()`` returns (the state of your own callbacks: an evaluation history, a timer), given back on
  load as ``model.checkpoint_extra_state``.

Every file is written atomically (:func:`sb3_iq.common.files.atomic_write`), so a kill leaves the previous checkpoint
whole. Resuming from one reaches, on CPU with the same seed, the same parameters as the run that was not interrupted,
when the env's state pickles (gymnasium's classic-control envs do; MuJoCo envs pickle without their simulator state
and Box2D envs do not pickle at all). With such an env, pass ``env=`` to :func:`load_checkpoint`: the run goes on from
the checkpoint's model, optimisers, buffer, statistics and counters with a new episode, so it is no longer identical.
The files unpickle Python objects: resume only from checkpoints you trust.
"""

from __future__ import annotations

import pickle
import random
import re
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import cloudpickle
import numpy as np
import torch as th
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from stable_baselines3.common.type_aliases import MaybeCallback
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv, VecEnvWrapper, VecNormalize, unwrap_vec_normalize

from sb3_iq.common.files import atomic_write

#: Version of the state file's layout.
STATE_VERSION = 1
_ZIP = re.compile(r"^(?P<prefix>.+)_(?P<steps>\d+)_steps\.zip$")


def _envs_whose_state_pickles(env: VecEnv) -> bool:
    """Whether pickling ``env`` keeps its whole state: DummyVecEnvs of envs that are neither MuJoCo nor Box2D (with
    VecNormalize, if any, as the outermost wrapper: it is saved apart)."""
    inner: Any = env
    while isinstance(inner, VecEnvWrapper):
        inner = inner.venv
    if not isinstance(inner, DummyVecEnv):
        return False  # subprocess envs hold their state in other processes
    for sub_env in inner.envs:
        module = type(sub_env.unwrapped).__module__
        # MuJoCo envs pickle but come back with a fresh simulator; Box2D bodies do not pickle
        if module.startswith(("gymnasium.envs.mujoco", "gymnasium.envs.box2d")):
            return False
    return True


def _rng_states(model: BaseAlgorithm) -> dict[str, Any]:
    return dict(
        python=random.getstate(),
        numpy=np.random.get_state(),
        torch=th.get_rng_state(),
        action_space=model.action_space.np_random.bit_generator.state,
    )


def _set_rng_states(model: BaseAlgorithm, states: dict[str, Any]) -> None:
    random.setstate(states["python"])
    np.random.set_state(states["numpy"])
    th.set_rng_state(states["torch"])
    model.action_space.np_random.bit_generator.state = states["action_space"]


class ResumableCheckpointCallback(BaseCallback):
    """Save a checkpoint every ``save_freq`` steps that a killed run resumes from exactly (see the module docstring).

    Steps are env steps online and gradient steps offline (``num_timesteps``), whatever the number of envs. A checkpoint
    is not taken when a parameter is NaN or infinite, so the last one on disk stays a good one. Only the newest ``keep``
    checkpoints are kept: replay buffers are large. With ``keep_models``, the older checkpoints' model zips stay (a spread
    of policies over training, to score a learned reward on, say) and only their replay buffers and state files go.

    :param save_freq: steps between checkpoints
    :param save_path: the folder of the checkpoints
    :param name_prefix: file name prefix (RL Zoo's checkpoints are named ``rl_model_<N>_steps.zip`` too)
    :param keep: how many checkpoints to keep (>= 1)
    :param keep_models: keep the model zip of every checkpoint, not only of the newest ``keep``
    :param verbose: 1 prints a line per checkpoint
    :param extra_state: called at each checkpoint; what it returns (anything that pickles) is saved with it and given
        back by :func:`load_checkpoint` as ``model.checkpoint_extra_state``
    """

    def __init__(
        self,
        save_freq: int,
        save_path: str | Path,
        name_prefix: str = "rl_model",
        keep: int = 2,
        verbose: int = 0,
        extra_state: Callable[[], Any] | None = None,
        keep_models: bool = False,
    ):
        super().__init__(verbose)
        if save_freq < 1 or keep < 1:
            raise ValueError(f"save_freq and keep must be >= 1, got {save_freq} and {keep}")
        self.save_freq = save_freq
        self.save_path = Path(save_path)
        self.name_prefix = name_prefix
        self.keep = keep
        self.keep_models = keep_models
        self.extra_state = extra_state
        self._last_saved_at = -1

    def _init_callback(self) -> None:
        self.save_path.mkdir(parents=True, exist_ok=True)
        # A resumed run does not save again the checkpoint it started from. (The callback's own num_timesteps is
        # still 0 here: SB3 sets it from the model only when training starts.)
        self._last_saved_at = self.model.num_timesteps

    def _due(self) -> bool:
        return self.num_timesteps // self.save_freq > self._last_saved_at // self.save_freq

    def _on_rollout_start(self) -> None:
        # Online, this is where everything of the previous steps is stored and updated on: a whole state.
        if self._due():
            self.save_checkpoint()

    def _on_step(self) -> bool:
        # Offline, a step is one gradient step, done when this is called.
        if not getattr(self.model, "online", True) and self._due():
            self.save_checkpoint()
        return True

    def paths(self, steps: int) -> dict[str, Path]:
        """The files of the checkpoint at ``steps``."""
        return checkpoint_files(self.save_path / f"{self.name_prefix}_{steps}_steps.zip")

    def save_checkpoint(self) -> None:
        """Write the checkpoint of the current step (the zip last), then remove the oldest beyond ``keep``."""
        model = self.model
        if not all(th.isfinite(p).all() for p in model.policy.parameters()):
            warnings.warn(f"step {self.num_timesteps}: non-finite parameters: no checkpoint taken, the last one is kept")
            return
        paths = self.paths(self.num_timesteps)
        replay_buffer = getattr(model, "replay_buffer", None)
        if replay_buffer is not None:
            with atomic_write(paths["replay_buffer"]) as file:
                pickle.dump(replay_buffer, file, protocol=pickle.HIGHEST_PROTOCOL)
        env = model.get_env()
        vec_normalize = model.get_vec_normalize_env()
        state: dict[str, Any] = dict(
            version=STATE_VERSION,
            num_timesteps=model.num_timesteps,
            total_timesteps=model._total_timesteps,
            rng=_rng_states(model),
            expert_data=getattr(model, "expert_data", None),
            # VecNormalize pickles its statistics without the env it wraps: the env below it is saved on its own
            vec_normalize=None if vec_normalize is None else cloudpickle.dumps(vec_normalize),
            env=None,
            extra=None if self.extra_state is None else self.extra_state(),
        )
        below = vec_normalize.venv if vec_normalize is not None and env is vec_normalize else env
        if below is not None and unwrap_vec_normalize(below) is None and _envs_whose_state_pickles(below):
            try:
                state["env"] = cloudpickle.dumps(below)
            except Exception:  # an env with an open file (RL Zoo's Monitor, say) or a lock
                state["env"] = None
        with atomic_write(paths["state"]) as file:
            cloudpickle.dump(state, file)
        model.save(paths["model"])
        self._last_saved_at = self.num_timesteps
        if self.verbose >= 1:
            print(f"Checkpoint at step {self.num_timesteps}: {paths['model']}")
        self._remove_old()

    def _remove_old(self) -> None:
        found = sorted(complete_checkpoints(self.save_path, self.name_prefix))
        for steps, _ in found[: max(0, len(found) - self.keep)]:
            for name, path in self.paths(steps).items():
                # without its state file a kept zip is no longer a complete checkpoint: it is never resumed from
                if not (self.keep_models and name == "model"):
                    path.unlink(missing_ok=True)


def checkpoint_files(model_path: str | Path) -> dict[str, Path]:
    """The files of a checkpoint, from its model zip ``<prefix>_<N>_steps.zip``."""
    model_path = Path(model_path)
    match = _ZIP.match(model_path.name)
    if match is None:
        raise ValueError(f"{model_path}: a checkpoint's model file is named <prefix>_<steps>_steps.zip")
    prefix, steps = match["prefix"], match["steps"]
    folder = model_path.parent
    return dict(
        model=model_path,
        replay_buffer=folder / f"{prefix}_replay_buffer_{steps}_steps.pkl",
        state=folder / f"{prefix}_state_{steps}_steps.pkl",
    )


def complete_checkpoints(folder: str | Path, name_prefix: str = "rl_model") -> list[tuple[int, Path]]:
    """``(steps, model zip)`` of the checkpoints in ``folder`` that have their state file, oldest first."""
    found = []
    for path in Path(folder).glob(f"{name_prefix}_*_steps.zip"):
        match = _ZIP.match(path.name)
        if match is not None and match["prefix"] == name_prefix and checkpoint_files(path)["state"].is_file():
            found.append((int(match["steps"]), path))
    return sorted(found)


def latest_checkpoint(folder: str | Path, name_prefix: str = "rl_model") -> Path | None:
    """The model zip of the newest complete checkpoint in ``folder``, or None."""
    found = complete_checkpoints(folder, name_prefix) if Path(folder).is_dir() else []
    return found[-1][1] if found else None


def load_checkpoint(
    path: str | Path,
    algo_class: type[BaseAlgorithm] | None = None,
    env: VecEnv | None = None,
    device: th.device | str = "auto",
    **kwargs: Any,
) -> BaseAlgorithm:
    """Load a checkpoint of :class:`ResumableCheckpointCallback` so that training goes on as if never stopped.

    Then call ``model.learn(model.checkpoint_total_timesteps - model.num_timesteps, reset_num_timesteps=False)``, or use
    :func:`learn_with_checkpoints`, which does both.

    :param path: the checkpoint's model zip, or a folder (its newest complete checkpoint)
    :param algo_class: the algorithm (default: :class:`sb3_iq.IQLearn`, which loads either variant)
    :param env: the env to go on in, needed only when the training env's state could not be saved (MuJoCo, Box2D,
        subprocess envs); the run then starts a new episode. Its ``VecNormalize`` statistics are restored either way.
    :param device: where to load the model
    :param kwargs: passed to the algorithm's ``load`` (the demonstrations saved in the checkpoint are used unless
        ``expert_data=`` is given)
    :return: the model, with its replay buffer, env, random generators, ``checkpoint_total_timesteps`` and
        ``checkpoint_extra_state`` (what the callback's ``extra_state()`` returned, or None)
    """
    path = Path(path)
    if path.is_dir():
        found = latest_checkpoint(path)
        if found is None:
            raise FileNotFoundError(f"{path}: holds no complete checkpoint (<prefix>_<N>_steps.zip with its state file)")
        path = found
    files = checkpoint_files(path)
    for name in ("model", "state"):
        if not files[name].is_file():
            raise FileNotFoundError(f"{path}: the checkpoint has no {name} file {files[name].name}")
    try:
        with open(files["state"], "rb") as file:
            state = pickle.load(file)
    except Exception as err:
        raise ValueError(f"{files['state']}: cannot read the checkpoint's state (truncated or corrupt?): {err!r}") from err
    if not isinstance(state, dict) or state.get("version") != STATE_VERSION:
        raise ValueError(f"{files['state']}: is not a state file of this version of sb3-iq")
    if algo_class is None:
        from sb3_iq.iq import IQLearn

        algo_class = IQLearn
    if state.get("expert_data") is not None:
        kwargs.setdefault("expert_data", state["expert_data"])
    restored_env = None
    if state["env"] is not None and env is None:
        restored_env = pickle.loads(state["env"])
        if state["vec_normalize"] is not None:
            wrapper: VecNormalize = pickle.loads(state["vec_normalize"])
            wrapper.set_venv(restored_env)
            restored_env = wrapper
    model = algo_class.load(path, env=None, device=device, **kwargs)
    if getattr(model, "online", True) and restored_env is None and env is None:
        raise ValueError(
            f"{path}: the training env's state could not be saved (MuJoCo, Box2D or subprocess envs): pass env= to go "
            "on in a new episode"
        )
    if restored_env is not None:
        model.set_env(restored_env, force_reset=False)
    elif env is not None:
        if state["vec_normalize"] is not None:
            saved: VecNormalize = pickle.loads(state["vec_normalize"])
            present = unwrap_vec_normalize(env)
            if present is None:
                saved.set_venv(env)
                env = saved
            else:
                # RL Zoo hands a resumed run a VecNormalize of its own (new, or from the last best evaluation's
                # vecnormalize.pkl): the statistics the run had reached at this checkpoint go into it.
                present.obs_rms, present.ret_rms = saved.obs_rms, saved.ret_rms
        model.set_env(env, force_reset=True)
    if files["replay_buffer"].is_file() and hasattr(model, "load_replay_buffer"):
        model.load_replay_buffer(files["replay_buffer"])
    _set_rng_states(model, state["rng"])  # last: loading reseeds them
    model.checkpoint_total_timesteps = state["total_timesteps"]  # type: ignore[attr-defined]
    model.checkpoint_extra_state = state.get("extra")  # type: ignore[attr-defined]
    return model


def learn_with_checkpoints(
    make_model: Callable[[], BaseAlgorithm],
    total_timesteps: int,
    save_path: str | Path,
    save_freq: int,
    callback: MaybeCallback = None,
    keep: int = 2,
    env: VecEnv | None = None,
    algo_class: type[BaseAlgorithm] | None = None,
    extra_state: Callable[[], Any] | None = None,
    on_resume: Callable[[BaseAlgorithm], None] | None = None,
    keep_models: bool = False,
    **learn_kwargs: Any,
) -> BaseAlgorithm:
    """Train to ``total_timesteps``, checkpointing every ``save_freq`` steps; run it again after a kill and it goes on.

    The first run builds the model with ``make_model()``; a run that finds a checkpoint in ``save_path`` resumes from
    the newest one instead (:func:`load_checkpoint`) and trains only the steps that are left.

    :param make_model: builds the model of a fresh run
    :param total_timesteps: the run's budget (env steps online, gradient steps offline)
    :param save_path: the folder of the checkpoints
    :param save_freq: steps between checkpoints
    :param callback: more callbacks for ``learn``
    :param keep: how many checkpoints to keep
    :param env: passed to :func:`load_checkpoint` (only for envs whose state does not pickle)
    :param algo_class: passed to :func:`load_checkpoint` (default: :class:`sb3_iq.IQLearn`)
    :param extra_state: saved with each checkpoint (see :class:`ResumableCheckpointCallback`)
    :param on_resume: called with the model loaded from a checkpoint, before it trains on (to restore the state of
        your own callbacks from ``model.checkpoint_extra_state``)
    :param keep_models: keep every checkpoint's model zip (see :class:`ResumableCheckpointCallback`)
    :param learn_kwargs: more arguments of ``learn`` (``log_interval``, ``tb_log_name``, ``progress_bar``)
    :return: the trained model
    """
    checkpoints = ResumableCheckpointCallback(
        save_freq, save_path, keep=keep, extra_state=extra_state, keep_models=keep_models
    )
    latest = latest_checkpoint(save_path)
    callbacks: list[BaseCallback] = [checkpoints]
    if callback is not None:
        callbacks.append(callback if isinstance(callback, BaseCallback) else CallbackList(list(callback)))  # type: ignore[arg-type]
    if latest is None:
        model = make_model()
        return model.learn(total_timesteps, callback=callbacks, **learn_kwargs)
    model = load_checkpoint(latest, algo_class=algo_class, env=env)
    if on_resume is not None:
        on_resume(model)
    remaining = total_timesteps - model.num_timesteps
    if remaining <= 0:
        return model
    return model.learn(remaining, callback=callbacks, reset_num_timesteps=False, **learn_kwargs)


__all__ = [
    "ResumableCheckpointCallback",
    "checkpoint_files",
    "complete_checkpoints",
    "latest_checkpoint",
    "learn_with_checkpoints",
    "load_checkpoint",
]
