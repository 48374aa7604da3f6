"""IQ-Learn's critic objective over one batch, as functions of tensors and the settings that shape it.

The terms themselves (Eq. 9-11, the divergences, the value estimators) are in :mod:`sb3_iq.iq.losses`; this module puts
them together for a batch of expert rows followed by the agent's: how V(s') is taken after a termination
(``terminal_value``), clipped (``target_clip``), which samples the chi^2 regulariser covers and which estimator of the
value term is used. It knows nothing of networks or optimisers, so every branch can be checked by hand
(``tests/iq/test_objective.py``); :class:`~sb3_iq.iq.base.IQLearn` calls it with the Q-values of its networks.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import torch as th

from sb3_iq.iq import losses


@dataclass(frozen=True)
class ObjectiveSettings:
    """What shapes the critic objective; see :class:`~sb3_iq.iq.base.IQLearn` for each option.

    :param online: the batch holds the agent's rows after the expert's
    :param chi2_covers_agent: the chi^2 regulariser is over every row, not the expert's alone
    :param target_clip_bound: ``|V(s')|`` allowed in the bootstrapped targets, None for no clip
    :param soft_absorbing_value: ``alpha H_max / (1 - gamma)``, V after a termination with ``terminal_value="soft"``
    """

    divergence: str
    alpha_chi: float
    gamma: float
    value_term: str
    terminal_value: str
    online: bool
    chi2_covers_agent: bool
    target_clip_bound: float | None = None
    soft_absorbing_value: float = 0.0
    absorbing_chi2_weight: float = 1.0


def _next_values_after_terminations(
    next_values: th.Tensor,
    terminated: th.Tensor,
    is_expert: th.Tensor,
    settings: ObjectiveSettings,
    terminal_value: th.Tensor | None,
    terminal_value_target: th.Tensor | None,
) -> tuple[th.Tensor, th.Tensor]:
    """V(s') with the value of the absorbing state put in after each termination, and the termination flags left
    for :func:`losses.implicit_reward` (all 0 where the absorbing state's value has been put in)."""
    bound = settings.target_clip_bound
    if bound is not None:
        next_values = next_values.clamp(-bound, bound)
    if settings.terminal_value == "soft":
        # The soft value of an absorbing state where every action is alike and the reward 0
        absorbing = next_values.new_tensor(settings.soft_absorbing_value)
        next_values = th.where(terminated.bool(), absorbing.expand_as(next_values), next_values)
        terminated = th.zeros_like(terminated)
    if settings.terminal_value in ("bounds", "failure"):
        # bounds (LS-IQ): the largest value after the expert's terminations, the smallest after the agent's;
        # failure: the smallest after every termination, the expert's falls included
        v_max = losses.reward_bound(settings.divergence, settings.alpha_chi, settings.chi2_covers_agent) / (
            1.0 - settings.gamma
        )
        after_expert = v_max if settings.terminal_value == "bounds" else -v_max
        absorbing = th.where(is_expert, after_expert, -v_max).to(next_values.dtype)  # (2B,)
        next_values = th.where(terminated.bool(), absorbing, next_values)
        terminated = th.zeros_like(terminated)
    if terminal_value is not None:
        bootstrap = terminal_value if terminal_value_target is None else terminal_value_target
        if bound is not None:
            bootstrap = bootstrap.clamp(-bound, bound)
        # After a termination V(s') is the absorbing state's value, not 0
        next_values = th.where(terminated.bool(), bootstrap.reshape(()).expand_as(next_values), next_values)
        terminated = th.zeros_like(terminated)
    return next_values, terminated


def critic_objective(
    q_sa: th.Tensor,
    values: th.Tensor,
    next_values: th.Tensor,
    terminated: th.Tensor,
    n_expert: int,
    settings: ObjectiveSettings,
    initial_values: th.Tensor | None = None,
    terminal_value: th.Tensor | None = None,
    terminal_value_target: th.Tensor | None = None,
    expert_q_variances: th.Tensor | None = None,
) -> dict[str, th.Tensor]:
    """The critic's loss terms (Eq. 9, to minimise) and diagnostics, for one Q-function over one batch.

    :param q_sa: (2B,) Q(s, a), the ``n_expert`` expert rows first (offline: (B,), expert rows alone)
    :param values: (2B,) V(s)
    :param next_values: (2B,) V(s'), bootstrapped (from the target network where there is one)
    :param terminated: (2B,) 1 where s' is terminal
    :param n_expert: how many of the rows are the expert's (the first ones)
    :param initial_values: V(s0) at the demos' initial states, for ``value_term="v0"``
    :param terminal_value: the absorbing state's learned value (with gradient), for ``terminal_value="learned"``
    :param terminal_value_target: the same from the target network, bootstrapped in its place
    :param expert_q_variances: (n_expert,) state-only with the exact expectation over the policy's actions: the expert
        rows' ``q_sa`` is ``E_pi[Q(s, .)]`` and this is ``Var_pi(Q(s, .))``, which the chi^2 regulariser adds to those
        rows' r^2 (chi^2 and TV only: see :func:`sb3_iq.iq.losses.policy_expected_q`)
    :return: ``expert_loss``, ``chi2_loss`` (chi^2 only), ``value_loss`` and their sum ``loss``; detached means of Q,
        the implicit reward and V per source, and ``terminal_value`` where it is learned
    """
    n = n_expert
    is_expert = th.arange(q_sa.shape[0], device=q_sa.device) < n  # (2B,)
    next_values, done = _next_values_after_terminations(
        next_values, terminated, is_expert, settings, terminal_value, terminal_value_target
    )
    # (2B,) implicit rewards r = Q(s,a) - gamma V(s') (Eq. 11) and value differences V(s) - gamma V(s')
    rewards = losses.implicit_reward(q_sa, next_values, done, settings.gamma)
    value_differences = losses.implicit_reward(values, next_values, done, settings.gamma)
    n_rows = rewards.shape[0]
    if terminal_value is not None:
        rewards, value_differences, is_expert = losses.with_absorbing_rows(
            rewards, value_differences, is_expert, terminated, terminal_value, settings.gamma
        )
    # (rows,) weight of the chi^2 regulariser: absorbing_chi2_weight on the absorbing state's own rows (appended last)
    chi2_weights = None
    if float(settings.absorbing_chi2_weight) != 1.0 and rewards.shape[0] > n_rows:
        chi2_weights = th.ones_like(rewards)
        chi2_weights[n_rows:] = float(settings.absorbing_chi2_weight)
    # (rows,) the variance over the policy's actions of each reward given as its mean (the first n rows), else 0
    variances = None
    if expert_q_variances is not None:
        if settings.divergence not in losses.EXACT_EXPECTATION_DIVERGENCES:
            raise ValueError(
                f"the exact expectation over the policy's actions has a closed form for chi2 and tv only, got "
                f"divergence={settings.divergence!r}"
            )
        variances = th.cat([expert_q_variances, expert_q_variances.new_zeros(rewards.shape[0] - n)])
    expert_reward = rewards[is_expert]
    terms: dict[str, th.Tensor] = {}
    # Eq. 9, first term: -E_{rho_E}[phi(r)]; the chi^2 regulariser is logged on its own (chi2_loss).
    terms["expert_loss"] = losses.expert_term(expert_reward, settings.divergence, settings.alpha_chi, chi2_on_expert=False)
    if settings.divergence == "chi2":
        # Online with chi2_on_agent the regulariser is the mean over all 2B rows, expert and agent alike, so each
        # source weighs half as much as the expert rows alone do offline (docs/iq_learn.md).
        if settings.chi2_covers_agent:
            terms["chi2_loss"] = losses.chi2_regularizer(rewards, settings.alpha_chi, chi2_weights, variances)
        else:
            weights = None if chi2_weights is None else chi2_weights[is_expert]
            expert_variances = None if variances is None else variances[is_expert]
            terms["chi2_loss"] = losses.chi2_regularizer(expert_reward, settings.alpha_chi, weights, expert_variances)
    # Eq. 9, second term, estimated as in Sec. 5.1 (Corollary A.2.1)
    if settings.value_term == "v0":
        if initial_values is None:
            raise ValueError("value_term='v0' needs the values of the demos' initial states (initial_values)")
        terms["value_loss"] = losses.initial_value_term(initial_values, settings.gamma)
    elif settings.value_term == "v0_expert":
        # The expert batch's states s stand in for s0 ~ p0 (what the authors' code calls "v0"): a biased
        # estimate of (1 - gamma) E_{p0}[V(s0)], but over B states instead of one per demo.
        terms["value_loss"] = losses.initial_value_term(values[:n], settings.gamma)
    elif settings.value_term == "mixture":
        terms["value_loss"] = value_differences.mean()
    else:
        terms["value_loss"] = value_differences[is_expert].mean()
    terms["loss"] = th.stack(list(terms.values())).sum()
    # Diagnostics (detached): mean Q, implicit reward and V on each source
    terms["q_expert"] = q_sa[:n].detach().mean()
    terms["reward_expert"] = expert_reward.detach().mean()
    terms["value_expert"] = values[:n].detach().mean()
    if settings.online:
        terms["q_agent"] = q_sa[n:].detach().mean()
        terms["reward_agent"] = rewards[~is_expert].detach().mean()
        terms["value_agent"] = values[n:].detach().mean()
    if terminal_value is not None:
        terms["terminal_value"] = terminal_value.detach().reshape(())
    return terms


def interpolated_gradient_penalty(
    expert_inputs: tuple[th.Tensor, th.Tensor],
    other_inputs: tuple[th.Tensor, th.Tensor],
    q_of_inputs: Callable[[th.Tensor, th.Tensor], th.Tensor],
    lambda_gp: float,
    zero_centered: bool,
    interpolate_actions: bool,
    standardized: bool,
) -> th.Tensor:
    """The gradient penalty of Q at random interpolates of expert inputs and other inputs (Appendix B.1 for W1).

    :param expert_inputs: ``(obs (B, *obs_shape), actions (B, act_dim))`` of the expert rows
    :param other_inputs: the other ends, the same shapes: the agent's rows online, the expert's s' offline
    :param q_of_inputs: Q at given (flat) inputs, ``(B,)`` or ``(n_critics, B)``
    :param zero_centered: ``E[||grad Q||^2]`` (else WGAN-GP's ``E[(||grad Q|| - 1)^2]``)
    :param interpolate_actions: interpolate the actions too and penalise Q's gradient in them (Box actions); else
        the expert's actions are used as they are
    :param standardized: the gradient with respect to the inputs divided by their standard deviation over both ends
    :return: ``(n_critics,)`` one penalty per Q-function (``(1,)`` for a single Q-network)
    """
    expert_obs, expert_act = expert_inputs
    other_obs, other_act = other_inputs
    n = expert_obs.shape[0]
    eps = th.rand(n, 1, device=expert_obs.device)
    obs_hat = (eps * expert_obs.flatten(1) + (1 - eps) * other_obs.flatten(1)).view_as(expert_obs).requires_grad_(True)
    inputs = [obs_hat]
    act_hat = expert_act
    if interpolate_actions:
        act_hat = (eps * expert_act + (1 - eps) * other_act).requires_grad_(True)
        inputs.append(act_hat)
    q_hat = q_of_inputs(obs_hat, act_hat).reshape(-1, n)  # (n_critics, B)
    penalty = losses.zero_centered_gradient_penalty if zero_centered else losses.gradient_penalty
    scale = None
    if standardized:
        ends = [th.cat([expert_obs.flatten(1), other_obs.flatten(1)], dim=0)]
        if interpolate_actions:
            ends.append(th.cat([expert_act, other_act], dim=0))
        scale = losses.input_scale(th.cat(ends, dim=1))  # (obs_dim [+ act_dim],)
    penalties = []
    for q_one in q_hat:
        grads = th.autograd.grad(q_one.sum(), inputs, create_graph=True, retain_graph=True)
        # (B, obs_dim [+ act_dim]) gradient of this Q with respect to its inputs
        flat = th.cat([g.flatten(1) for g in grads], dim=1)
        if scale is not None:  # the gradient with respect to the standardized inputs x / sigma
            flat = flat * scale
        penalties.append(penalty(flat, lambda_gp))
    return th.stack(penalties)
