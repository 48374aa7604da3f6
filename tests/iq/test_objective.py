"""The critic objective over a batch (sb3_iq.iq.objective), checked against values worked out by hand."""

from __future__ import annotations

import pytest
import torch as th

from sb3_iq.iq.objective import ObjectiveSettings, critic_objective, interpolated_gradient_penalty


def tensor(*values: float) -> th.Tensor:
    return th.tensor(values, dtype=th.float32)


def settings(**changes: object) -> ObjectiveSettings:
    base = dict(
        divergence="chi2",
        alpha_chi=0.5,
        gamma=0.5,
        value_term="expert",
        terminal_value="zero",
        online=False,
        chi2_covers_agent=False,
    )
    return ObjectiveSettings(**{**base, **changes})  # type: ignore[arg-type]


def test_offline_chi2_with_the_expert_value_term():
    # r = Q - gamma (1 - done) V' = [1 - 0.5 * 2, 2 - 0] = [0, 2]; V - gamma (1 - done) V' = [0.5 - 1, 1 - 0]
    terms = critic_objective(tensor(1, 2), tensor(0.5, 1), tensor(2, 4), tensor(0, 1), 2, settings())
    assert terms["expert_loss"].item() == pytest.approx(-1.0)  # -E[r]
    assert terms["chi2_loss"].item() == pytest.approx(1.0)  # E[r^2] / (4 alpha) = 2 / 2
    assert terms["value_loss"].item() == pytest.approx(0.25)  # E[V - gamma V'] = (-0.5 + 1) / 2
    assert terms["loss"].item() == pytest.approx(0.25)
    assert (terms["q_expert"].item(), terms["reward_expert"].item(), terms["value_expert"].item()) == (1.5, 1.0, 0.75)
    assert "q_agent" not in terms and "terminal_value" not in terms


@pytest.mark.parametrize(
    "terminal_value, rewards, expert_loss, chi2_loss, value_loss",
    [
        # v_max = r_max / (1 - gamma) = 4 alpha_chi / 0.5 = 4: bounds give +4 after the expert's termination and -4
        # after the agent's, so r = 1 - 0.5 * [4, -4] = [-1, 3]; failure gives -4 after both, r = [3, 3]
        ("bounds", (-1.0, 3.0), 1.0, (1 + 9) / 2 / 2, (-2 + 2) / 2),
        ("failure", (3.0, 3.0), -3.0, (9 + 9) / 2 / 2, (2 + 2) / 2),
    ],
)
def test_fixed_values_after_terminations_by_source(terminal_value, rewards, expert_loss, chi2_loss, value_loss):
    fixed = settings(terminal_value=terminal_value, online=True, chi2_covers_agent=True, value_term="mixture")
    # one expert row, one agent row, both terminating; V' (5) is not used after a termination
    terms = critic_objective(tensor(1, 1), tensor(0, 0), tensor(5, 5), tensor(1, 1), 1, fixed)
    assert terms["reward_expert"].item() == pytest.approx(rewards[0])
    assert terms["reward_agent"].item() == pytest.approx(rewards[1])
    assert terms["expert_loss"].item() == pytest.approx(expert_loss)
    assert terms["chi2_loss"].item() == pytest.approx(chi2_loss)
    assert terms["value_loss"].item() == pytest.approx(value_loss)


def test_the_bootstrap_clip_and_the_soft_absorbing_value():
    clipped = settings(target_clip_bound=1.0)
    terms = critic_objective(tensor(0, 0), tensor(0, 0), tensor(10, -10), tensor(0, 0), 2, clipped)
    # r = -0.5 * clamp(V', -1, 1) = [-0.5, 0.5]
    assert terms["reward_expert"].item() == pytest.approx(0.0)
    assert terms["chi2_loss"].item() == pytest.approx(0.25 / 2)
    soft = settings(terminal_value="soft", soft_absorbing_value=3.0)
    terms = critic_objective(tensor(2, 2), tensor(0, 0), tensor(1, 1), tensor(0, 1), 2, soft)
    # V' = [1, 3]: r = [2 - 0.5, 2 - 1.5]
    assert terms["reward_expert"].item() == pytest.approx((1.5 + 0.5) / 2)


@pytest.mark.parametrize("chi2_weight, chi2_loss", [(1.0, (0 + 0.25 + 1) / 3 / 2), (0.5, (0 + 0.25 + 0.5) / 3 / 2)])
def test_a_learned_absorbing_value_bootstraps_its_target_and_adds_the_absorbing_row(chi2_weight, chi2_loss):
    learned = settings(
        terminal_value="learned",
        online=True,
        chi2_covers_agent=True,
        value_term="mixture",
        absorbing_chi2_weight=chi2_weight,
    )
    value = th.tensor(2.0, requires_grad=True)
    # the agent's row terminates: V' there is the target's absorbing value 3 (not V' = 100), r = 1 - 1.5; the absorbing
    # row appended in the agent's source has r = V - gamma V' = (1 - gamma) V_a = 1, from the value with gradient
    terms = critic_objective(tensor(1, 1), tensor(0, 0), tensor(2, 100), tensor(0, 1), 1, learned, None, value, th.tensor(3.0))
    assert terms["reward_expert"].item() == pytest.approx(0.0)
    assert terms["reward_agent"].item() == pytest.approx((-0.5 + 1.0) / 2)
    assert terms["chi2_loss"].item() == pytest.approx(chi2_loss)
    assert terms["value_loss"].item() == pytest.approx((-1 - 1.5 + 1) / 3)
    assert terms["terminal_value"].item() == 2.0
    if chi2_weight == 1.0:
        terms["loss"].backward()
        # d/dV_a of E[r^2] / 2 over 3 rows and of E[V - gamma V'] over 3 rows: 2 * 1 * 0.5 / 6 + 0.5 / 3
        assert value.grad is not None and value.grad.item() == pytest.approx(1 / 3)


