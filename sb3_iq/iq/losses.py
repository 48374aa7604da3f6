"""The IQ-Learn objective as pure functions.

Equation numbers refer to Garg et al., "IQ-Learn: Inverse soft-Q Learning for Imitation", NeurIPS 2021
(https://arxiv.org/abs/2106.12142) and its appendix. Every function takes tensors and returns tensors;
none of them touches a network, an optimiser or a buffer, so each can be checked against hand-computed
values (``tests/iq/test_losses.py``).

The critic *minimises* the negated objective of Eq. 9::

    L(Q) = -E_{rho_E}[phi(r(s, a, s'))] + value term,     r(s, a, s') = Q(s, a) - gamma * V(s')   (Eq. 11)

where the value term estimates (1 - gamma) E_{p0}[V(s0)] (Corollary A.2.1).
"""

from __future__ import annotations

import math
from typing import Literal

import torch as th

Divergence = Literal["chi2", "tv", "w1", "hellinger", "js", "kl", "reverse_kl", "reverse_kl_original", "reverse_kl_dv"]
ValueTerm = Literal["mixture", "expert", "v0", "v0_expert"]
DIVERGENCES: tuple[str, ...] = (
    "chi2",
    "tv",
    "w1",
    "hellinger",
    "js",
    "kl",
    "reverse_kl",
    "reverse_kl_original",
    "reverse_kl_dv",
)
VALUE_TERMS: tuple[str, ...] = ("mixture", "expert", "v0", "v0_expert")

# Hellinger, Jensen-Shannon and forward KL have a phi that is only finite on part of the real line
# (x > -1, x > -log 2 and x > 0), and reverse KL's slope grows without bound as x falls. A freshly
# initialised Q-network puts implicit rewards on both sides of those limits, so each phi is continued
# below the point where its slope reaches this value by its tangent there. The continuation is concave,
# finite, has a bounded slope and keeps pushing x back into the well-conditioned part, where phi is
# unchanged.
MAX_PHI_SLOPE = 10.0


def soft_value_discrete(q_values: th.Tensor, temperature: th.Tensor | float) -> th.Tensor:
    """Soft state value of a discrete soft-Q policy: ``V(s) = alpha * logsumexp_a(Q(s, a) / alpha)``.

    Section 4 of the paper with the entropy temperature ``alpha`` made explicit (the paper sets it to 1).

    :param q_values: (batch, n_actions)
    :param temperature: entropy temperature alpha > 0 (scalar)
    :return: (batch,)
    """
    return temperature * th.logsumexp(q_values / temperature, dim=1)


def policy_action_q(q_values: th.Tensor, temperature: th.Tensor | float) -> th.Tensor:
    """Q(s, a) at one action per row drawn from the soft-Q policy ``softmax(Q(s, .) / alpha)``, held fixed.

    The expert term of state-only imitation (Eq. 16) is ``E_{a~pi}[phi(Q(s, a) - gamma V(s'))]``; ``phi`` of this
    sample is an unbiased estimate of it for every divergence. ``phi`` of the policy's mean ``E_pi[Q(s, .)]`` is not:
    for chi^2 it drops ``Var_pi(Q(s, .)) / (4 alpha_chi)``, for the other divergences it is off by Jensen's gap.

    :param q_values: (batch, n_actions)
    :param temperature: entropy temperature alpha > 0 (scalar)
    :return: (batch,) with gradient through Q, none through the draw
    """
    with th.no_grad():
        actions = th.distributions.Categorical(logits=q_values / temperature).sample()  # (batch,)
    return q_values.gather(1, actions.unsqueeze(1)).flatten()


#: The divergences whose phi is at most quadratic, so that the expectation of phi over a discrete policy's actions has a
#: closed form in the mean and variance of Q (:func:`policy_expected_q`).
EXACT_EXPECTATION_DIVERGENCES: tuple[str, ...] = ("chi2", "tv")


