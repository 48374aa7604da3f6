"""Choosing a checkpoint without an env: the likelihood of held-out demo actions under the policy.

Offline there is no env to evaluate checkpoints in, and the final policy of a run need not be its best one. The mean
log-likelihood ``log pi(a_E | s_E)`` of expert transitions kept out of training is a signal that needs none:
:class:`DemoLikelihoodCallback` computes it every ``eval_freq`` steps and keeps the parameters where it was highest.
It is a proxy (a policy that matches the held-out actions well can still fail where the demos never went), so report
the selected policy beside the final one, not instead of it.
"""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.callbacks import BaseCallback

from sb3_iq.data import ExpertData

#: Expert Box actions are squashed into (-1, 1) by SAC's actor: log-likelihoods are taken this far inside the bounds.
_ACTION_MARGIN = 1e-4


def demo_log_likelihood(model: Any, data: ExpertData) -> dict[str, float]:
    """The acting policy's mean log-likelihood of the demo actions in ``data`` (and, for discrete actions, how often
    its greedy action is the expert's).

    :param model: an :class:`~sb3_iq.IQLearn` (either variant) or :class:`~sb3_iq.SQIL` model
    :param data: demo transitions (observations raw, actions in the env's action space)
    :return: ``log_likelihood`` (mean over transitions) and, for ``Discrete`` actions, ``accuracy``
    """
    policy = model.policy
    policy.set_training_mode(False)
    norm = model.get_vec_normalize_env()
    obs = norm.normalize_obs(data.obs) if norm is not None else data.obs
    obs_t, _ = policy.obs_to_tensor(obs)
    with th.no_grad():
        if isinstance(model.action_space, spaces.Discrete):
            q = policy.q_values(obs_t, average=True)
            log_pi = th.log_softmax(q / policy.temperature, dim=1)
            actions = th.as_tensor(np.asarray(data.acts), device=q.device).long().reshape(-1, 1)
            return dict(
                log_likelihood=float(log_pi.gather(1, actions).mean()),
                accuracy=float((q.argmax(dim=1, keepdim=True) == actions).float().mean()),
            )
        actor = policy.actor_average if getattr(policy, "actor_average", None) is not None else policy.actor
        scaled = policy.scale_action(np.asarray(data.acts, dtype=np.float32).reshape(len(data), -1))
        actions = th.as_tensor(np.clip(scaled, -1 + _ACTION_MARGIN, 1 - _ACTION_MARGIN), device=policy.device)
        mean, log_std, kwargs = actor.get_action_dist_params(obs_t)
        distribution = actor.action_dist.proba_distribution(mean, log_std, **kwargs)
        return dict(log_likelihood=float(distribution.log_prob(actions).mean()))


class DemoLikelihoodCallback(BaseCallback):
    """Every ``eval_freq`` steps, the likelihood of held-out demo actions; keeps the parameters where it was best.

    :param holdout: demo transitions not used for training (for example ``ExpertData.split``'s second part)
    :param eval_freq: steps between evaluations (gradient steps offline)
    :param best_model_save_path: also save the best model there (``best_model.zip``), or None
    :param verbose: 1 prints each evaluation
    """

    def __init__(
        self, holdout: ExpertData, eval_freq: int, best_model_save_path: str | Path | None = None, verbose: int = 0
    ) -> None:
        super().__init__(verbose)
        if eval_freq < 1:
            raise ValueError(f"eval_freq must be >= 1, got {eval_freq}")
        self.holdout = holdout
        self.eval_freq = eval_freq
        self.best_model_save_path = None if best_model_save_path is None else Path(best_model_save_path)
        #: ``(step, log_likelihood)`` of every evaluation
        self.history: list[tuple[int, float]] = []
        self.best_log_likelihood = -np.inf
        self.best_step: int | None = None
        self._best_state: dict[str, th.Tensor] | None = None

    def _on_step(self) -> bool:
        if self.n_calls % self.eval_freq == 0:
            self.evaluate()
        return True

    def _on_training_end(self) -> None:
        if not self.history or self.history[-1][0] != self.num_timesteps:
            self.evaluate()  # the final policy is a candidate too

    def evaluate(self) -> float:
        """Evaluate now, and keep the parameters if they are the best so far."""
        value = demo_log_likelihood(self.model, self.holdout)["log_likelihood"]
        self.history.append((self.num_timesteps, value))
        self.logger.record("selection/demo_log_likelihood", value)
        if value > self.best_log_likelihood:
            self.best_log_likelihood, self.best_step = value, self.num_timesteps
            self._best_state = copy.deepcopy(self.model.policy.state_dict())
            if self.best_model_save_path is not None:
                self.model.save(self.best_model_save_path / "best_model")
        if self.verbose >= 1:
            print(f"step {self.num_timesteps}: held-out demo log-likelihood {value:.4f} (best {self.best_log_likelihood:.4f})")
        return value

    def load_best(self, model: Any | None = None) -> None:
        """Put the best parameters into ``model`` (default: the trained one)."""
        if self._best_state is None:
            raise ValueError("no evaluation yet: nothing to load")
        (model or self.model).policy.load_state_dict(self._best_state)


__all__ = ["DemoLikelihoodCallback", "demo_log_likelihood"]
