"""Policies of IQ-Learn's two variants.

- Discrete actions: a soft-Q policy on SB3's DQN Q-network. The policy *is* the Q-function:
  ``pi(a|s) = softmax(Q(s, .) / alpha)`` (Section 4.1 of the paper), sampled when
  ``deterministic=False`` and greedy otherwise. There is no epsilon-greedy exploration: the entropy
  temperature alpha is the exploration.
- Continuous actions: SB3's SAC policy (squashed Gaussian actor, ``n_critics`` Q-networks and their
  targets), used unchanged.
"""

from __future__ import annotations

import math
from typing import Any

import torch as th
from gymnasium import spaces
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor, CombinedExtractor, FlattenExtractor, NatureCNN
from stable_baselines3.common.type_aliases import PyTorchObs, Schedule
from stable_baselines3.dqn.policies import DQNPolicy
from stable_baselines3.sac.policies import CnnPolicy as SACCnnPolicy
from stable_baselines3.sac.policies import MlpPolicy as SACMlpPolicy
from stable_baselines3.sac.policies import MultiInputPolicy as SACMultiInputPolicy
from torch import nn


class SoftQPolicy(DQNPolicy):
    """Soft-Q policy for discrete actions: SB3's DQN Q-network acting by ``softmax(Q / alpha)``.

    The temperature is a buffer (saved with the weights, updated by the algorithm when it is learned).
    The defaults are the paper's offline network: 2 x 64 units with ELU (Appendix D.1.1).

    :param observation_space: observation space
    :param action_space: action space (``Discrete``)
    :param lr_schedule: learning-rate schedule of the Q-network
    :param net_arch: hidden layers of the Q-network (``[64, 64]``; ``[]`` after a CNN extractor)
    :param activation_fn: activation function
    :param features_extractor_class: features extractor
    :param features_extractor_kwargs: its keyword arguments
    :param normalize_images: divide image observations by 255
    :param optimizer_class: optimiser class
    :param optimizer_kwargs: optimiser keyword arguments other than the learning rate
    :param temperature: initial entropy temperature alpha
    :param q_bound: |Q| is squashed below this bound with tanh (total-variation distance, Appendix B.1);
        ``inf`` for none
    """

    temperature: th.Tensor

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Discrete,
        lr_schedule: Schedule,
        net_arch: list[int] | None = None,
        activation_fn: type[nn.Module] = nn.ELU,
        features_extractor_class: type[BaseFeaturesExtractor] = FlattenExtractor,
        features_extractor_kwargs: dict[str, Any] | None = None,
        normalize_images: bool = True,
        optimizer_class: type[th.optim.Optimizer] = th.optim.Adam,
        optimizer_kwargs: dict[str, Any] | None = None,
        temperature: float = 0.01,
        q_bound: float = math.inf,
    ) -> None:
        super().__init__(
            observation_space,
            action_space,
            lr_schedule,
            net_arch=net_arch,
            activation_fn=activation_fn,
            features_extractor_class=features_extractor_class,
            features_extractor_kwargs=features_extractor_kwargs,
            normalize_images=normalize_images,
            optimizer_class=optimizer_class,
            optimizer_kwargs=optimizer_kwargs,
        )
        self.q_bound = float(q_bound)
        self.register_buffer("temperature", th.tensor(float(temperature), device=self.device))

    def q_values(self, obs: PyTorchObs, target: bool = False) -> th.Tensor:
        """Q(s, .) of the online (or target) network, squashed when a TV bound is set.

        :param obs: preprocessed-ready observation tensor(s), (batch, *obs_shape)
        :param target: use the target network
        :return: (batch, n_actions)
        """
        q = (self.q_net_target if target else self.q_net)(obs)
        if math.isinf(self.q_bound):
            return q
        return self.q_bound * th.tanh(q / self.q_bound)

    def _predict(self, obs: PyTorchObs, deterministic: bool = True) -> th.Tensor:
        q = self.q_values(obs)
        if deterministic:
            return q.argmax(dim=1)
        return th.distributions.Categorical(logits=q / self.temperature).sample()

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(temperature=float(self.temperature), q_bound=self.q_bound)
        return data


class CnnSoftQPolicy(SoftQPolicy):
    """:class:`SoftQPolicy` on image observations: Nature-DQN CNN (the paper's Atari network), ReLU."""

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Discrete,
        lr_schedule: Schedule,
        net_arch: list[int] | None = None,
        activation_fn: type[nn.Module] = nn.ReLU,
        features_extractor_class: type[BaseFeaturesExtractor] = NatureCNN,
        **kwargs: Any,
    ) -> None:
        super().__init__(
            observation_space, action_space, lr_schedule, net_arch, activation_fn, features_extractor_class, **kwargs
        )


class MultiInputSoftQPolicy(SoftQPolicy):
    """:class:`SoftQPolicy` on dict observations (SB3's ``CombinedExtractor``)."""

    def __init__(
        self,
        observation_space: spaces.Dict,
        action_space: spaces.Discrete,
        lr_schedule: Schedule,
        net_arch: list[int] | None = None,
        activation_fn: type[nn.Module] = nn.ELU,
        features_extractor_class: type[BaseFeaturesExtractor] = CombinedExtractor,
        **kwargs: Any,
    ) -> None:
        super().__init__(
            observation_space, action_space, lr_schedule, net_arch, activation_fn, features_extractor_class, **kwargs
        )


SOFT_Q_POLICY_ALIASES: dict[str, type] = {
    "MlpPolicy": SoftQPolicy,
    "CnnPolicy": CnnSoftQPolicy,
    "MultiInputPolicy": MultiInputSoftQPolicy,
}

# The continuous variant uses SAC's policies as they are.
SAC_POLICY_ALIASES: dict[str, type] = {
    "MlpPolicy": SACMlpPolicy,
    "CnnPolicy": SACCnnPolicy,
    "MultiInputPolicy": SACMultiInputPolicy,
}
