"""The tabular solvers: soft value iteration on a hand-solved MDP, IQ-Learn and MaxEnt IRL recovering rewards."""

from __future__ import annotations

import numpy as np
import pytest

from sb3_iq.envs.grid_world import GridWorld
from sb3_iq.tabular import TabularMDP, empirical_occupancy, iq_learn, maxent_irl, occupancy, soft_value_iteration


def two_states() -> tuple[TabularMDP, np.ndarray]:
    """s0 --a0 (r=1)--> s0, s0 --a1 (r=0)--> s1; s1 --any (r=0)--> s1. gamma = 0.5."""
    P = np.zeros((2, 2, 2))
    P[0, 0, 0] = P[0, 1, 1] = P[1, 0, 1] = P[1, 1, 1] = 1.0
    R = np.array([[1.0, 0.0], [0.0, 0.0]])
    return TabularMDP(P, np.array([1.0, 0.0]), 0.5), R


def test_soft_value_iteration_by_hand():
    mdp, R = two_states()
    Q, V, pi = soft_value_iteration(mdp, R, alpha=1.0)
    # s1: V1 = log(e^{0.5 V1} + e^{0.5 V1}) = log 2 + 0.5 V1 -> V1 = 2 log 2
    v1 = 2 * np.log(2)
    assert V[1] == pytest.approx(v1)
    # s0: Q(a0) = 1 + 0.5 V0, Q(a1) = 0.5 V1; V0 = log(e^{Q(a0)} + e^{Q(a1)}), solved by fixed point
    v0 = 0.0
    for _ in range(200):
        v0 = np.log(np.exp(1 + 0.5 * v0) + np.exp(0.5 * v1))
    assert V[0] == pytest.approx(v0)
    assert Q[0, 0] == pytest.approx(1 + 0.5 * v0) and pi[0].sum() == pytest.approx(1.0)
    rho = occupancy(mdp, pi)
    # s0 is left for good with a1: (1 - gamma) sum_t gamma^t pi(a0|s0)^t
    assert rho.sum() == pytest.approx(1.0) and rho[0].sum() == pytest.approx((1 - 0.5) / (1 - 0.5 * pi[0, 0]))


def test_tabular_iq_learn_imitates_the_expert_on_the_hand_solved_mdp():
    mdp, R = two_states()
    _, _, expert = soft_value_iteration(mdp, R, alpha=0.1)  # nearly greedy: a0 in s0
    rho_e = occupancy(mdp, expert)
    Q, reward = iq_learn(mdp, rho_e, alpha=0.1, iterations=3000)
    assert Q[0, 0] > Q[0, 1]  # the learned policy takes a0 in s0, as the expert
    assert reward[0, 0] > reward[0, 1]  # and the recovered reward ranks the actions as the true one
    # Eq. 11 read the right way round: the soft-optimal Q of the recovered reward is the learned Q
    Q_again, _, _ = soft_value_iteration(mdp, reward, alpha=0.1, tol=1e-12)
    np.testing.assert_allclose(Q_again, Q, atol=1e-6)


def test_tabular_iq_learn_by_hand_on_one_state():
    """One state, two actions: the optimum of Eq. 9 with chi^2, solved by hand.

    With a single state the policy's occupancy is the policy itself, and the stationarity of
    J(Q) = sum_a rho_a phi(Q_a - gamma V) - (1 - gamma) V reads rho_a phi'(r_a) = pi_a with phi'(x) = 1 - x / (2 alpha_chi),
    so r_a = 2 alpha_chi (1 - pi_a / rho_a). Eq. 11 and the soft policy give r_a = (1 - gamma) V + alpha log pi_a.
    Subtracting the two actions' equations leaves one equation in p = pi_0:
    alpha log(p / (1 - p)) = 2 alpha_chi ((1 - p) / rho_1 - p / rho_0).
    """
    gamma, alpha, alpha_chi, rho = 0.5, 1.0, 0.5, np.array([0.75, 0.25])
    mdp = TabularMDP(np.ones((1, 2, 1)), np.array([1.0]), gamma)

    def gap(p: float) -> float:
        return alpha * np.log(p / (1 - p)) - 2 * alpha_chi * ((1 - p) / rho[1] - p / rho[0])

    low, high = 0.5, 0.75  # gap(0.5) < 0 < gap(0.75): bisect by hand
    for _ in range(60):
        low, high = (low, (low + high) / 2) if gap((low + high) / 2) > 0 else ((low + high) / 2, high)
    p = (low + high) / 2
    assert 0.64 < p < 0.642  # softer than the expert's 0.75: the chi^2 regulariser pulls towards the uniform policy
    pi = np.array([p, 1 - p])
    reward = 2 * alpha_chi * (1 - pi / rho)
    V = (reward[0] - alpha * np.log(p)) / (1 - gamma)
    Q, recovered = iq_learn(mdp, rho[None, :], alpha=alpha, alpha_chi=alpha_chi, learning_rate=0.05, iterations=4000)
    np.testing.assert_allclose(Q[0], V + alpha * np.log(pi), atol=1e-4)
    np.testing.assert_allclose(recovered[0], reward, atol=1e-4)


def test_maxent_irl_recovers_a_known_reward_on_a_tiny_grid():
    rewards = np.zeros((3, 3))
    rewards[2, 2] = 1.0
    grid = GridWorld(size=3, slip=0.0, rewards=rewards)
    P, R, p0 = grid.transition_model()
    mdp = TabularMDP(P, p0, 0.8)
    _, _, expert = soft_value_iteration(mdp, R, alpha=0.2)
    recovered = maxent_irl(mdp, occupancy(mdp, expert), alpha=0.2, learning_rate=0.3, iterations=1000)
    assert np.argmax(recovered) == 8  # the goal cell
    assert np.corrcoef(recovered, rewards.reshape(-1))[0, 1] > 0.8
    # what MaxEnt IRL solves for: the soft-optimal policy of the recovered reward visits states as the expert does
    _, _, policy = soft_value_iteration(mdp, np.repeat(recovered[:, None], P.shape[1], axis=1), alpha=0.2)
    assert np.abs(occupancy(mdp, policy).sum(axis=1) - occupancy(mdp, expert).sum(axis=1)).sum() < 1e-2


def test_maxent_irl_warns_when_the_feature_expectations_never_match():
    grid = GridWorld(size=3, slip=0.0)
    P, R, p0 = grid.transition_model()
    mdp = TabularMDP(P, p0, 0.99)
    _, _, expert = soft_value_iteration(mdp, R, alpha=1.0)
    with pytest.warns(RuntimeWarning, match=r"after 3 iterations.*learning_rate / \(1 - gamma\)"):
        maxent_irl(mdp, occupancy(mdp, expert), iterations=3)


def test_empirical_occupancy_weights_visits_by_discount():
    mdp, _ = two_states()
    rho = empirical_occupancy(mdp, np.array([0, 0, 1]), np.array([0, 0, 1]), np.array([0, 1, 2]))
    np.testing.assert_allclose(rho, np.array([[1 + 0.5, 0], [0, 0.25]]) / 1.75)
