"""Tabular IQ-Learn and classical Maximum-Entropy IRL on a known MDP (the paper's Appendix D.3).

A tabular MDP is given by ``P[s, a, s']``, a start distribution ``p0`` and a discount ``gamma``. Everything here is
exact (expectations over the model, no sampling):

- :func:`soft_value_iteration`: the soft-optimal Q, V and policy of a reward (the *backward pass*);
- :func:`occupancy`: the discounted state-action occupancy of a policy (the *forward pass*);
- :func:`iq_learn`: IQ-Learn's objective (Eq. 9) maximised over the Q table by gradient ascent, the reward read off as
  ``r = Q - gamma P V`` (Eq. 11): one Q table, no inner RL loop. The appendix describes its tabular IQ-Learn in words
  only (a modification of value iteration that skips the backward pass and optimises the reward directly); this is
  that idea written from Eq. 9. At the optimum the policy's occupancy is ``rho_E(s, a) phi'(r(s, a))``, so with chi^2
  ``r = 2 alpha_chi (1 - rho_pi / rho_E)`` wherever the expert goes;
- :func:`maxent_irl`: Ziebart et al. (2008) with state features: the reward's weights climb the gap between the
  expert's and the policy's feature expectations, each step solving the soft-optimal policy of the current reward and
  its occupancy.

The paper compares the two on a grid world: similar rewards, IQ-Learn over 3x faster. ``sb3_iq/GridWorld-v0`` and
``sb3_iq/LoopMDP-v0`` expose their models through ``transition_model()``: ``(P, R, p0)`` for the grid world, ``(P, R)``
for the Loop MDP (whose episodes start in s0).
"""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
import torch as th


@dataclasses.dataclass(frozen=True)
class TabularMDP:
    """A finite MDP without its reward.

    :param P: ``(S, A, S)`` transition probabilities
    :param p0: ``(S,)`` start distribution
    :param gamma: discount factor in [0, 1)
    """

    P: np.ndarray
    p0: np.ndarray
    gamma: float

    def __post_init__(self) -> None:
        if self.P.ndim != 3 or self.P.shape[0] != self.P.shape[2]:
            raise ValueError(f"P must be (S, A, S), got {self.P.shape}")
        if not np.allclose(self.P.sum(axis=2), 1.0):
            raise ValueError("every P[s, a] must sum to 1")
        if self.p0.shape != (self.P.shape[0],) or not np.isclose(self.p0.sum(), 1.0):
            raise ValueError("p0 must be a distribution over the states")
        if not 0 <= self.gamma < 1:
            raise ValueError(f"gamma must be in [0, 1), got {self.gamma}")

    @property
    def n_states(self) -> int:
        return int(self.P.shape[0])

    @property
    def n_actions(self) -> int:
        return int(self.P.shape[1])


