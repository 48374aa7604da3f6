"""IQ-Learn for continuous actions: SAC-style actor-critic on SB3's SAC policy (Section 4.2 of the paper)."""

from __future__ import annotations

import math
from typing import Any, ClassVar

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.policies import BasePolicy, ContinuousCritic
from stable_baselines3.common.type_aliases import PyTorchObs
from stable_baselines3.common.utils import get_parameters_by_name, polyak_update, update_learning_rate
from stable_baselines3.sac.policies import Actor

from sb3_iq.iq import losses
from sb3_iq.iq.base import IQLearn, batch_size_of, cat_obs, head_obs
from sb3_iq.iq.policies import SAC_POLICY_ALIASES, IQSACPolicy, terminal_value_of


class IQLearnSAC(IQLearn):
    """IQ-Learn for continuous actions: SAC's actor and critic(s), ``V(s) = Q(s, a) - alpha log pi(a|s)``, a ~ pi.

    The actor takes the SAC step towards ``exp(Q/alpha)`` (Lemma A.4). See :class:`~sb3_iq.iq.base.IQLearn` for the
    parameters; ``IQLearn(...)`` returns this class for ``Box`` action spaces.
    """

    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = SAC_POLICY_ALIASES  # type: ignore[assignment]
    policy: IQSACPolicy
    actor: Actor
    critic: ContinuousCritic
    critic_target: ContinuousCritic
    variant_defaults: ClassVar[dict[str, Any]] = dict(
        action_space_class=spaces.Box,
        learning_rate=3e-4,
        # The authors' 3e-5 is for "complex environments" (Appendix D.1.2: 3e-4 can be better on simpler ones);
        # with 3e-5 Pendulum was still at a random policy's return after 20k steps. hyperparams/iq.yml uses
        # 3e-5 for MuJoCo.
        actor_learning_rate=3e-4,
        batch_size=256,
        tau=0.005,
        target_update_interval=1,
        use_target_network=True,
        # Online, the learned absorbing value (LS-IQ), as for soft-Q: with V = 0 after a termination and the chi^2
        # reward negative away from the expert's states, falling ends the negative rewards early. On
        # InvertedPendulum-v5 from one demo (30k steps, seeds 0-2) V = 0 gave 960.3, 1000.0, 923.2 and evaluations
        # that fell back from 1000 to as low as 29; the learned value 1000.0 on each seed and held it once reached
        # (docs/benchmarks.md). Without terminations (Pendulum) the two are the same run.
        online=dict(terminal_value="learned"),
    )

    def _variant_policy_kwargs(self) -> dict[str, Any]:
        # The authors use a single critic (Appendix D); SB3's SAC default is two.
        kwargs: dict[str, Any] = {}
        if "n_critics" not in self.policy_kwargs:
            kwargs["n_critics"] = 1
        return kwargs

    def _auto_target_entropy(self) -> float:
        return float(-np.prod(self.action_space.shape))  # type: ignore[arg-type]

    def _create_aliases(self) -> None:
        self.actor = self.policy.actor
        self.critic = self.policy.critic
        self.critic_target = self.policy.critic_target
        self.batch_norm_stats = get_parameters_by_name(self.critic, ["running_"])
        self.batch_norm_stats_target = get_parameters_by_name(self.critic_target, ["running_"])
        self.q_bound = math.inf
        if self.divergence == "tv":
            self.q_bound = losses.tv_q_bound(self.gamma, self._max_entropy(), float(self._current_temperature()))

    def _critic_q(self, obs: PyTorchObs, actions: th.Tensor, target: bool = False) -> th.Tensor:
        """All critics' Q(s, a), squashed when a TV bound is set: (n_critics, batch)."""
        q = th.cat((self.critic_target if target else self.critic)(obs, actions), dim=1).T
        return losses.bound_q(q, self.q_bound)

    def train(self, gradient_steps: int, batch_size: int = 256) -> None:
        self.policy.set_training_mode(True)
        optimizers: list[th.optim.Optimizer] = [self.critic.optimizer, *self._inverse_dynamics_optimizers()]
        if self.ent_coef_optimizer is not None:
            optimizers.append(self.ent_coef_optimizer)
        self._update_learning_rate(optimizers)
        if self.actor_lr_schedule is not None:
            lr = self.actor_lr_schedule(self._current_progress_remaining)
            update_learning_rate(self.actor.optimizer, lr)
            self.logger.record("train/actor_learning_rate", lr)
        critic_params = [p for group in self.critic.optimizer.param_groups for p in group["params"]]
        actor_params = [p for group in self.actor.optimizer.param_groups for p in group["params"]]
        for gradient_step in range(gradient_steps):
            batch, labelling_terms = self._label_expert_actions(self._sample_batch(batch_size))
            temperature = self._current_temperature()
            n_rows = batch.actions.shape[0]
            # The actor is sampled once per state and its actions reused: with gradient at s (V(s) and the actor
            # loss), without at s' and s0, whose actions only enter the critic's loss as data.
            pi_s, log_prob_s = self.actor.action_log_prob(batch.observations)  # (2B, act_dim), (2B,)
            other_obs = batch.next_observations
            if self.value_term == "v0":
                initial_obs = self._initial_observations()
                other_obs = cat_obs(other_obs, initial_obs)
            with th.no_grad():
                other_actions, other_log_prob = self.actor.action_log_prob(other_obs)
            pi_next, log_prob_next = other_actions[:n_rows], other_log_prob[:n_rows]
            # Q(s, a~pi), shared by V(s) in the critic's loss and by the actor's loss: (n_critics, 2B)
            q_pi = self._critic_q(batch.observations, pi_s)
            # One critic forward over the rest: [(s, a); (s', a'~pi) without a target network; (s0, a0~pi) for "v0"]
            data_obs, data_actions = batch.observations, [batch.actions]
            if not self.use_target_network:
                data_obs = cat_obs(data_obs, batch.next_observations)
                data_actions.append(pi_next)
            if self.value_term == "v0":
                data_obs = cat_obs(data_obs, initial_obs)
                data_actions.append(other_actions[n_rows:])
            q_data = self._critic_q(data_obs, th.cat(data_actions, dim=0))  # (n_critics, rows)
            q_sa = q_data[:, :n_rows]
            if self._expert_term_over_policy():
                # Eq. 16: the expert's states with the policy's actions, Q(s, a ~ pi); the critic's loss sees them as data
                n = batch.n_expert
                q_sa = th.cat([q_pi[:, :n], q_sa[:, n:]], dim=1)
            # V(s) = Q(s, a~pi) - alpha log pi(a|s); the critic's loss sees the actor's output as data.
            values = losses.soft_value_continuous(q_pi, log_prob_s.detach(), temperature)  # (n_critics, 2B)
            if self.use_target_network:
                with th.no_grad():
                    q_next = self._critic_q(batch.next_observations, pi_next, target=True).min(dim=0).values
                    next_values = losses.soft_value_continuous(q_next, log_prob_next, temperature).expand_as(values)
            else:
                q_next = q_data[:, n_rows : 2 * n_rows]
                next_values = losses.soft_value_continuous(q_next, log_prob_next, temperature)
            initial_values = None
            if self.value_term == "v0":
                n_init = batch_size_of(initial_obs)
                initial_values = losses.soft_value_continuous(
                    q_data[:, -n_init:], other_log_prob[n_rows:], temperature
                )  # (n_critics, n_init)
            # One IQ objective per critic, summed (each critic is its own Q-function).
            learned_terminal = self.terminal_value == "learned"
            terminal_target = None
            if learned_terminal and self.use_target_network:
                # the min over the targets, as for V(s')
                terminal_target = terminal_value_of(self.critic_target, self.gamma).detach().min()
            per_critic = [
                self._critic_objective(
                    q_sa[i],
                    values[i],
                    next_values[i],
                    batch,
                    None if initial_values is None else initial_values[i],
                    terminal_value_of(self.critic, self.gamma)[i] if learned_terminal else None,
                    terminal_target,
                )
                for i in range(q_data.shape[0])
            ]
            terms = {name: th.stack([t[name] for t in per_critic]).mean() for name in per_critic[0]}
            critic_loss = th.stack([t["loss"] for t in per_critic]).sum()
            assert isinstance(critic_loss, th.Tensor)
            if self._gradient_penalty_form() != "none":
                # Each critic is its own Q-function and is penalised on its own (for W1: 1-Lipschitz on its own): one
                # penalty per critic, summed like their objectives (a penalty on Q1 + Q2 would constrain only the sum).
                penalties = self._gradient_penalty(batch, self._critic_q)  # (n_critics,)
                terms["gp_loss"] = penalties.mean()
                critic_loss = critic_loss + penalties.sum()
            terms["loss"] = critic_loss
            # SAC actor step (Lemma A.4) on expert and agent states (Appendix D.1.2), min over critics.
            q_pi_min = q_pi.min(dim=0).values  # (2B,)
            bc_weight = getattr(self, "actor_bc_weight", 0.0)  # absent from models saved before it
            if bc_weight > 0:
                # and the demos' actions cloned in the demo states (TD3+BC's form): (n_expert, act_dim)
                n = batch.n_expert
                mean_actions = self.actor(head_obs(batch.observations, n), deterministic=True)
                terms["actor_bc_loss"] = losses.cloning_error(mean_actions, batch.actions[:n])
                actor_loss = losses.cloning_regularised_actor_loss(
                    temperature, log_prob_s, q_pi_min, terms["actor_bc_loss"], bc_weight
                )
            else:
                actor_loss = (temperature * log_prob_s - q_pi_min).mean()
            # TD3's delayed policy update: the actor (and a learned temperature) steps on every policy_delay-th update
            # only; the critic on all of them.
            update_actor = (self._n_updates + gradient_step) % getattr(self, "policy_delay", 1) == 0
            if update_actor:
                terms["actor_loss"] = actor_loss
            if update_actor and self.ent_coef_optimizer is not None and self.log_ent_coef is not None:
                terms["ent_coef_loss"] = losses.temperature_loss(self.log_ent_coef, log_prob_s, float(self.target_entropy))
            terms["ent_coef"] = temperature
            terms.update(labelling_terms)
            self._record_terms(terms, gradient_step)

            # One forward, two backward passes restricted to each network's parameters: the critic's loss
            # does not move the actor and the actor's loss does not move the critic.
            # Both gradients before either step: the actor's loss goes through the critic's parameters.
            critic_grads = th.autograd.grad(critic_loss, critic_params, retain_graph=update_actor, allow_unused=True)
            for param, grad in zip(critic_params, critic_grads, strict=True):
                param.grad = grad
            if update_actor:
                actor_grads = th.autograd.grad(actor_loss, actor_params, allow_unused=True)
                for param, grad in zip(actor_params, actor_grads, strict=True):
                    param.grad = grad
            self.critic.optimizer.step()
            if update_actor:
                self.actor.optimizer.step()
            if "ent_coef_loss" in terms:
                assert self.ent_coef_optimizer is not None
                self.ent_coef_optimizer.zero_grad()
                terms["ent_coef_loss"].backward()
                self.ent_coef_optimizer.step()

            if self.use_target_network and (self._n_updates + gradient_step + 1) % self.target_update_interval == 0:
                polyak_update(self.critic.parameters(), self.critic_target.parameters(), self.tau)
                polyak_update(self.batch_norm_stats, self.batch_norm_stats_target, 1.0)
            # the average after every update, as without a delay: it averages over the same span of training
            if self.policy.actor_average is not None:
                assert self.averaged_policy_tau is not None
                polyak_update(self.actor.parameters(), self.policy.actor_average.parameters(), self.averaged_policy_tau)
                polyak_update(
                    get_parameters_by_name(self.actor, ["running_"]),
                    get_parameters_by_name(self.policy.actor_average, ["running_"]),
                    1.0,
                )
        self._end_train(gradient_steps)

    def _max_entropy(self) -> float:
        # The entropy of a policy squashed into [-1, 1]^d is at most d log 2 (the uniform one's).
        return float(np.prod(self.action_space.shape)) * math.log(2.0)  # type: ignore[arg-type]

    def _terminal_value_for_rewards(self) -> th.Tensor | None:
        if self.terminal_value == "learned":
            return terminal_value_of(self.critic, self.gamma).min()
        return super()._terminal_value_for_rewards()

    def _q_and_next_value(
        self, obs: PyTorchObs, actions: th.Tensor | None, next_obs: PyTorchObs, n_action_samples: int = 16
    ) -> tuple[th.Tensor, th.Tensor]:
        temperature = self._current_temperature()
        if actions is None:  # E_{a~pi}[Q(s, a)], averaged over n_action_samples actions
            q_sa = th.stack(
                [self._critic_q(obs, self.actor.action_log_prob(obs)[0]).min(dim=0).values for _ in range(n_action_samples)]
            ).mean(dim=0)
        else:
            q_sa = self._critic_q(obs, actions.float()).min(dim=0).values
        # V(s') = E_{a'~pi}[Q(s', a') - alpha log pi(a'|s')], averaged over n_action_samples actions.
        estimates = []
        for _ in range(n_action_samples):
            next_actions, next_log_prob = self.actor.action_log_prob(next_obs)
            q_next = self._critic_q(next_obs, next_actions).min(dim=0).values
            estimates.append(losses.soft_value_continuous(q_next, next_log_prob, temperature))
        return q_sa, th.stack(estimates).mean(dim=0)

    def _get_torch_save_params(self) -> tuple[list[str], list[str]]:
        state_dicts = ["policy", "actor.optimizer", "critic.optimizer", *self._inverse_dynamics_state_dicts()]
        if self.ent_coef_optimizer is not None:
            state_dicts.append("ent_coef_optimizer")
            return state_dicts, ["log_ent_coef"]
        return state_dicts, ["ent_coef_tensor"]


__all__ = ["IQLearnSAC"]
