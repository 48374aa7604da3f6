"""An inverse dynamics model ``p(a | s, s')`` that labels state-only demos with the actions that explain them.

State-only demos (Eq. 16) leave the expert term without the expert's action. Taking it over the policy's own actions
(``state_only_expert_term="sample"`` or ``"expectation"``) credits ``Q(s, a)`` for whatever the policy does in the
expert's state, whether or not that action leads to the expert's next state. An inverse dynamics model learned on the
agent's own transitions, whose actions are known, can instead say which action takes ``s`` to ``s'``: its most likely
action at each demo transition then stands in for the missing one, and the rest of the objective is the one with
actions. This is the labelling of Behavioural Cloning from Observation (Torabi et al., 2018), here inside IQ-Learn's
update: the model takes one gradient step on the batch's agent transitions before it labels the batch's expert ones.
"""

from __future__ import annotations

import torch as th
from gymnasium import spaces
from stable_baselines3.common.preprocessing import get_action_dim, is_image_space, preprocess_obs
from stable_baselines3.common.torch_layers import create_mlp
from torch import nn
from torch.nn import functional as F


def reads_observation_space(observation_space: spaces.Space) -> bool:
    """Whether the model reads these observations: flat ``Box`` (not images) or ``Discrete``."""
    flat_box = isinstance(observation_space, spaces.Box) and not is_image_space(observation_space)
    return flat_box or isinstance(observation_space, spaces.Discrete)


def check_observation_space(observation_space: spaces.Space) -> None:
    """The model reads flat observations: ``Box`` (not images) or ``Discrete``; anything else is refused."""
    if not reads_observation_space(observation_space):
        raise ValueError(
            "state_only_expert_term='inverse_dynamics' learns p(a | s, s') with an MLP and needs flat Box or Discrete "
            f"observations, got {observation_space}"
        )


class InverseDynamicsModel(nn.Module):
    """``p(a | s, s')`` from ``[s, s' - s]``: a softmax over ``Discrete`` actions, or for ``Box`` actions the mean of a
    unit-variance Gaussian in SB3's scaled ``[-1, 1]`` action range (squashed by ``tanh``), fitted by squared error.

    :param observation_space: flat ``Box`` or ``Discrete`` (see :func:`check_observation_space`)
    :param action_space: ``Discrete`` or ``Box``
    :param net_arch: hidden layer sizes
    """

    def __init__(self, observation_space: spaces.Space, action_space: spaces.Space, net_arch: list[int]) -> None:
        super().__init__()
        check_observation_space(observation_space)
        self.observation_space, self.action_space = observation_space, action_space
        n_inputs = 2 * int(spaces.flatdim(observation_space))
        if isinstance(action_space, spaces.Discrete):
            n_outputs = int(action_space.n)
        elif isinstance(action_space, spaces.Box):
            n_outputs = get_action_dim(action_space)
        else:
            raise ValueError(f"an inverse dynamics model needs Discrete or Box actions, got {action_space}")
        self.net = nn.Sequential(*create_mlp(n_inputs, n_outputs, list(net_arch), nn.ReLU))

    def forward(self, obs: th.Tensor, next_obs: th.Tensor) -> th.Tensor:
        """Logits (``Discrete``: ``(B, n_actions)``) or the scaled action's mean (``Box``: ``(B, action_dim)``)."""
        s, s_next = (preprocess_obs(x, self.observation_space) for x in (obs, next_obs))
        assert isinstance(s, th.Tensor) and isinstance(s_next, th.Tensor)  # flat spaces only (check_observation_space)
        s, s_next = s.flatten(start_dim=1).float(), s_next.flatten(start_dim=1).float()
        out = self.net(th.cat([s, s_next - s], dim=1))
        return out if isinstance(self.action_space, spaces.Discrete) else th.tanh(out)

    def loss(self, obs: th.Tensor, actions: th.Tensor, next_obs: th.Tensor) -> tuple[th.Tensor, th.Tensor | None]:
        """Negative log-likelihood of the taken actions (up to a constant for ``Box``): cross-entropy or half the
        squared error. Also, for ``Discrete``, how often the most likely action is the taken one (else ``None``).

        :param actions: as SB3's buffers store them: ``(B, 1)`` indices or ``(B, action_dim)`` scaled actions
        """
        out = self(obs, next_obs)
        if isinstance(self.action_space, spaces.Discrete):
            target = actions.long().reshape(-1)
            accuracy = (out.argmax(dim=1) == target).float().mean().detach()
            return F.cross_entropy(out, target), accuracy
        return 0.5 * ((out - actions.float()) ** 2).sum(dim=1).mean(), None

    @th.no_grad()
    def label(self, obs: th.Tensor, next_obs: th.Tensor) -> th.Tensor:
        """The most likely action for each transition, shaped as SB3's buffers store actions."""
        out = self(obs, next_obs)
        if isinstance(self.action_space, spaces.Discrete):
            return out.argmax(dim=1, keepdim=True)
        return out


__all__ = ["InverseDynamicsModel", "check_observation_space"]
