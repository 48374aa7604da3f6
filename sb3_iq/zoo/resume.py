"""``train --algo iq --save-freq N`` writes resumable checkpoints, and ``train --algo iq -i CHECKPOINT`` resumes them.

RL Zoo's own ``--save-freq`` saves model zips only (SB3's ``CheckpointCallback``), and its ``-i`` starts a new run from
a model: counters, schedules, random generators and the replay buffer start over. For ``--algo iq`` the launcher
changes three methods of RL Zoo's ``ExperimentManager`` (other algorithms are left as they are):

- ``create_callbacks``: the ``CheckpointCallback`` becomes :class:`sb3_iq.common.checkpoint.ResumableCheckpointCallback`
  (same folder, same ``rl_model_<N>_steps.zip`` names, plus the replay buffer and state files beside them);
- ``_load_pretrained_agent``: ``-i`` on such a checkpoint loads it with :func:`sb3_iq.common.checkpoint.load_checkpoint`
  (model, optimisers, replay buffer, ``VecNormalize`` statistics, counters, random generators, demos, and the seed
  that chose them, whatever ``--seed`` the new command has);
- ``learn``: a resumed run trains the steps left to ``-n`` / ``n_timesteps``, counting on from the checkpoint.

Offline runs then end exactly where an uninterrupted run ends. Online runs go on in a new episode of RL Zoo's new env
(its ``Monitor`` files do not pickle), so they are not bit-identical.

``train --resumable-checkpoints`` installs the same for another off-policy algorithm (``--algo sac``, an expert's long
run), keeping every checkpoint's model zip as RL Zoo's own checkpoints are kept (the replay buffers and state files of
the newest two only).
"""

from __future__ import annotations

import contextlib
import functools
from typing import Any

#: Set on a model that ``_load_pretrained_agent`` resumed from a checkpoint.
RESUMED = "_sb3_iq_resumed_from_checkpoint"

#: The algorithms whose runs checkpoint resumably -> whether every checkpoint's model zip is kept.
RESUMABLE: dict[str, bool] = {}


def _is_checkpoint(path: str) -> bool:
    """Whether ``path`` is the model zip of a resumable checkpoint (with its state file beside it)."""
    from sb3_iq.common.checkpoint import checkpoint_files

    try:
        return checkpoint_files(path)["state"].is_file()
    except ValueError:  # not named <prefix>_<N>_steps.zip
        return False


def install(algo_name: str, keep_models: bool = False) -> None:
    """Patch RL Zoo's ``ExperimentManager`` so that ``algo_name``'s runs checkpoint and resume whole (idempotent).

    :param algo_name: a key of RL Zoo's ``ALGOS`` (an off-policy algorithm: the checkpoints hold its replay buffer)
    :param keep_models: keep the model zip of every checkpoint (RL Zoo's own behaviour), not only the newest two
    """
    from rl_zoo3.exp_manager import ExperimentManager
    from stable_baselines3.common.callbacks import CheckpointCallback

    from sb3_iq.common.checkpoint import ResumableCheckpointCallback, load_checkpoint

    RESUMABLE[algo_name] = keep_models
    if getattr(ExperimentManager, "_sb3_iq_resume_installed", False):
        return
    create_callbacks = ExperimentManager.create_callbacks
    load_pretrained_agent = ExperimentManager._load_pretrained_agent
    learn = ExperimentManager.learn

    @functools.wraps(create_callbacks)
    def create_callbacks_resumable(self: Any) -> None:
        # RL Zoo overwrites self.save_freq with --save-freq // n_envs (for SB3's per-call count, rounded down);
        # these checkpoints count steps (num_timesteps), so they take --save-freq as it was given.
        save_freq = self.save_freq
        create_callbacks(self)
        if self.algo not in RESUMABLE:
            return
        for i, callback in enumerate(self.callbacks):
            if type(callback) is CheckpointCallback:
                self.callbacks[i] = ResumableCheckpointCallback(
                    save_freq,
                    callback.save_path,
                    callback.name_prefix,
                    verbose=callback.verbose,
                    keep_models=RESUMABLE[self.algo],
                )

    @functools.wraps(load_pretrained_agent)
    def load_pretrained_agent_resumable(self: Any, hyperparams: dict[str, Any], env: Any) -> Any:
        if self.algo not in RESUMABLE or not _is_checkpoint(self.trained_agent):
            return load_pretrained_agent(self, hyperparams, env)  # a plain model zip: RL Zoo's -i, as it is
        from rl_zoo3.utils import ALGOS

        print(f"Resuming from the checkpoint {self.trained_agent}")
        kwargs = {key: value for key, value in hyperparams.items() if key not in ("policy", "policy_kwargs")}
        # No seed=: the checkpoint's seed is kept. It chose the run's demos (trajectories, jitter), which loading
        # chooses again from it, and RL Zoo's default --seed -1 draws a new one on every command.
        model = load_checkpoint(
            self.trained_agent,
            algo_class=ALGOS[self.algo],
            env=env,
            tensorboard_log=self.tensorboard_log,
            verbose=self.verbose,
            device=self.device,
            **kwargs,
        )
        setattr(model, RESUMED, True)
        return model

    @functools.wraps(learn)
    def learn_resumable(self: Any, model: Any) -> None:
        if not getattr(model, RESUMED, False):
            return learn(self, model)
        # RL Zoo's learn(), but going on from the checkpoint's counters to -n / n_timesteps
        kwargs: dict[str, Any] = {}
        if self.log_interval > -1:
            kwargs["log_interval"] = self.log_interval
        elif self.log_interval < -1:
            kwargs["log_interval"] = None
        if len(self.callbacks) > 0:
            kwargs["callback"] = self.callbacks
        try:
            model.learn(max(0, self.n_timesteps - model.num_timesteps), reset_num_timesteps=False, **kwargs)
        except KeyboardInterrupt:
            pass  # as RL Zoo: the model is saved when training is interrupted
        finally:
            if len(self.callbacks) > 0:
                self.callbacks[0].on_training_end()
            with contextlib.suppress(EOFError):
                model.env.close()

    ExperimentManager.create_callbacks = create_callbacks_resumable  # type: ignore[method-assign]
    ExperimentManager._load_pretrained_agent = load_pretrained_agent_resumable  # type: ignore[method-assign]
    ExperimentManager.learn = learn_resumable  # type: ignore[method-assign]
    ExperimentManager._sb3_iq_resume_installed = True  # type: ignore[attr-defined]


__all__ = ["install"]
