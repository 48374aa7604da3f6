"""The baselines of the benchmark grid, on the same demos, networks and budget as IQ-Learn: BC, and GAIL via imitation.

- **Behavioural cloning** (:class:`BC`): discrete actions, the same MLP as IQ-Learn's Q-network trained with
  cross-entropy (the classifier that IQ-Learn's offline objective reduces to without its chi^2 term, Eq. 12);
  continuous actions, SB3's SAC actor (the network IQ-Learn's SAC-style variant acts with) trained by maximum
  likelihood of the expert's actions, acting with its mean. Adam, IQ-Learn's learning rate and batch size, as many
  gradient steps as IQ-Learn takes in the same cell.
- **GAIL** (:func:`train_gail`), through the ``imitation`` library when it imports (``pip install --no-deps
  imitation``: its pins ask for an older SB3, but its GAIL runs beside SB3 2.9). PPO generator with IQ-Learn's network
  sizes, the same env-step budget.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.torch_layers import create_mlp
from stable_baselines3.sac.policies import SACPolicy

from sb3_iq import ExpertData

#: Expert Box actions are kept this far inside (-1, 1), where the squashed Gaussian's log-likelihood is finite.
ACTION_MARGIN = 1e-4


class BC:
    """Behavioural cloning with SB3's ``predict`` protocol, so that ``evaluate_policy`` scores it.

    :param observation_space: the env's observation space (flat ``Box``)
    :param action_space: ``Discrete`` or ``Box``
    :param net_arch: hidden layers (IQ-Learn's: 64 x 64 ELU discrete, 256 x 256 ReLU continuous)
    :param activation_fn: activation of the discrete network (the continuous actor is SAC's, ReLU)
    :param learning_rate: Adam's step size
    :param seed: seed of the initialisation and of the batches
    :param weight_decay: Adam's L2 penalty (0: none, the plain baseline)
    """

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        net_arch: list[int],
        activation_fn: type[th.nn.Module],
        learning_rate: float,
        seed: int,
        weight_decay: float = 0.0,
    ) -> None:
        th.manual_seed(seed)
        self.action_space = action_space
        self.rng = np.random.default_rng(seed)
        obs_dim = int(np.prod(observation_space.shape))  # type: ignore[arg-type]
        if isinstance(action_space, spaces.Discrete):
            self.net: th.nn.Module = th.nn.Sequential(*create_mlp(obs_dim, int(action_space.n), net_arch, activation_fn))
            self.policy: SACPolicy | None = None
        else:
            self.policy = SACPolicy(observation_space, action_space, lambda _: learning_rate, net_arch=net_arch)
            self.net = self.policy.actor
        self.optimizer = th.optim.Adam(self.net.parameters(), lr=learning_rate, weight_decay=weight_decay)

    def _targets(self, demos: ExpertData) -> tuple[th.Tensor, th.Tensor]:
        obs = th.as_tensor(np.array(demos.obs), dtype=th.float32).flatten(1)  # (N, obs_dim)
        if isinstance(self.action_space, spaces.Discrete):
            return obs, th.as_tensor(np.array(demos.acts)).long().flatten()  # (N,)
        assert self.policy is not None
        scaled = self.policy.scale_action(np.array(demos.acts, dtype=np.float32).reshape(len(demos), -1))
        return obs, th.as_tensor(np.clip(scaled, -1 + ACTION_MARGIN, 1 - ACTION_MARGIN), dtype=th.float32)

    def loss(self, obs: th.Tensor, actions: th.Tensor) -> th.Tensor:
        """Cross-entropy (discrete) or negative log-likelihood under SAC's squashed Gaussian (continuous)."""
        if isinstance(self.action_space, spaces.Discrete):
            return th.nn.functional.cross_entropy(self.net(obs), actions)
        assert self.policy is not None
        actor = self.policy.actor
        mean, log_std, kwargs = actor.get_action_dist_params(obs)
        return -actor.action_dist.proba_distribution(mean, log_std, **kwargs).log_prob(actions).mean()

    def learn(
        self, demos: ExpertData, gradient_steps: int, batch_size: int, callback: Callable[[int], None] | None = None
    ) -> BC:
        """``gradient_steps`` Adam steps on batches drawn with replacement; ``callback(step)`` after each."""
        obs, actions = self._targets(demos)
        for step in range(1, gradient_steps + 1):
            rows = th.as_tensor(self.rng.integers(0, len(obs), batch_size))
            loss = self.loss(obs[rows], actions[rows])
            self.optimizer.zero_grad()
            loss.backward()
            self.optimizer.step()
            if callback is not None:
                callback(step)
        return self

    def predict(
        self, observation: np.ndarray, state: Any = None, episode_start: Any = None, deterministic: bool = True
    ) -> tuple[np.ndarray, Any]:
        obs = th.as_tensor(np.asarray(observation), dtype=th.float32).flatten(1)
        with th.no_grad():
            if isinstance(self.action_space, spaces.Discrete):
                return self.net(obs).argmax(dim=1).numpy(), state
            assert self.policy is not None
            scaled = self.policy.actor(obs, deterministic=True).numpy()
        return self.policy.unscale_action(scaled), state


def imitation_available() -> bool:
    """Whether the ``imitation`` library's GAIL imports here."""
    try:
        import imitation.algorithms.adversarial.gail  # noqa: F401
    except Exception:  # ImportError, or an incompatibility at import time
        return False
    return True


def to_imitation_transitions(demos: ExpertData) -> Any:
    """The demos as ``imitation.data.types.Transitions`` (``dones`` on true terminations only)."""
    from imitation.data.types import Transitions

    return Transitions(
        obs=np.array(demos.obs),
        acts=np.array(demos.acts),
        infos=np.array([{}] * len(demos)),
        next_obs=np.array(demos.next_obs),
        dones=np.array(demos.terminated),
    )


def train_gail(
    env_id: str,
    demos: ExpertData,
    total_timesteps: int,
    net_arch: list[int],
    batch_size: int,
    seed: int,
    callback: Callable[[Any, int], None] | None = None,
) -> Any:
    """Train GAIL (imitation's, PPO generator) for ``total_timesteps`` env steps; return the generator.

    Its discriminator's demo batches have ``batch_size`` transitions, or all the demos' transitions if there are fewer.

    ``callback(generator, env_steps)`` is called after every round (one PPO rollout and its discriminator updates).
    """
    from imitation.algorithms.adversarial.gail import GAIL
    from imitation.rewards.reward_nets import BasicRewardNet
    from imitation.util.networks import RunningNorm
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env

    venv = make_vec_env(env_id, n_envs=4, seed=seed)
    n_steps = max(16, min(512, total_timesteps // 4))  # a round is 4 x n_steps env steps; tiny budgets get short rounds
    generator = PPO(
        "MlpPolicy", venv, n_steps=n_steps, batch_size=64, seed=seed, policy_kwargs=dict(net_arch=net_arch), verbose=0
    )
    reward_net = BasicRewardNet(
        venv.observation_space, venv.action_space, hid_sizes=tuple(net_arch), normalize_input_layer=RunningNorm
    )
    transitions = to_imitation_transitions(demos)
    trainer = GAIL(
        demonstrations=transitions,
        # imitation draws whole demo batches without replacement: a demo shorter than the batch (155 transitions of
        # MountainCarContinuous against 256) is used whole in each discriminator batch
        demo_batch_size=min(batch_size, len(transitions)),
        gen_replay_buffer_capacity=4 * n_steps,
        n_disc_updates_per_round=4,
        venv=venv,
        gen_algo=generator,
        reward_net=reward_net,
        allow_variable_horizon=True,
        log_dir="logs/gail",
    )
    round_steps = trainer.gen_train_timesteps
    trainer.train(total_timesteps, callback=None if callback is None else lambda r: callback(generator, (r + 1) * round_steps))
    return generator


def random_return(env_id: str, n_episodes: int, seed: int) -> float:
    """Mean return of the uniform random policy (score 0 of the normalised score)."""
    return _mean_return(env_id, n_episodes, seed, lambda space: space.sample())


def zero_action_return(env_id: str, n_episodes: int, seed: int) -> float:
    """Mean return of always taking the zero action of a Box action space, from the same reset seeds as
    :func:`random_return`: a reference where the random policy's return is mostly the cost of its actions."""
    return _mean_return(env_id, n_episodes, seed, lambda space: np.zeros(space.shape, dtype=space.dtype))


def _mean_return(env_id: str, n_episodes: int, seed: int, act: Callable[[Any], Any]) -> float:
    env = gym.make(env_id)
    env.action_space.seed(seed)
    returns = []
    for episode in range(n_episodes):
        env.reset(seed=seed + episode)
        total, done = 0.0, False
        while not done:
            _, reward, terminated, truncated, _ = env.step(act(env.action_space))
            total += float(reward)
            done = terminated or truncated
        returns.append(total)
    env.close()
    return float(np.mean(returns))


if __name__ == "__main__":
    import argparse

    parser = argparse.ArgumentParser(description="Reference returns of an env: the uniform random and zero-action policies.")
    parser.add_argument("env_id")
    parser.add_argument("--episodes", type=int, default=50)
    parser.add_argument("--seed", type=int, default=20_000, help="reset seeds seed, seed + 1, ... (the grid's)")
    args = parser.parse_args()
    print(f"{args.env_id}: random {random_return(args.env_id, args.episodes, args.seed):.1f}", end="")
    if isinstance(gym.make(args.env_id).action_space, spaces.Box):
        print(f", zero actions {zero_action_return(args.env_id, args.episodes, args.seed):.1f}", end="")
    print(f" ({args.episodes} episodes)")


__all__ = ["BC", "imitation_available", "random_return", "to_imitation_transitions", "train_gail", "zero_action_return"]
