"""The IQ-Learn objective's pure functions against values computed by hand."""

import math

import numpy as np
import pytest
import torch as th

from sb3_iq.iq import losses


def t(*values: float) -> th.Tensor:
    return th.tensor(values, dtype=th.float64)


def test_soft_value_discrete_is_temperature_scaled_logsumexp():
    q = th.tensor([[1.0, 2.0], [0.0, 0.0]], dtype=th.float64)
    # alpha = 0.5: 0.5 * log(e^2 + e^4); 0.5 * log 2
    expected = t(0.5 * math.log(math.exp(2) + math.exp(4)), 0.5 * math.log(2))
    assert th.allclose(losses.soft_value_discrete(q, 0.5), expected)
    # alpha -> 0 recovers max_a Q
    assert th.allclose(losses.soft_value_discrete(q, 1e-4), t(2.0, 0.0), atol=1e-3)


def test_soft_value_continuous():
    assert th.allclose(losses.soft_value_continuous(t(1.0, 2.0), t(-1.0, 0.5), 0.1), t(1.1, 1.95))


def test_implicit_reward_masks_only_terminal_next_states():
    # r = Q - gamma (1 - d) V'
    r = losses.implicit_reward(t(1.0, 1.0), t(2.0, 2.0), t(0.0, 1.0), gamma=0.9)
    assert th.allclose(r, t(1.0 - 1.8, 1.0))


@pytest.mark.parametrize(
    "divergence, x, expected",
    [
        ("chi2", 1.0, 1.0 - 1.0 / 2.0),  # x - x^2 / (4 * 0.5)
        ("chi2", -2.0, -2.0 - 4.0 / 2.0),
        ("tv", 0.3, 0.3),
        ("w1", -0.7, -0.7),
        ("hellinger", 1.0, 0.5),  # x / (1 + x)
        ("js", 0.0, 0.0),  # log(2 - 1)
        ("js", 1.0, math.log(2 - math.exp(-1.0))),
        ("kl", 1.0, 1.0),  # 1 + log 1
        ("kl", math.e, 2.0),
        ("reverse_kl", 0.0, 0.0),  # 1 - e^0
        ("reverse_kl", 1.0, 1.0 - math.exp(-1.0)),
        ("reverse_kl_original", 0.0, -math.exp(-1.0)),  # -e^{-(x + 1)}
        ("reverse_kl_original", 1.0, -math.exp(-2.0)),
    ],
)
def test_phi_on_its_domain(divergence, x, expected):
    assert losses.phi(t(x), divergence, alpha_chi=0.5).item() == pytest.approx(expected)


@pytest.mark.parametrize("divergence", ["hellinger", "js", "kl", "reverse_kl", "reverse_kl_original"])
def test_phi_is_continued_by_its_tangent_outside_the_domain(divergence):
    x = th.linspace(-5.0, 3.0, 801, dtype=th.float64, requires_grad=True)
    values = losses.phi(x, divergence)
    assert th.isfinite(values).all()
    (grad,) = th.autograd.grad(values.sum(), x)
    assert th.isfinite(grad).all()
    # Concave and non-decreasing: slopes positive, bounded by MAX_PHI_SLOPE, never increasing.
    assert (grad > 0).all()
    assert grad.max().item() == pytest.approx(losses.MAX_PHI_SLOPE, rel=1e-6)
    assert (grad[1:] <= grad[:-1] + 1e-9).all()
    # Continuous at the junction: no jump between neighbouring grid points.
    assert (values[1:] - values[:-1]).abs().max().item() < losses.MAX_PHI_SLOPE * 0.01 + 1e-9


def test_reverse_kl_slope_is_bounded_far_below_zero():
    # 1 - e^{-x} has slope e^{20} ~ 4.9e8 at x = -20 and overflows at x = -100; the tangent continuation has slope 10.
    x = th.tensor([-100.0, -20.0, -math.log(10.0)], requires_grad=True)
    values = losses.phi(x, "reverse_kl")
    (grad,) = th.autograd.grad(values.sum(), x)
    np.testing.assert_allclose(grad.numpy(), [10.0, 10.0, 10.0], rtol=1e-5)
    # by hand: phi(t) + 10 (x - t) with t = -log 10 and phi(t) = 1 - 10
    assert values[1].item() == pytest.approx(-9.0 + 10.0 * (-20.0 + math.log(10.0)), rel=1e-6)


