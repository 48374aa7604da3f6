"""Policies of IQ-Learn's two variants.

- Discrete actions: a soft-Q policy on SB3's DQN Q-network. The policy *is* the Q-function:
  ``pi(a|s) = softmax(Q(s, .) / alpha)`` (Section 4.1 of the paper), sampled when
  ``deterministic=False`` and greedy otherwise. There is no epsilon-greedy exploration: the entropy
  temperature alpha is the exploration.
- Continuous actions: SB3's SAC policy (squashed Gaussian actor, ``n_critics`` Q-networks and their
  targets), unchanged unless one of three options is asked for: acting with a Polyak-averaged actor, a learned value
  of absorbing states, and layer normalisation in the critics.
"""

from __future__ import annotations

import math
from typing import Any

import torch as th
from gymnasium import spaces
from stable_baselines3.common.policies import ContinuousCritic
from stable_baselines3.common.torch_layers import (
    BaseFeaturesExtractor,
    CombinedExtractor,
    FlattenExtractor,
    NatureCNN,
    create_mlp,
)
from stable_baselines3.common.type_aliases import PyTorchObs, Schedule
from stable_baselines3.dqn.policies import DQNPolicy, QNetwork
from stable_baselines3.sac.policies import Actor
from stable_baselines3.sac.policies import CnnPolicy as SACCnnPolicy
from stable_baselines3.sac.policies import MlpPolicy as SACMlpPolicy
from stable_baselines3.sac.policies import MultiInputPolicy as SACMultiInputPolicy
from torch import nn


def terminal_value_of(network: nn.Module, gamma: float) -> th.Tensor:
    """The learned value ``V_a`` of the absorbing state after a termination (``terminal_value="learned"``).

    The network's parameter is the absorbing state's own implicit reward ``r_a = (1 - gamma) V_a``, not ``V_a``:
    Adam moves a parameter by about its learning rate per step whatever the gradient's size, and ``V_a`` lives on the
    scale of the Q-values, ``1 / (1 - gamma)`` times that of the rewards. Learned directly at the soft-Q learning rate
    1e-4, ``V_a`` could move at most about 5 in 5e4 updates: too slow to matter.
    """
    reward = network.absorbing_reward
    assert isinstance(reward, th.Tensor), "the network has no learned terminal value"
    return reward / (1.0 - gamma)


def layer_normed_mlp(input_dim: int, output_dim: int, net_arch: list[int], activation_fn: type[nn.Module]) -> nn.Sequential:
    """An MLP with ``LayerNorm`` after each hidden linear layer, before its activation (``q_layer_norm=True``).

    Normalised features bound the last layer's input, so a Q-value can grow only as fast as the last layer's weights,
    also at the actions and states that the demos and the agent's buffer leave unanchored (the reason RLPD, Ball et al.
    2023, normalises its critics when half of each batch is fixed data, as half of IQ-Learn's is the demos).
    """
    return nn.Sequential(*create_mlp(input_dim, output_dim, net_arch, activation_fn, post_linear_modules=[nn.LayerNorm]))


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
    :param averaged_acting: act with ``q_net_average``, a Polyak average of the Q-network that the algorithm keeps
        (``averaged_policy_tau``), instead of the Q-network itself
    :param learned_terminal_value: give each Q-network a learned ``terminal_value``, the value of the absorbing state
        after a termination (``terminal_value="learned"``)
    :param q_layer_norm: ``LayerNorm`` after each hidden layer of the Q-network, its target and its average
        (:func:`layer_normed_mlp`)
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
        averaged_acting: bool = False,
        learned_terminal_value: bool = False,
        q_layer_norm: bool = False,
    ) -> None:
        # Read by make_q_net, which the parent's constructor calls
        self.learned_terminal_value = learned_terminal_value
        self.q_layer_norm = q_layer_norm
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
        self.averaged_acting = averaged_acting
        self.q_net_average: QNetwork | None = None
        if averaged_acting:
            # A Polyak average of the Q-network's weights, which the algorithm updates and predict() acts with
            self.q_net_average = self.make_q_net()
            self.q_net_average.load_state_dict(self.q_net.state_dict())
            self.q_net_average.set_training_mode(False)
            self.q_net_average.requires_grad_(False)

    def make_q_net(self) -> QNetwork:
        q_net = super().make_q_net()
        if self.q_layer_norm:
            n_actions = int(self.action_space.n)  # type: ignore[attr-defined]
            q_net.q_net = layer_normed_mlp(q_net.features_dim, n_actions, q_net.net_arch, q_net.activation_fn).to(self.device)
        if self.learned_terminal_value:
            # (1 - gamma) V of the absorbing state after a termination: learned with the network, copied with its target
            q_net.register_parameter("absorbing_reward", nn.Parameter(th.zeros(1, device=self.device)))
        return q_net

    def q_values(self, obs: PyTorchObs, target: bool = False, average: bool = False) -> th.Tensor:
        """Q(s, .) of the online (or target, or averaged) network, squashed when a TV bound is set.

        :param obs: preprocessed-ready observation tensor(s), (batch, *obs_shape)
        :param target: use the target network
        :param average: use the averaged network (the online one when there is none)
        :return: (batch, n_actions)
        """
        network = self.q_net_target if target else self.q_net
        if average and self.q_net_average is not None:
            network = self.q_net_average
        q = network(obs)
        if math.isinf(self.q_bound):
            return q
        return self.q_bound * th.tanh(q / self.q_bound)

    def _predict(self, obs: PyTorchObs, deterministic: bool = True) -> th.Tensor:
        q = self.q_values(obs, average=True)
        if deterministic:
            return q.argmax(dim=1)
        return th.distributions.Categorical(logits=q / self.temperature).sample()

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(
            temperature=float(self.temperature),
            q_bound=self.q_bound,
            averaged_acting=self.averaged_acting,
            learned_terminal_value=self.learned_terminal_value,
            q_layer_norm=self.q_layer_norm,
        )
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