def policy_expected_q(q_values: th.Tensor, temperature: th.Tensor | float) -> tuple[th.Tensor, th.Tensor]:
    """Mean and variance of Q(s, .) over the soft-Q policy ``softmax(Q(s, .) / alpha)``, the policy held fixed.

    The exact form of the expectation that :func:`policy_action_q` estimates from one draw: ``E_pi[Q(s, .)]`` has the
    draw's expected gradient without its noise. Under chi^2, whose phi is quadratic, the exact state-only expert term
    (Eq. 16) is phi of the mean with the variance added to the regulariser's r^2 (``reward_variances`` of
    :func:`chi2_regularizer`); under TV phi is linear and the mean is all there is. Other divergences have no such
    closed form.

    :param q_values: (batch, n_actions)
    :param temperature: entropy temperature alpha > 0 (scalar)
    :return: ``(mean, variance)``, each (batch,), with gradient through Q, none through the policy's probabilities
    """
    with th.no_grad():
        probabilities = th.softmax(q_values / temperature, dim=1)  # (batch, n_actions)
    mean = (probabilities * q_values).sum(dim=1)
    variance = (probabilities * (q_values - mean.unsqueeze(1)) ** 2).sum(dim=1)
    return mean, variance


def soft_value_continuous(q_values: th.Tensor, log_prob: th.Tensor, temperature: th.Tensor | float) -> th.Tensor:
    """Soft state value of a policy pi, one-sample estimate: ``V(s) = Q(s, a) - alpha log pi(a|s)``, a ~ pi.

    The continuous-action V^pi of Section 4.2 (SAC-style actor-critic).

    :param q_values: (batch,) Q(s, a) at a ~ pi(.|s)
    :param log_prob: (batch,) log pi(a|s) of the same actions
    :param temperature: entropy temperature alpha (scalar)
    :return: (batch,)
    """
    return q_values - temperature * log_prob


def implicit_reward(q_values: th.Tensor, next_values: th.Tensor, terminated: th.Tensor, gamma: float) -> th.Tensor:
    """Implicit reward of a transition (Eq. 11): ``r(s, a, s') = Q(s, a) - gamma * V(s')``.

    ``V(s') = 0`` after a true terminal state only: time-limit truncations are not terminal, so their
    ``terminated`` flag must be 0 (SB3's buffers already give ``dones * (1 - timeouts)``).

    :param q_values: (batch,) Q(s, a)
    :param next_values: (batch,) V(s')
    :param terminated: (batch,) 1.0 where s' is terminal, else 0.0
    :param gamma: discount factor
    :return: (batch,)
    """
    return q_values - gamma * (1.0 - terminated) * next_values


def _tangent_continued(x: th.Tensor, threshold: float, phi_value: float, phi_slope: float, phi: th.Tensor) -> th.Tensor:
    """``phi`` where ``x >= threshold``, its tangent at ``threshold`` below it."""
    tangent = phi_value + phi_slope * (x - threshold)
    return th.where(x >= threshold, phi, tangent)