def test_phi_rejects_unknown_divergence():
    with pytest.raises(ValueError, match="Unknown divergence 'foo'"):
        losses.phi(t(0.0), "foo")


def test_expert_term_chi2_full_and_linear_part():
    r = t(1.0, -1.0, 2.0)
    # full phi with alpha = 0.5: mean(x - x^2/2) = mean(0.5, -1.5, 0) = -1/3 ; negated
    assert losses.expert_term(r, "chi2", 0.5).item() == pytest.approx(1.0 / 3.0)
    # linear part only: -mean(x) = -2/3
    assert losses.expert_term(r, "chi2", 0.5, chi2_on_expert=False).item() == pytest.approx(-2.0 / 3.0)


def test_expert_term_donsker_varadhan_is_batch_level():
    r = t(0.0, math.log(2.0))
    # phi_DV = -log mean(e^{-x}) = -log((1 + 0.5) / 2); the loss is -phi_DV = log 0.75
    assert losses.expert_term(r, "reverse_kl_dv").item() == pytest.approx(math.log(0.75))


@pytest.mark.parametrize("divergence", losses.DIVERGENCES)
@pytest.mark.parametrize("chi2_on_expert", [True, False])
def test_expert_term_rewards_expert_transitions(divergence, chi2_on_expert):
    # Eq. 9 maximises E_{rho_E}[phi(r)] with phi increasing (Lemma C.2): raising an expert transition's
    # implicit reward must lower the loss, for every divergence, wherever the rewards sit (the full chi^2 phi,
    # x - x^2 / (4 alpha), only up to its maximum at x = 2 alpha = 1: beyond, the regulariser pulls r back).
    for start in (-2.0, -0.3, 0.0, 0.4, 1.5):
        if divergence == "chi2" and chi2_on_expert and start >= 1.0:
            continue
        r = th.full((4,), start, requires_grad=True)
        (grad,) = th.autograd.grad(losses.expert_term(r, divergence, 0.5, chi2_on_expert), r)
        assert (grad < 0).all(), (divergence, start, grad)


def test_chi2_regulariser():
    # mean(1, 4, 9) / (4 * 0.5) = (14 / 3) / 2
    assert losses.chi2_regularizer(t(1.0, -2.0, 3.0), 0.5).item() == pytest.approx(7.0 / 3.0)
    assert losses.chi2_regularizer(t(2.0), 2.0).item() == pytest.approx(0.5)
    # weighted: (1 * 1 + 0.5 * 4 + 0 * 9) / 3 / (4 * 0.5) = 0.5, the mean still over all three samples
    assert losses.chi2_regularizer(t(1.0, -2.0, 3.0), 0.5, t(1.0, 0.5, 0.0)).item() == pytest.approx(0.5)


def test_value_difference_term():
    # mean(V - gamma (1 - d) V') = mean(1 - 0.5 * 4, 3 - 0) = mean(-1, 3)
    value = losses.value_difference_term(t(1.0, 3.0), t(4.0, 10.0), t(0.0, 1.0), gamma=0.5)
    assert value.item() == pytest.approx(1.0)


def test_initial_value_term():
    assert losses.initial_value_term(t(2.0, 4.0), gamma=0.9).item() == pytest.approx(0.1 * 3.0)


def test_gradient_penalty():
    # norms 1 and 3 -> mean((0)^2, (2)^2) = 2, times lambda 10
    grads = th.tensor([[1.0, 0.0], [0.0, 3.0]], dtype=th.float64)
    assert losses.gradient_penalty(grads, 10.0).item() == pytest.approx(20.0)


def test_zero_centered_gradient_penalty():
    # squared norms 1 and 9 -> mean 5, times lambda 10; zero gradients cost nothing (the one-centred form charges 10)
    grads = th.tensor([[1.0, 0.0], [0.0, 3.0]], dtype=th.float64)
    assert losses.zero_centered_gradient_penalty(grads, 10.0).item() == pytest.approx(50.0)
    flat = th.zeros(3, 2, dtype=th.float64)
    assert losses.zero_centered_gradient_penalty(flat, 10.0).item() == 0.0
    assert losses.gradient_penalty(flat, 10.0).item() == pytest.approx(10.0)


