"""SQIL: Soft Q Imitation Learning (Reddy, Dragan and Levine, ICLR 2020), on the same machinery as IQ-Learn."""

from __future__ import annotations

from typing import Any, ClassVar

import torch as th
from gymnasium import spaces
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.type_aliases import GymEnv, Schedule

from sb3_iq.iq.base import IQLearn, _Batch
from sb3_iq.iq.demos import ExpertDataLike
from sb3_iq.iq.sac import IQLearnSAC
from sb3_iq.iq.soft_q import IQLearnSoftQ


class SQIL(IQLearn):
    """
    SQIL: Soft Q Imitation Learning (Reddy et al., 2020, https://arxiv.org/abs/1905.11108).

    Off-policy soft RL with a fixed reward: 1 on every expert transition, 0 on every transition of the agent's own,
    each update sampling ``batch_size`` of each. The critic minimises the soft Bellman error
    ``(Q(s, a) - (r + gamma (1 - terminated) V_target(s')))^2`` against a target network; the policy is
    ``softmax(Q / alpha)`` for ``Discrete`` actions (:class:`SQILSoftQ`, on SB3's DQN Q-network) and SAC's actor for
    ``Box`` actions (:class:`SQILSAC`). It is the baseline the IQ-Learn paper compares with (its Appendix C.3 shows why
    its saddle point moves with the sampling); ``SQIL(...)`` takes the same ``expert_data=`` as
    :class:`~sb3_iq.IQLearn` and returns the variant for the action space. SQIL is online only: offline every
    transition would have reward 1.

    The parameters are :class:`~sb3_iq.IQLearn`'s that apply (see there), with the variant defaults of IQ-Learn
    online: soft-Q critic lr 1e-4, batch 32 per source, hard target copies every 4 updates; SAC-style critic and actor
    lr 3e-4, batch 256 per source, soft target updates with tau 0.005; temperature 0.01.

    ``terminal_value``: ``"zero"`` (the default, SQIL as its paper writes it) ends the sum at a termination. With
    rewards of 1 and 0 every other state's value is at least 0, so where the demos end in a termination (a goal, a
    landing) reaching it is worth less than going on: the survival bias of positive imitation rewards. ``"learned"``
    leads a termination to an absorbing state whose value is learned from the rewards of the terminations themselves
    (1 where the expert's episodes end, 0 where the agent's do), as DAC does (Kostrikov et al., 2019).
    """

    # IQ-Learn would put the policy's own actions in the expert's states; labelled 1, those would reward whatever the
    # policy does there, and nothing would be imitated.
    state_only_refusal: ClassVar[str | None] = (
        "expert_data: SQIL labels the expert's (s, a) pairs with reward 1 and needs the demos' actions ('acts'); these "
        "demos hold states alone. Use IQLearn for state-only imitation"
    )

    def __init__(
        self,
        policy: str | type[Any],
        env: GymEnv | str | None,
        expert_data: ExpertDataLike | None = None,
        learning_rate: float | Schedule | None = None,
        actor_learning_rate: float | Schedule | None = None,
        buffer_size: int = 1_000_000,
        learning_starts: int = 1000,
        batch_size: int | None = None,
        tau: float | None = None,
        gamma: float = 0.99,
        train_freq: int | tuple[int, str] = 1,
        gradient_steps: int = 1,
        action_noise: Any = None,
        replay_buffer_class: type[ReplayBuffer] | None = None,
        replay_buffer_kwargs: dict[str, Any] | None = None,
        optimize_memory_usage: bool = False,
        n_expert_trajectories: int | None = None,
        expert_subsample: int = 1,
        expert_subsample_jitter: bool = False,
        ent_coef: str | float = 0.01,
        target_entropy: str | float = "auto",
        target_update_interval: int | None = None,
        terminal_value: str = "zero",
        observation_space: spaces.Space | None = None,
        action_space: spaces.Space | None = None,
        stats_window_size: int = 100,
        tensorboard_log: str | None = None,
        policy_kwargs: dict[str, Any] | None = None,
        verbose: int = 0,
        seed: int | None = None,
        device: th.device | str = "auto",
        _init_setup_model: bool = True,
        online: bool = True,
    ) -> None:
        if not online:
            raise ValueError("SQIL is online only: offline, every transition is an expert one with reward 1")
        if terminal_value not in ("zero", "learned"):
            raise ValueError(
                f"terminal_value must be 'zero' (SQIL as written) or 'learned' (an absorbing state), got {terminal_value!r}"
            )
        super().__init__(
            policy,
            env,
            expert_data=expert_data,
            online=True,
            learning_rate=learning_rate,
            actor_learning_rate=actor_learning_rate,
            buffer_size=buffer_size,
            learning_starts=learning_starts,
            batch_size=batch_size,
            tau=tau,
            gamma=gamma,
            train_freq=train_freq,
            gradient_steps=gradient_steps,
            action_noise=action_noise,
            replay_buffer_class=replay_buffer_class,
            replay_buffer_kwargs=replay_buffer_kwargs,
            optimize_memory_usage=optimize_memory_usage,
            n_expert_trajectories=n_expert_trajectories,
            expert_subsample=expert_subsample,
            expert_subsample_jitter=expert_subsample_jitter,
            ent_coef=ent_coef,
            target_entropy=target_entropy,
            use_target_network=True,
            target_update_interval=target_update_interval,
            terminal_value=terminal_value,
            observation_space=observation_space,
            action_space=action_space,
            stats_window_size=stats_window_size,
            tensorboard_log=tensorboard_log,
            policy_kwargs=policy_kwargs,
            verbose=verbose,
            seed=seed,
            device=device,
            _init_setup_model=_init_setup_model,
        )

    @classmethod
    def _variant_for(cls, action_space: spaces.Space) -> type[IQLearn]:
        if isinstance(action_space, spaces.Discrete):
            return SQILSoftQ
        if isinstance(action_space, spaces.Box):
            return SQILSAC
        raise ValueError(f"{cls.__name__} supports Discrete and Box action spaces, not {action_space}")

    def _critic_objective(
        self,
        q_sa: th.Tensor,
        values: th.Tensor,
        next_values: th.Tensor,
        batch: _Batch,
        initial_values: th.Tensor | None,
        terminal_value: th.Tensor | None = None,
        terminal_value_target: th.Tensor | None = None,
        expert_q_variances: th.Tensor | None = None,
    ) -> dict[str, th.Tensor]:
        """The soft Bellman error with SQIL's rewards: 1 on the expert rows (first), 0 on the agent's.

        With ``terminal_value="learned"`` a termination leads to an absorbing state of learned value ``V_a`` instead
        of ending the sum, and each terminated row adds the absorbing state's own Bellman error
        ``V_a - (r + gamma V_a)`` with that row's reward (DAC's absorbing transitions, one per termination, labelled by
        the buffer they came from).
        """
        n = batch.n_expert
        rewards = th.zeros_like(q_sa)
        rewards[:n] = 1.0
        # V(s') comes from the target network, without gradient: (2B,)
        if terminal_value is None:
            targets = rewards + self.gamma * (1.0 - batch.terminated) * next_values.detach()
            errors = q_sa - targets
            terms_extra: dict[str, th.Tensor] = {}
        else:
            ends = batch.terminated.bool()
            absorbing_target = (terminal_value if terminal_value_target is None else terminal_value_target).detach()
            absorbing_target = absorbing_target.reshape(())
            targets = rewards + self.gamma * th.where(ends, absorbing_target, next_values.detach())
            absorbing = terminal_value.reshape(()) - (rewards[ends] + self.gamma * absorbing_target)  # (n_terminated,)
            errors = th.cat([q_sa - targets, absorbing])
            terms_extra = {"terminal_value": terminal_value.detach().reshape(())}
        terms: dict[str, th.Tensor] = {"loss": 0.5 * (errors**2).mean(), **terms_extra}
        terms["q_expert"] = q_sa[:n].detach().mean()
        terms["q_agent"] = q_sa[n:].detach().mean()
        terms["target_expert"] = targets[:n].mean()
        terms["target_agent"] = targets[n:].mean()
        return terms


class SQILSoftQ(SQIL, IQLearnSoftQ):
    """SQIL for discrete actions: soft Q-learning, ``pi = softmax(Q / alpha)``. See :class:`SQIL`."""

    # SQIL's reward is fixed (1 or 0): IQ-Learn's bootstrap clip, bounded by the implicit reward, is not its own.
    variant_defaults: ClassVar[dict[str, Any]] = {
        **IQLearnSoftQ.variant_defaults,
        "use_target_network": True,
        "online": {**IQLearnSoftQ.variant_defaults["online"], "target_clip": None},
    }


class SQILSAC(SQIL, IQLearnSAC):
    """SQIL for continuous actions: SAC's critic loss with SQIL's rewards and SAC's actor step. See :class:`SQIL`."""

    variant_defaults: ClassVar[dict[str, Any]] = {**IQLearnSAC.variant_defaults, "use_target_network": True}


__all__ = ["SQIL", "SQILSAC", "SQILSoftQ"]