def phi(x: th.Tensor, divergence: str, alpha_chi: float = 0.5) -> th.Tensor:
    """The concave function phi of a statistical distance (Table 4, Appendix B.1 and C.3), elementwise.

    ``reverse_kl_dv`` is a batch-level form and is handled by :func:`expert_term`, not here.

    :param x: implicit rewards, any shape
    :param divergence: one of ``chi2``, ``tv``, ``w1``, ``hellinger``, ``js``, ``kl``, ``reverse_kl``,
        ``reverse_kl_original``
    :param alpha_chi: the chi^2 scale alpha of Appendix B.1 (``f(x) = alpha (x - 1)^2``)
    :return: phi(x), same shape as ``x``
    """
    if divergence == "chi2":
        # Appendix B.1: phi(x) = x - x^2 / (4 alpha), i.e. reward regulariser psi(r) = r^2 / (4 alpha).
        return x - x**2 / (4.0 * alpha_chi)
    if divergence in ("tv", "w1"):
        # Integral probability metrics (Appendix B, Eq. 18): phi is the identity; the constraint on the
        # reward class is enforced elsewhere (tanh bound on Q for TV, gradient penalty for W1).
        return x
    if divergence == "hellinger":
        # Table 4: phi(x) = x / (1 + x) on x > -1; phi'(x) = 1 / (1 + x)^2.
        threshold = -1.0 + 1.0 / math.sqrt(MAX_PHI_SLOPE)
        safe = th.clamp(x, min=threshold)
        value = threshold / (1.0 + threshold)
        return _tangent_continued(x, threshold, value, MAX_PHI_SLOPE, safe / (1.0 + safe))
    if divergence == "js":
        # Table 4: phi(x) = log(2 - e^{-x}) on x > -log 2; phi'(x) = e^{-x} / (2 - e^{-x}).
        threshold = -math.log(2.0 * MAX_PHI_SLOPE / (1.0 + MAX_PHI_SLOPE))
        safe = th.clamp(x, min=threshold)
        value = math.log(2.0 - math.exp(-threshold))
        return _tangent_continued(x, threshold, value, MAX_PHI_SLOPE, th.log(2.0 - th.exp(-safe)))
    if divergence == "kl":
        # Table 4, forward KL: phi(x) = 1 + log x on x > 0; phi'(x) = 1 / x.
        threshold = 1.0 / MAX_PHI_SLOPE
        safe = th.clamp(x, min=threshold)
        return _tangent_continued(x, threshold, 1.0 + math.log(threshold), MAX_PHI_SLOPE, 1.0 + th.log(safe))
    if divergence == "reverse_kl":
        # Appendix C.3, the unbiased ("KL-fix") form: f(t) = t log t - t + 1 gives f*(u) = e^u - 1 and
        # phi(x) = -f*(-x) = 1 - e^{-x} (the reference writes -e^{-x}: the same up to a constant). It is finite
        # everywhere, but its slope e^{-x} is not bounded (about 5e8 at x = -20, inf in float32 at x = -100): it is
        # continued by its tangent below the point where the slope reaches MAX_PHI_SLOPE, as the three above.
        threshold = -math.log(MAX_PHI_SLOPE)
        safe = th.clamp(x, min=threshold)
        return _tangent_continued(x, threshold, 1.0 - MAX_PHI_SLOPE, MAX_PHI_SLOPE, 1.0 - th.exp(-safe))
    if divergence == "reverse_kl_original":
        # Table 4's reverse KL, f(t) = t log t: f*(u) = e^{u - 1} and phi(x) = -e^{-(x + 1)} (the "original" form that
        # Appendix C.3 finds worse than the unbiased 1 - e^{-x}); continued by its tangent where its slope reaches
        # MAX_PHI_SLOPE.
        threshold = -math.log(MAX_PHI_SLOPE) - 1.0
        safe = th.clamp(x, min=threshold)
        return _tangent_continued(x, threshold, -MAX_PHI_SLOPE, MAX_PHI_SLOPE, -th.exp(-(safe + 1.0)))
    raise ValueError(f"Unknown divergence {divergence!r}: expected one of {DIVERGENCES}")