def soft_value_iteration(
    mdp: TabularMDP, reward: np.ndarray, alpha: float = 1.0, tol: float = 1e-10, max_iterations: int = 100_000
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The soft-optimal ``Q[s, a] = r(s, a) + gamma E[V(s')]``, ``V(s) = alpha log sum_a exp(Q(s, a) / alpha)``.

    :param mdp: the MDP
    :param reward: ``(S, A)`` reward (or ``(S,)``, the same for every action)
    :param alpha: entropy temperature
    :param tol: stop when V changes by less than this
    :param max_iterations: the most iterations
    :return: ``(Q, V, pi)`` with ``pi[s, a] = exp((Q(s, a) - V(s)) / alpha)``
    """
    r = np.broadcast_to(reward[:, None] if reward.ndim == 1 else reward, (mdp.n_states, mdp.n_actions))
    V = np.zeros(mdp.n_states)
    for _ in range(max_iterations):
        Q = r + mdp.gamma * mdp.P @ V
        V_new = alpha * np.logaddexp.reduce(Q / alpha, axis=1)
        done = np.max(np.abs(V_new - V)) < tol
        V = V_new
        if done:
            break
    Q = r + mdp.gamma * mdp.P @ V
    return Q, V, np.exp((Q - V[:, None]) / alpha)


def occupancy(mdp: TabularMDP, policy: np.ndarray) -> np.ndarray:
    """The normalised discounted occupancy ``rho(s, a) = (1 - gamma) sum_t gamma^t P(s_t = s, a_t = a)``.

    :param mdp: the MDP
    :param policy: ``(S, A)`` action probabilities
    :return: ``(S, A)``, summing to 1
    """
    P_pi = np.einsum("sa,sat->st", policy, mdp.P)  # (S, S) state transitions under the policy
    states = np.linalg.solve(np.eye(mdp.n_states) - mdp.gamma * P_pi.T, (1 - mdp.gamma) * mdp.p0)
    return states[:, None] * policy


def empirical_occupancy(mdp: TabularMDP, states: np.ndarray, actions: np.ndarray, steps: np.ndarray) -> np.ndarray:
    """The discounted occupancy of demonstrations: each visit weighted by ``gamma^t``, normalised.

    Demonstrations cut by a time limit miss the mass ``gamma^T`` that :func:`occupancy` puts after step ``T``;
    normalising over the visits spreads it over the steps they have (about 4% for 30 steps at gamma 0.9).

    :param mdp: the MDP (for its sizes and discount)
    :param states: ``(N,)`` visited states
    :param actions: ``(N,)`` actions taken
    :param steps: ``(N,)`` time step of each visit within its episode
    :return: ``(S, A)``, summing to 1
    """
    rho = np.zeros((mdp.n_states, mdp.n_actions))
    np.add.at(rho, (states, actions), mdp.gamma ** np.asarray(steps, dtype=np.float64))
    return rho / rho.sum()


def chi2_phi(x: th.Tensor, alpha_chi: float) -> th.Tensor:
    """phi of the chi^2 distance, ``x - x^2 / (4 alpha_chi)`` (Appendix B.1)."""
    return x - x**2 / (4 * alpha_chi)


def iq_learn(
    mdp: TabularMDP,
    expert_occupancy: np.ndarray,
    alpha: float = 1.0,
    alpha_chi: float = 0.5,
    learning_rate: float = 0.1,
    iterations: int = 2000,
) -> tuple[np.ndarray, np.ndarray]:
    """Tabular IQ-Learn: maximise Eq. 9 over the Q table with exact expectations, then read the reward off it.

    ``J(Q) = E_{rho_E}[phi(Q(s, a) - gamma E_{s'} V(s'))] - (1 - gamma) E_{p0}[V(s0)]`` with the soft value
    ``V = alpha logsumexp(Q / alpha)`` and chi^2's phi; Adam on the table. The policy is ``softmax(Q / alpha)``.
    Adam moves each entry by about ``learning_rate`` per step and Q lives on a scale of ``1 / (1 - gamma)``, so the
    steps needed grow with it: the defaults suit gamma around 0.9; at 0.99 give it several times more.

    :param mdp: the MDP
    :param expert_occupancy: ``(S, A)`` the expert's (normalised) occupancy, e.g. :func:`empirical_occupancy`
    :param alpha: entropy temperature
    :param alpha_chi: the chi^2 scale
    :param learning_rate: Adam's step size
    :param iterations: gradient steps
    :return: ``(Q, reward)`` with ``reward[s, a] = Q(s, a) - gamma E[V(s')]``
    """
    P = th.as_tensor(mdp.P, dtype=th.float64)
    p0 = th.as_tensor(mdp.p0, dtype=th.float64)
    rho = th.as_tensor(expert_occupancy, dtype=th.float64)
    Q = th.zeros(mdp.n_states, mdp.n_actions, dtype=th.float64, requires_grad=True)
    optimizer = th.optim.Adam([Q], lr=learning_rate)
    for _ in range(iterations):
        V = alpha * th.logsumexp(Q / alpha, dim=1)
        reward = Q - mdp.gamma * P @ V
        objective = (rho * chi2_phi(reward, alpha_chi)).sum() - (1 - mdp.gamma) * (p0 * V).sum()
        optimizer.zero_grad()
        (-objective).backward()
        optimizer.step()
    with th.no_grad():
        V = alpha * th.logsumexp(Q / alpha, dim=1)
        reward = Q - mdp.gamma * P @ V
    return Q.detach().numpy(), reward.numpy()


def maxent_irl(
    mdp: TabularMDP,
    expert_occupancy: np.ndarray,
    features: np.ndarray | None = None,
    alpha: float = 1.0,
    learning_rate: float = 0.1,
    iterations: int = 200,
    tol: float = 1e-3,
) -> np.ndarray:
    """Maximum-Entropy IRL (Ziebart et al., 2008) with a state reward ``r(s) = features[s] @ theta``.

    Each iteration solves the soft-optimal policy of the current reward (backward pass) and its occupancy (forward
    pass), and moves ``theta`` along ``E_{rho_E}[f(s)] - E_{rho_pi}[f(s)]``, the gradient of the demonstrations'
    log-likelihood under the maximum-entropy model (over ``1 - gamma``: the occupancies here are normalised). It stops
    once the policy's feature expectations match the expert's to within ``tol`` (L1), and warns if they never do:
    the step in reward units is ``learning_rate / (1 - gamma)``, so with gamma near 1 a smaller rate may be needed.

    :param mdp: the MDP
    :param expert_occupancy: ``(S, A)`` the expert's (normalised) occupancy
    :param features: ``(S, F)`` state features (default: one-hot, a reward per state)
    :param alpha: entropy temperature of the policy model
    :param learning_rate: step size of the gradient ascent
    :param iterations: the most iterations
    :param tol: the L1 gap between the expert's and the policy's feature expectations at which it stops
    :return: ``(S,)`` the recovered state reward
    """
    f = np.eye(mdp.n_states) if features is None else np.asarray(features, dtype=np.float64)
    expert_features = expert_occupancy.sum(axis=1) @ f
    theta = np.zeros(f.shape[1])
    gap = np.inf
    for _ in range(iterations):
        _, _, policy = soft_value_iteration(mdp, f @ theta, alpha=alpha, tol=1e-8)
        difference = expert_features - occupancy(mdp, policy).sum(axis=1) @ f
        gap = float(np.abs(difference).sum())
        if gap < tol:
            break
        theta += learning_rate * difference / (1 - mdp.gamma)
    else:
        warnings.warn(
            f"maxent_irl: after {iterations} iterations the feature expectations still differ by {gap:.3g} (L1, tol"
            f" {tol:g}); try more iterations or a smaller learning_rate (the step is learning_rate / (1 - gamma) ="
            f" {learning_rate / (1 - mdp.gamma):g} in reward units)",
            RuntimeWarning,
            stacklevel=2,
        )
    return f @ theta


__all__ = [
    "TabularMDP",
    "chi2_phi",
    "empirical_occupancy",
    "iq_learn",
    "maxent_irl",
    "occupancy",
    "soft_value_iteration",
]