def test_input_scale_is_each_dimension_std_over_the_batch():
    # column 0: 1 and 3 -> std 1 (population); column 1 constant -> 0, its slope left free
    samples = th.tensor([[1.0, 5.0], [3.0, 5.0]], dtype=th.float64, requires_grad=True)
    scale = losses.input_scale(samples)
    assert scale.tolist() == pytest.approx([1.0, 0.0])
    assert not scale.requires_grad
    # the standardized gradient: a slope of 2 per unit is 2 per standard deviation here, the constant column's is dropped
    grads = th.tensor([[2.0, 7.0]], dtype=th.float64)
    assert losses.zero_centered_gradient_penalty(grads * scale, 1.0).item() == pytest.approx(4.0)


def test_tv_bound_and_squash():
    bound = losses.tv_q_bound(gamma=0.9, max_entropy=math.log(2), temperature=1.0)
    assert bound == pytest.approx((0.5 + math.log(2)) / 0.1)
    q = t(-1e6, 0.0, 1e6)
    squashed = losses.bound_q(q, bound)
    assert squashed.abs().max().item() <= bound
    assert th.equal(losses.bound_q(q, math.inf), q)


def test_cloning_regularised_actor_loss_by_hand():
    # SAC term: mean(0.1 * [-1, -3] - [2, -4]) = mean([-2.1, 3.7]) = 0.8, over mean |Q| = 3 -> 0.8 / 3
    # cloning: actions [[0.5, -1], [0, 0]] against [[0, -1], [1, 0]] -> squared errors 0.25, 0, 1, 0 -> mean 0.3125
    log_prob, q = t(-1.0, -3.0).requires_grad_(), t(2.0, -4.0).requires_grad_()
    mine, expert = th.tensor([[0.5, -1.0], [0.0, 0.0]], dtype=th.float64, requires_grad=True), t(0.0, -1.0, 1.0, 0.0)
    cloning = losses.cloning_error(mine, expert.reshape(2, 2))
    assert cloning.item() == pytest.approx(0.3125)
    loss = losses.cloning_regularised_actor_loss(0.1, log_prob, q, cloning, weight=0.4)
    assert loss.item() == pytest.approx(0.8 / 3 + 0.4 * 0.3125)
    # the scale is held fixed: dL/dQ is -1 / (batch * mean|Q|), not the derivative of the ratio
    grad_q, grad_mine = th.autograd.grad(loss, [q, mine])
    assert grad_q.tolist() == pytest.approx([-1 / 6, -1 / 6])
    # cloning pulls each action towards the expert's: 0.4 * 2 * (mine - expert) / 4 elements
    assert grad_mine.flatten().tolist() == pytest.approx([0.1, 0.0, -0.2, 0.0])
    # no cloning: the SAC loss over mean |Q|
    plain = losses.cloning_regularised_actor_loss(0.1, log_prob, q, cloning, weight=0.0)
    assert plain.item() == pytest.approx(0.8 / 3)


def test_temperature_loss_gradient_sign():
    log_alpha = th.zeros(1, requires_grad=True)
    # entropy too low (log pi high: -log pi = 0.1 < target 1.0): loss pushes log alpha up
    loss = losses.temperature_loss(log_alpha, t(-0.1).float(), target_entropy=1.0)
    (grad,) = th.autograd.grad(loss, log_alpha)
    assert grad.item() < 0


def test_offline_chi2_objective_matches_eq_12():
    """expert_term + chi2 regulariser + expert value term is Eq. 12 written out by hand."""
    q, v, v_next, done, gamma, alpha = t(1.0, 2.0), t(0.5, 1.5), t(1.0, 3.0), t(0.0, 1.0), 0.9, 0.5
    reward = losses.implicit_reward(q, v_next, done, gamma)
    total = (
        losses.expert_term(reward, "chi2", alpha, chi2_on_expert=False)
        + losses.chi2_regularizer(reward, alpha)
        + losses.value_difference_term(v, v_next, done, gamma)
    )
    # Eq. 12: -E[Q - V] ... with the expert-sampled value term E[V(s) - gamma V(s')] the V(s') cancel:
    by_hand = -(q - gamma * (1 - done) * v_next).mean() + ((q - gamma * (1 - done) * v_next) ** 2).mean() / (4 * alpha)
    by_hand = by_hand + (v - gamma * (1 - done) * v_next).mean()
    assert total.item() == pytest.approx(by_hand.item())
    assert total.item() == pytest.approx((-(q - v) + (q - gamma * (1 - done) * v_next) ** 2 / (4 * alpha)).mean().item())