def expert_term(expert_reward: th.Tensor, divergence: str, alpha_chi: float = 0.5, chi2_on_expert: bool = True) -> th.Tensor:
    """First term of Eq. 9, negated for minimisation: ``-E_{rho_E}[phi(r(s, a, s'))]``.

    For ``chi2`` with ``chi2_on_expert=False`` only the linear part of phi is kept here, because the
    quadratic regulariser psi is then applied by :func:`chi2_regularizer` on expert *and* agent samples
    (Appendix D.1.2 and F.1.1).

    :param expert_reward: (batch,) implicit rewards of expert transitions (Eq. 11)
    :param divergence: statistical distance, see :func:`phi`, or ``reverse_kl_dv``
    :param alpha_chi: chi^2 scale (Appendix B.1)
    :param chi2_on_expert: apply the chi^2 regulariser inside phi (expert samples only)
    :return: scalar loss
    """
    if divergence == "reverse_kl_dv":
        # Appendix C.3, Donsker-Varadhan: KL(rho || rho_E) = sup_g E_rho[g] - log E_{rho_E}[e^g]; with g = -r
        # this is sup_r -E_rho[r] - log E_{rho_E}[e^{-r}], so phi = -log E_{rho_E}[e^{-x}] (increasing in x, as
        # Lemma C.2 needs; the appendix prints it without the minus sign). A batch-level (biased) estimate.
        log_batch = math.log(expert_reward.shape[0])
        return th.logsumexp(-expert_reward, dim=0) - log_batch
    if divergence == "chi2" and not chi2_on_expert:
        return -expert_reward.mean()
    return -phi(expert_reward, divergence, alpha_chi).mean()


def chi2_regularizer(
    implicit_rewards: th.Tensor,
    alpha_chi: float = 0.5,
    weights: th.Tensor | None = None,
    reward_variances: th.Tensor | None = None,
) -> th.Tensor:
    """The chi^2 reward regulariser psi(r) = r^2 / (4 alpha) (Appendix B.1), averaged over the samples given.

    Used with expert and agent implicit rewards together when the regulariser covers both (Appendix D.1.2).

    :param implicit_rewards: (batch,) implicit rewards (Eq. 11)
    :param alpha_chi: chi^2 scale
    :param weights: (batch,) per-sample weights of psi, or None (all 1); the mean is still over the batch, so a weight
        below 1 loosens the regulariser on that sample alone
    :param reward_variances: (batch,) where a sample's reward is its mean over the policy's actions, its variance over
        them (0 elsewhere), so that the sample's psi is the mean of r^2 over the actions: E[r^2] = E[r]^2 + Var[r]
    :return: scalar
    """
    squares = implicit_rewards**2
    if reward_variances is not None:
        squares = squares + reward_variances
    if weights is not None:
        squares = weights * squares
    return squares.mean() / (4.0 * alpha_chi)


def value_difference_term(values: th.Tensor, next_values: th.Tensor, terminated: th.Tensor, gamma: float) -> th.Tensor:
    """Estimate of ``(1 - gamma) E_{p0}[V(s0)]`` from any occupancy (Corollary A.2.1, Sec. 5.1).

    ``E_mu[V(s) - gamma V(s')]``: with mu the expert occupancy this is the offline estimate (Eq. 12),
    with an even expert / agent mixture the online one.

    :param values: (batch,) V(s)
    :param next_values: (batch,) V(s')
    :param terminated: (batch,) 1.0 where s' is terminal
    :param gamma: discount factor
    :return: scalar
    """
    return (values - gamma * (1.0 - terminated) * next_values).mean()


def with_absorbing_rows(
    rewards: th.Tensor,
    value_differences: th.Tensor,
    is_expert: th.Tensor,
    terminated: th.Tensor,
    absorbing_value: th.Tensor,
    gamma: float,
) -> tuple[th.Tensor, th.Tensor, th.Tensor]:
    """Append the absorbing state's own transition after every termination (DAC's absorbing state; LS-IQ, Sec. 4).

    A termination is a move into an absorbing state s_a that every action leaves unchanged. With a learned value V_a of
    that state (the terminal transition's implicit reward is then ``Q(s, a) - gamma V_a``, not ``Q(s, a)``) and
    ``Q(s_a, .) = V_a``, the transition ``(s_a, ., s_a)`` has implicit reward and value difference both equal to
    ``(1 - gamma) V_a``. One such row is added per terminal row, in the terminal row's source, so that a source which
    terminates more often (an agent that falls) weighs V_a more; Eq. 9 then raises V_a when the expert terminates more
    often than the agent (a goal) and lowers it when the agent does (a fall).

    :param rewards: (n,) implicit rewards of the batch's transitions
    :param value_differences: (n,) ``V(s) - gamma V(s')`` of the same transitions
    :param is_expert: (n,) bool, the rows of expert transitions
    :param terminated: (n,) 1.0 where the transition ends in a termination
    :param absorbing_value: scalar (or (1,)) V_a, with gradient
    :param gamma: discount factor
    :return: ``(rewards, value_differences, is_expert)`` with one row more per termination
    """
    ends = terminated.bool()
    k = int(ends.sum())
    if k == 0:
        return rewards, value_differences, is_expert
    own = ((1.0 - gamma) * absorbing_value.reshape(())).expand(k)
    return th.cat([rewards, own]), th.cat([value_differences, own]), th.cat([is_expert, is_expert[ends]])


