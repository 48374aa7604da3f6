"""IQ-Learn for discrete actions: soft-Q learning on SB3's DQN Q-network (Section 4.1 of the paper)."""

from __future__ import annotations

import math
from typing import Any, ClassVar

import torch as th
from gymnasium import spaces
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.type_aliases import PyTorchObs
from stable_baselines3.common.utils import get_parameters_by_name, polyak_update

from sb3_iq.iq import losses
from sb3_iq.iq.base import IQLearn, batch_size_of, cat_obs
from sb3_iq.iq.policies import SOFT_Q_POLICY_ALIASES, SoftQPolicy, terminal_value_of


class IQLearnSoftQ(IQLearn):
    """IQ-Learn for discrete actions: ``V(s) = alpha logsumexp(Q(s,.)/alpha)``, ``pi = softmax(Q/alpha)``.

    See :class:`~sb3_iq.iq.base.IQLearn` for the parameters; ``IQLearn(...)`` returns this class for ``Discrete``
    action spaces.
    """

    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = SOFT_Q_POLICY_ALIASES  # type: ignore[assignment]
    variant_defaults: ClassVar[dict[str, Any]] = dict(
        action_space_class=spaces.Discrete,
        learning_rate=1e-4,
        batch_size=32,
        # Online: hard copies every 4 updates (Appendix D). Offline: a soft target (tau 0.005 every update) where
        # the authors use none. Without one, the gradient of the chi^2 term flows through V(s') and, on a few
        # dozen demo transitions, drags the policy off the expert's actions late in training: offline CartPole
        # from one demo reached 457-500 on 4 seeds of 5 and ended at a random policy's return on all 5 (docs/benchmarks.md).
        # Online, the learned absorbing value (LS-IQ): with V = 0 after a termination and the chi^2 reward negative
        # away from the expert's states, ending an episode is worth more than going on, and on CartPole from one demo
        # (tuning demos, 5e4 steps) one seed of five learned to fall at once (final 21; mean over five 306.0). With the
        # learned value: mean 443.6, worst seed 390.7 (docs/benchmarks.md).
        # Online, LS-IQ's bootstrap clip as well ("auto", chi^2 and TV only): the runs reach the expert and then lose
        # it, and bounding V(s') by what the regularised reward allows kept more of them there (CartPole from one demo,
        # tuning demos of a DQN expert, five seeds: final mean 376.5 against 280.4 unclipped; of a PPO expert 440.9
        # against 443.6; MountainCar-v0 unchanged, the clip never acting there: docs/benchmarks.md).
        online=dict(tau=1.0, target_update_interval=4, use_target_network=True, terminal_value="learned", target_clip="auto"),
        # Offline, weight decay too: once the demo actions are fitted the cross-entropy part of the loss vanishes and
        # the Q-values keep growing (offline LunarLander, one demo, no weight decay: the Q-gap between actions at states
        # off the demos went from 0.9 to 4671 over 1e5 updates and the return from 268 to -583; with 1e-4 the gap
        # stayed below 1.4: benchmarks/q_growth.py).
        offline=dict(tau=0.005, target_update_interval=1, use_target_network=True, weight_decay=1e-4),
    )
    policy: SoftQPolicy

    def _variant_policy_kwargs(self) -> dict[str, Any]:
        temperature = self._initial_temperature()
        assert isinstance(self.action_space, spaces.Discrete)
        q_bound = math.inf
        if self.divergence == "tv":
            q_bound = losses.tv_q_bound(self.gamma, math.log(int(self.action_space.n)), temperature)
        return dict(temperature=temperature, q_bound=q_bound)

    def _auto_target_entropy(self) -> float:
        assert isinstance(self.action_space, spaces.Discrete)
        return 0.5 * math.log(int(self.action_space.n))

    def _create_aliases(self) -> None:
        self.q_net = self.policy.q_net
        self.q_net_target = self.policy.q_net_target
        # Copy running stats of batch norm layers, if any (SB3 GH#996)
        self.batch_norm_stats = get_parameters_by_name(self.q_net, ["running_"])
        self.batch_norm_stats_target = get_parameters_by_name(self.q_net_target, ["running_"])

    def train(self, gradient_steps: int, batch_size: int = 32) -> None:
        self.policy.set_training_mode(True)
        optimizers: list[th.optim.Optimizer] = [self.policy.optimizer, *self._inverse_dynamics_optimizers()]
        if self.ent_coef_optimizer is not None:
            optimizers.append(self.ent_coef_optimizer)
        self._update_learning_rate(optimizers)
        needs_initial = self.value_term == "v0"
        for gradient_step in range(gradient_steps):
            batch, labelling_terms = self._label_expert_actions(self._sample_batch(batch_size))
            temperature = self._current_temperature()
            n_rows = batch_size_of(batch.observations)
            actions = batch.actions.long()  # (2B, 1)
            # One Q-network forward over [s; s'] (4B rows), or over [s] with a target network for s'.
            inputs = batch.observations if self.use_target_network else cat_obs(batch.observations, batch.next_observations)
            if needs_initial:
                initial_obs = self._initial_observations()
                inputs = cat_obs(inputs, initial_obs)
            q_all = self.policy.q_values(inputs)  # (rows, n_actions)
            q_s = q_all[:n_rows]
            values = losses.soft_value_discrete(q_s, temperature)  # (2B,)
            if self.use_target_network:
                with th.no_grad():
                    next_values = losses.soft_value_discrete(
                        self.policy.q_values(batch.next_observations, target=True), temperature
                    )
            else:
                next_values = losses.soft_value_discrete(q_all[n_rows : 2 * n_rows], temperature)
            initial_values = None
            if needs_initial:
                initial_values = losses.soft_value_discrete(q_all[-batch_size_of(initial_obs) :], temperature)
            q_sa = q_s.gather(1, actions).flatten()  # (2B,)
            expert_q_variances = None
            if self._expert_term_over_policy():
                # Eq. 16: E_{a~pi}[phi(Q(s, a) - gamma V(s'))] at the expert's states: one action drawn from pi per
                # state as the SAC-style variant does, or exactly over pi (phi of the policy's mean Q alone would be
                # biased: see policy_action_q; the exact form adds the variance to the chi^2 term)
                n = batch.n_expert
                if getattr(self, "state_only_expert_term", "sample") == "expectation":
                    expert_q, expert_q_variances = losses.policy_expected_q(q_s[:n], temperature)
                else:
                    expert_q = losses.policy_action_q(q_s[:n], temperature)
                q_sa = th.cat([expert_q, q_sa[n:]])
            terminal_value, terminal_value_target = None, None
            if self.terminal_value == "learned":
                terminal_value = terminal_value_of(self.q_net, self.gamma)
                if self.use_target_network:
                    terminal_value_target = terminal_value_of(self.q_net_target, self.gamma).detach()
            terms = self._critic_objective(
                q_sa, values, next_values, batch, initial_values, terminal_value, terminal_value_target, expert_q_variances
            )
            loss = terms["loss"]
            if self._gradient_penalty_form() != "none":
                terms["gp_loss"] = self._gradient_penalty(
                    batch, lambda obs, act: self.policy.q_values(obs).gather(1, act.long()).flatten()
                ).sum()
                loss = loss + terms["gp_loss"]
                terms["loss"] = loss
            if self.ent_coef_optimizer is not None and self.log_ent_coef is not None:
                # Entropy of softmax(Q / alpha) at the batch states; SAC-discrete's temperature step.
                log_pi = th.log_softmax(q_s.detach() / temperature, dim=1)
                entropy = -(log_pi.exp() * log_pi).sum(dim=1)
                terms["ent_coef_loss"] = losses.temperature_loss(self.log_ent_coef, -entropy, float(self.target_entropy))
            terms["ent_coef"] = temperature
            terms.update(labelling_terms)
            self._record_terms(terms, gradient_step)

            self.policy.optimizer.zero_grad()
            loss.backward()
            self.policy.optimizer.step()
            if "ent_coef_loss" in terms:
                assert self.ent_coef_optimizer is not None and self.log_ent_coef is not None
                self.ent_coef_optimizer.zero_grad()
                terms["ent_coef_loss"].backward()
                self.ent_coef_optimizer.step()
                self.policy.temperature.copy_(th.exp(self.log_ent_coef.detach()).squeeze())

            if self.use_target_network and (self._n_updates + gradient_step + 1) % self.target_update_interval == 0:
                polyak_update(self.q_net.parameters(), self.q_net_target.parameters(), self.tau)
                polyak_update(self.batch_norm_stats, self.batch_norm_stats_target, 1.0)
            if self.policy.q_net_average is not None:
                assert self.averaged_policy_tau is not None
                polyak_update(self.q_net.parameters(), self.policy.q_net_average.parameters(), self.averaged_policy_tau)
                polyak_update(self.batch_norm_stats, get_parameters_by_name(self.policy.q_net_average, ["running_"]), 1.0)
        self._end_train(gradient_steps)

    def _max_entropy(self) -> float:
        assert isinstance(self.action_space, spaces.Discrete)
        return math.log(int(self.action_space.n))

    def _terminal_value_for_rewards(self) -> th.Tensor | None:
        if self.terminal_value == "learned":
            return terminal_value_of(self.q_net, self.gamma)
        return super()._terminal_value_for_rewards()

    def _q_and_next_value(
        self, obs: PyTorchObs, actions: th.Tensor | None, next_obs: PyTorchObs
    ) -> tuple[th.Tensor, th.Tensor]:
        temperature = self._current_temperature()
        q = self.policy.q_values(obs)
        if actions is None:
            q_sa = (th.softmax(q / temperature, dim=1) * q).sum(dim=1)
        else:
            q_sa = q.gather(1, actions.long()).flatten()
        next_values = losses.soft_value_discrete(self.policy.q_values(next_obs), temperature)
        return q_sa, next_values

    def _get_torch_save_params(self) -> tuple[list[str], list[str]]:
        state_dicts = ["policy", "policy.optimizer", *self._inverse_dynamics_state_dicts()]
        if self.ent_coef_optimizer is not None:
            state_dicts.append("ent_coef_optimizer")
            return state_dicts, ["log_ent_coef"]
        return state_dicts, ["ent_coef_tensor"]


__all__ = ["IQLearnSoftQ"]