def test_the_initial_value_estimators():
    terms = critic_objective(
        tensor(0, 0), tensor(1, 3), tensor(0, 0), tensor(0, 0), 2, settings(value_term="v0"), tensor(4, 6)
    )
    assert terms["value_loss"].item() == pytest.approx(0.5 * 5)  # (1 - gamma) E[V(s0)]
    terms = critic_objective(tensor(0, 0), tensor(1, 3), tensor(0, 0), tensor(0, 0), 2, settings(value_term="v0_expert"))
    assert terms["value_loss"].item() == pytest.approx(0.5 * 2)  # the expert batch's states stand in for s0
    with pytest.raises(ValueError, match="initial_values"):
        critic_objective(tensor(0, 0), tensor(1, 3), tensor(0, 0), tensor(0, 0), 2, settings(value_term="v0"))


def test_other_divergences_have_no_separate_regulariser():
    terms = critic_objective(tensor(1, 2), tensor(0, 0), tensor(0, 0), tensor(0, 0), 2, settings(divergence="tv"))
    assert "chi2_loss" not in terms
    assert terms["expert_loss"].item() == pytest.approx(-1.5)  # phi(x) = x for TV


def linear_q(weights: th.Tensor):
    """Q(s, a) = [s, a] . w for each row of ``weights`` (one per critic): its gradient is w everywhere."""

    def q_of_inputs(obs: th.Tensor, actions: th.Tensor) -> th.Tensor:
        return th.cat([obs, actions], dim=1) @ weights.T  # (B, n_critics)

    return lambda obs, actions: q_of_inputs(obs, actions).T


def test_the_gradient_penalty_of_a_linear_q_by_hand():
    expert = (tensor(0, 0, 0, 0).reshape(2, 2), tensor(0, 0).reshape(2, 1))
    other = (tensor(4, 0, 4, 0).reshape(2, 2), tensor(2, 2).reshape(2, 1))
    weights = tensor(3, 0, 4, 1, 0, 0).reshape(2, 3)  # two critics: gradients (3, 0, 4) and (1, 0, 0)
    zero = interpolated_gradient_penalty(expert, other, linear_q(weights), 0.1, True, True, False)
    assert zero.tolist() == pytest.approx([0.1 * 25, 0.1 * 1])  # lambda ||grad||^2
    one = interpolated_gradient_penalty(expert, other, linear_q(weights), 0.1, False, True, False)
    assert one.tolist() == pytest.approx([0.1 * 16, 0.0])  # lambda (||grad|| - 1)^2
    # without the actions only the gradient in the observations counts: (3, 0) and (1, 0)
    obs_only = interpolated_gradient_penalty(expert, other, linear_q(weights), 0.1, True, False, False)
    assert obs_only.tolist() == pytest.approx([0.1 * 9, 0.1 * 1])
    # standardized: each gradient times its input's std over both ends, (2, 0, 1)
    scaled = interpolated_gradient_penalty(expert, other, linear_q(weights), 0.1, True, True, True)
    assert scaled.tolist() == pytest.approx([0.1 * ((3 * 2) ** 2 + (4 * 1) ** 2), 0.1 * 2**2])


@pytest.mark.parametrize("covers_agent", [True, False])
def test_the_exact_state_only_expert_term_adds_the_variance_to_the_chi2_term(covers_agent):
    # One expert state with a policy of two actions, Q = (0, 2), pi = (0.5, 0.5): mean 1, variance 1. V' = 2,
    # gamma 0.5, so r = Q - 1 per action, E_pi[r] = 0 and E_pi[r^2] = 1; one agent row with r = 3 - 1 = 2.
    online = settings(online=True, chi2_covers_agent=covers_agent, value_term="mixture")
    terms = critic_objective(tensor(1, 3), tensor(0, 0), tensor(2, 2), tensor(0, 0), 1, online, expert_q_variances=tensor(1))
    assert terms["expert_loss"].item() == pytest.approx(0.0)  # -E_pi[r]
    # E[r^2] / (4 alpha) over the rows it covers: (1 + 4) / 2 / 2 with the agent's row, 1 / 2 without it
    assert terms["chi2_loss"].item() == pytest.approx(1.25 if covers_agent else 0.5)
    plain = critic_objective(tensor(1, 3), tensor(0, 0), tensor(2, 2), tensor(0, 0), 1, online)
    assert plain["chi2_loss"].item() == pytest.approx(1.0 if covers_agent else 0.0)  # phi of the mean drops Var / 4alpha
    for term in ("expert_loss", "value_loss"):
        assert terms[term].item() == pytest.approx(plain[term].item())


def test_the_exact_state_only_expert_term_is_refused_without_a_closed_form():
    with pytest.raises(ValueError, match="closed form for chi2 and tv only, got divergence='js'"):
        critic_objective(
            tensor(1, 3), tensor(0, 0), tensor(2, 2), tensor(0, 0), 1, settings(divergence="js"), None, None, None, tensor(1)
        )