def initial_value_term(initial_values: th.Tensor, gamma: float) -> th.Tensor:
    """Second term of Eq. 9 over sampled initial states: ``(1 - gamma) E_{p0}[V(s0)]``.

    :param initial_values: (n,) V(s0) at initial states
    :param gamma: discount factor
    :return: scalar
    """
    return (1.0 - gamma) * initial_values.mean()


def gradient_penalty(gradients: th.Tensor, lambda_gp: float = 10.0) -> th.Tensor:
    """WGAN-GP Lipschitz penalty ``lambda * E[(||grad||_2 - 1)^2]`` for the W1 distance (Appendix B.1).

    :param gradients: (batch, n_inputs) gradients of Q at interpolates of expert and agent inputs
    :param lambda_gp: penalty weight (10 as in Gulrajani et al., 2017)
    :return: scalar
    """
    return lambda_gp * ((gradients.norm(2, dim=1) - 1.0) ** 2).mean()


def zero_centered_gradient_penalty(gradients: th.Tensor, lambda_gp: float = 10.0) -> th.Tensor:
    """Zero-centred gradient penalty ``lambda * E[||grad||_2^2]`` (Thanh-Tung et al., ICLR 2019).

    At interpolates of expert and agent inputs it pushes the critic towards a function that changes slowly between the
    two samples, rather than one that singles the demonstrations out with a sharp peak (a critic that overfits a small
    demo set): the generalisation argument of that paper for a GAN's discriminator, here for the Q-function that
    stands for the reward.

    :param gradients: (batch, n_inputs) gradients of Q at interpolates of expert and agent inputs
    :param lambda_gp: penalty weight
    :return: scalar
    """
    return lambda_gp * (gradients**2).sum(dim=1).mean()


def input_scale(samples: th.Tensor) -> th.Tensor:
    """Each input dimension's standard deviation over a batch, without gradient: the factor that turns a gradient with
    respect to the inputs into one with respect to the standardized inputs ``x / sigma`` (``sigma * grad``).

    A dimension that does not vary in the batch gets 0: Q's slope along it is not penalised, as no two samples of the
    batch differ there.

    :param samples: (batch, n_inputs) the samples the inputs are drawn between
    :return: (n_inputs,)
    """
    return samples.detach().std(dim=0, unbiased=False)


#: The forms of the critic's gradient penalty (:func:`gradient_penalty`, :func:`zero_centered_gradient_penalty`).
GRADIENT_PENALTIES: tuple[str, ...] = ("none", "one_centered", "zero_centered")


#: The divergences whose regularised objective bounds the implicit reward (:func:`reward_bound`).
REWARD_BOUNDED_DIVERGENCES = ("chi2", "tv")


