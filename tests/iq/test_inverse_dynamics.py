"""The inverse dynamics model p(a | s, s') on known toy dynamics: it recovers the action that explains a transition."""

from __future__ import annotations

import numpy as np
import torch as th
from gymnasium import spaces

from sb3_iq.iq.inverse_dynamics import InverseDynamicsModel


def _fit(model: InverseDynamicsModel, obs: th.Tensor, actions: th.Tensor, next_obs: th.Tensor, steps: int) -> float:
    optimizer = th.optim.Adam(model.parameters(), lr=3e-3)
    for _ in range(steps):
        loss, _ = model.loss(obs, actions, next_obs)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    return float(loss.detach())


def test_discrete_actions_are_recovered_from_their_effect():
    # s' = s + 0.1 * (a - 1): three actions move the state down, not at all, or up, whatever the state
    th.manual_seed(0)
    rng = np.random.default_rng(0)
    obs = th.as_tensor(rng.uniform(-1, 1, size=(512, 2)), dtype=th.float32)
    actions = th.as_tensor(rng.integers(0, 3, size=(512, 1)))
    next_obs = obs + 0.1 * (actions.float() - 1)
    model = InverseDynamicsModel(spaces.Box(-2, 2, (2,)), spaces.Discrete(3), [32, 32])
    _fit(model, obs, actions, next_obs, 300)
    _, accuracy = model.loss(obs, actions, next_obs)
    assert accuracy is not None and float(accuracy) == 1.0
    fresh = th.as_tensor(rng.uniform(-1, 1, size=(64, 2)), dtype=th.float32)
    fresh_actions = th.as_tensor(rng.integers(0, 3, size=(64, 1)))
    labels = model.label(fresh, fresh + 0.1 * (fresh_actions.float() - 1))
    assert labels.shape == (64, 1) and labels.dtype == th.int64
    assert th.equal(labels, fresh_actions)


def test_box_actions_are_recovered_within_the_scaled_range():
    # s' = s + 0.5 * a, a in [-1, 1]^2 (SB3's scaled actions)
    th.manual_seed(0)
    rng = np.random.default_rng(1)
    obs = th.as_tensor(rng.uniform(-1, 1, size=(512, 2)), dtype=th.float32)
    actions = th.as_tensor(rng.uniform(-0.9, 0.9, size=(512, 2)), dtype=th.float32)
    model = InverseDynamicsModel(spaces.Box(-3, 3, (2,)), spaces.Box(-1, 1, (2,)), [64, 64])
    assert _fit(model, obs, actions, obs + 0.5 * actions, 1500) < 5e-4
    labels = model.label(obs[:64], obs[:64] + 0.5 * actions[:64])
    assert labels.shape == (64, 2) and float(labels.abs().max()) < 1
    assert float((labels - actions[:64]).abs().max()) < 0.1


def test_discrete_observations_are_one_hot_encoded():
    model = InverseDynamicsModel(spaces.Discrete(5), spaces.Discrete(2), [8])
    assert model.net[0].in_features == 10
    out = model(th.tensor([0, 4]), th.tensor([1, 3]))
    assert out.shape == (2, 2)