def test_offline_chi2_objective_is_scaled_cloning_plus_a_zero_reward_soft_td_error():
    # Offline (value term "expert", chi^2 on the expert's samples, V(s') from a target network) Eq. 9 is, per demo
    # transition, alpha * (-log pi(a|s)) + (Q(s, a) - gamma V_target(s'))^2 / (4 alpha_chi): behavioural cloning of
    # softmax(Q / alpha) plus a soft TD error with reward 0. The V(s') parts of the two terms cancel.
    gen = th.Generator().manual_seed(0)
    q = th.randn(6, 3, generator=gen, dtype=th.float64)
    actions = th.tensor([0, 2, 1, 1, 0, 2])
    next_values = th.randn(6, generator=gen, dtype=th.float64)  # from the target network: constants here
    terminated, gamma, alpha, alpha_chi = th.zeros(6, dtype=th.float64), 0.99, 0.3, 0.5
    q_sa = q.gather(1, actions[:, None]).flatten()
    values = losses.soft_value_discrete(q, alpha)
    rewards = losses.implicit_reward(q_sa, next_values, terminated, gamma)
    loss = (
        losses.expert_term(rewards, "chi2", alpha_chi, chi2_on_expert=False)
        + losses.chi2_regularizer(rewards, alpha_chi)
        + losses.value_difference_term(values, next_values, terminated, gamma)
    )
    nll = -th.log_softmax(q / alpha, dim=1).gather(1, actions[:, None]).flatten()
    expected = (alpha * nll).mean() + ((q_sa - gamma * next_values) ** 2).mean() / (4 * alpha_chi)
    assert th.allclose(loss, expected)


def test_policy_action_q_makes_phi_of_it_an_unbiased_estimate_of_eq16s_expert_term():
    # Two states, softmax policy at alpha = 1: pi(.|s0) = (1/(1+e), e/(1+e)), pi(.|s1) = (e^3/(1+e^3), 1/(1+e^3)).
    q = th.tensor([[0.0, 1.0], [2.0, -1.0]], dtype=th.float64, requires_grad=True)
    pi = th.softmax(q.detach(), dim=1)
    next_value = 0.5

    def phi(x: th.Tensor) -> th.Tensor:
        return losses.phi(x, "chi2", alpha_chi=0.5)  # x - x^2 / 2

    exact = (pi * phi(q.detach() - next_value)).sum(dim=1)  # E_pi[phi(Q(s, a) - V')], per state
    of_the_mean = phi((pi * q.detach()).sum(dim=1) - next_value)  # the biased form: phi(E_pi[Q] - V')
    th.manual_seed(0)
    draws = 40_000
    sampled = losses.policy_action_q(q.repeat(draws, 1), 1.0).view(draws, 2)  # (draws, states)
    estimate = phi(sampled.detach() - next_value).mean(dim=0)
    assert th.allclose(estimate, exact, atol=0.01)
    assert (exact - of_the_mean).abs().min() > 0.05  # chi^2: apart by Var_pi(Q) / (4 alpha_chi), 0.098 and 0.203
    assert set(sampled.detach().flatten().tolist()) <= set(q.detach().flatten().tolist())
    sampled.sum().backward()  # gradient through Q at the drawn actions only
    assert q.grad is not None and th.isclose(q.grad.sum(), th.tensor(float(2 * draws), dtype=th.float64))


def test_policy_expected_q_gives_eq16s_expert_term_exactly_under_chi2():
    # The same two states as above: under chi^2, E_pi[phi(Q - V')] = phi(E_pi[Q] - V') - Var_pi(Q) / (4 alpha_chi).
    q = th.tensor([[0.0, 1.0], [2.0, -1.0]], dtype=th.float64, requires_grad=True)
    pi = th.softmax(q.detach(), dim=1)
    next_value, alpha_chi = 0.5, 0.5
    exact = (pi * losses.phi(q.detach() - next_value, "chi2", alpha_chi)).sum(dim=1)
    mean, variance = losses.policy_expected_q(q, 1.0)
    assert th.allclose(mean, (pi * q.detach()).sum(dim=1))
    e = math.e
    assert th.allclose(variance.detach(), th.tensor([e / (1 + e) ** 2, 9 * e**3 / (1 + e**3) ** 2], dtype=th.float64))
    assert th.allclose(losses.phi(mean - next_value, "chi2", alpha_chi) - variance / (4 * alpha_chi), exact)
    mean.sum().backward()  # the policy's probabilities are held fixed: d E_pi[Q] / dQ = pi, the draw's expected gradient
    assert q.grad is not None and th.allclose(q.grad, pi)