def reward_bound(divergence: str, alpha_chi: float, regularised_on_agent: bool) -> float:
    """The largest |implicit reward| the regularised objective leads to, for the bootstrap clip (LS-IQ, Sec. 4).

    At the optimum of chi^2 with the regulariser on expert and agent samples (the mean over both) the implicit reward is
    ``4 alpha_chi (rho_E - rho) / (rho_E + rho)``, within +-4 alpha_chi (LS-IQ's +-1/c with c = 1/(4 alpha_chi) for its
    ``c r^2`` on the mixture); on expert samples only it is ``2 alpha_chi (1 - rho / rho_E)``, at most 2 alpha_chi;
    TV bounds |r| by 1/2 (Appendix B.1).

    :param divergence: ``chi2`` or ``tv`` (the other distances bound no reward)
    :param alpha_chi: the chi^2 scale
    :param regularised_on_agent: whether the chi^2 regulariser covers the agent's samples too
    :return: the bound
    """
    if divergence == "chi2":
        return 4.0 * alpha_chi if regularised_on_agent else 2.0 * alpha_chi
    if divergence == "tv":
        return 0.5
    raise ValueError(f"no reward bound is known for divergence={divergence!r}: give target_clip as a number")


def tv_q_bound(gamma: float, max_entropy: float, temperature: float) -> float:
    """Bound on |Q| that the total-variation reward class |r| <= 1/2 implies (Appendix B.1).

    ``|Q| <= (R_max + alpha * H_max) / (1 - gamma)`` with R_max = 1/2 and H_max the policy's largest
    entropy (log |A| for discrete actions).

    :param gamma: discount factor
    :param max_entropy: largest entropy of the policy class
    :param temperature: entropy temperature alpha
    :return: the bound B (Q is squashed as ``B * tanh(Q / B)``)
    """
    return (0.5 + temperature * max_entropy) / (1.0 - gamma)


def bound_q(q_values: th.Tensor, bound: float) -> th.Tensor:
    """Squash Q into (-bound, bound) with tanh (Appendix B.1); the identity for ``bound = inf``."""
    if math.isinf(bound):
        return q_values
    return bound * th.tanh(q_values / bound)


def cloning_error(actor_actions: th.Tensor, expert_actions: th.Tensor) -> th.Tensor:
    """Behavioural cloning's squared error, ``E[(mu(s_E) - a_E)^2]`` over rows and action dimensions (TD3+BC's).

    :param actor_actions: (n_expert, act_dim) the actor's deterministic actions in the demo states
    :param expert_actions: (n_expert, act_dim) the demos' actions there, in the actor's [-1, 1] scale
    :return: scalar
    """
    return ((actor_actions - expert_actions) ** 2).mean()


def cloning_regularised_actor_loss(
    temperature: th.Tensor | float, log_prob: th.Tensor, q_values: th.Tensor, cloning: th.Tensor, weight: float
) -> th.Tensor:
    """SAC's actor loss with behavioural cloning added, in TD3+BC's form (Fujimoto and Gu, 2021).

    ``E[alpha log pi(a|s) - Q(s, a)] / E|Q(s, a)| + weight * cloning``: the SAC term is measured in units of the
    batch's mean |Q| (held fixed, not differentiated), so that ``weight`` weighs cloning against it whatever the scale
    of the Q-values; TD3+BC's lambda = 2.5 is ``weight`` = 0.4. Adam's step divides out most of a scale that changes
    slowly, so the SAC term moves the actor much as the plain SAC loss does.

    :param temperature: alpha
    :param log_prob: (batch,) log pi(a|s) of the actions a ~ pi, with gradient
    :param q_values: (batch,) Q(s, a) of the same actions (the min over the critics)
    :param cloning: scalar, :func:`cloning_error` of the actor on the batch's demo rows
    :param weight: the cloning weight (>= 0)
    :return: scalar
    """
    scale = q_values.detach().abs().mean().clamp_min(1e-6)
    return (temperature * log_prob - q_values).mean() / scale + weight * cloning


def temperature_loss(log_temperature: th.Tensor, log_prob: th.Tensor, target_entropy: float) -> th.Tensor:
    """SAC's temperature objective (Haarnoja et al. 2018b, Eq. 18), on log alpha as SB3 does.

    :param log_temperature: scalar tensor log alpha with gradient
    :param log_prob: (batch,) log pi(a|s) (or minus the entropy for discrete policies), detached
    :param target_entropy: the entropy to keep
    :return: scalar
    """
    return -(log_temperature * (log_prob + target_entropy).detach()).mean()