class _SACOptions:
    """SAC's policy plus three options: acting with a Polyak-averaged actor, a learned value of absorbing states, and
    layer normalisation in the critics.

    All are off by default, and the policy is then SAC's own.

    :param averaged_acting: act with ``actor_average``, a Polyak average of the actor that the algorithm keeps
        (``averaged_policy_tau``)
    :param learned_terminal_value: give each critic (and its target) ``terminal_value``, ``(n_critics,)`` learned
        values of the absorbing state after a termination (``terminal_value="learned"``)
    :param q_layer_norm: ``LayerNorm`` after each hidden layer of every critic and its target (:func:`layer_normed_mlp`;
        the actor is SAC's)
    """

    actor: Actor
    actor_average: Actor | None
    critic_kwargs: dict[str, Any]

    def __init__(
        self,
        *args: Any,
        averaged_acting: bool = False,
        learned_terminal_value: bool = False,
        q_layer_norm: bool = False,
        **kwargs: Any,
    ):
        # Read by make_critic, which the parent's constructor calls
        self.learned_terminal_value = learned_terminal_value
        self.q_layer_norm = q_layer_norm
        super().__init__(*args, **kwargs)  # type: ignore[call-arg]
        self.averaged_acting = averaged_acting
        self.actor_average = None
        if averaged_acting:
            self.actor_average = self.make_actor()  # type: ignore[attr-defined]
            self.actor_average.load_state_dict(self.actor.state_dict())
            self.actor_average.set_training_mode(False)
            self.actor_average.requires_grad_(False)

    def make_critic(self, features_extractor: BaseFeaturesExtractor | None = None) -> ContinuousCritic:
        critic = super().make_critic(features_extractor)  # type: ignore[misc]
        if self.q_layer_norm:
            input_dim = critic.q_networks[0][0].in_features  # features and actions, as SB3 built them
            for idx in range(critic.n_critics):
                q_net = layer_normed_mlp(input_dim, 1, self.critic_kwargs["net_arch"], self.critic_kwargs["activation_fn"]).to(
                    critic.device
                )
                critic.add_module(f"qf{idx}", q_net)  # replaces SB3's module of the same name
                critic.q_networks[idx] = q_net
        if self.learned_terminal_value:
            n_critics = int(self.critic_kwargs["n_critics"])
            critic.register_parameter("absorbing_reward", nn.Parameter(th.zeros(n_critics, device=critic.device)))
        return critic

    def _predict(self, observation: PyTorchObs, deterministic: bool = False) -> th.Tensor:
        actor = self.actor_average if self.actor_average is not None else self.actor
        return actor(observation, deterministic)

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()  # type: ignore[misc]
        data.update(
            averaged_acting=self.averaged_acting,
            learned_terminal_value=self.learned_terminal_value,
            q_layer_norm=self.q_layer_norm,
        )
        return data


class IQSACPolicy(_SACOptions, SACMlpPolicy):
    """SB3's SAC ``MlpPolicy`` with IQ-Learn's options (see :class:`_SACOptions`)."""


class IQSACCnnPolicy(_SACOptions, SACCnnPolicy):
    """SB3's SAC ``CnnPolicy`` with IQ-Learn's options."""


class IQSACMultiInputPolicy(_SACOptions, SACMultiInputPolicy):
    """SB3's SAC ``MultiInputPolicy`` with IQ-Learn's options."""


SAC_POLICY_ALIASES: dict[str, type] = {
    "MlpPolicy": IQSACPolicy,
    "CnnPolicy": IQSACCnnPolicy,
    "MultiInputPolicy": IQSACMultiInputPolicy,
}
