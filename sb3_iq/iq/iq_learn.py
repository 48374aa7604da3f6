"""IQ-Learn: Inverse soft-Q Learning for Imitation, on Stable-Baselines3's off-policy machinery.

Implemented from the equations of Garg et al. (NeurIPS 2021, https://arxiv.org/abs/2106.12142); the
objective's terms live in :mod:`sb3_iq.iq.losses` with their equation numbers.
"""

from __future__ import annotations

import dataclasses
import math
import pathlib
import sys
import time
from collections import deque
from collections.abc import Sequence
from typing import Any, ClassVar, NamedTuple, TypeVar

import gymnasium as gym
import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common import utils
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.callbacks import BaseCallback, CallbackList, ConvertCallback, ProgressBarCallback
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.policies import BasePolicy, ContinuousCritic
from stable_baselines3.common.preprocessing import is_image_space
from stable_baselines3.common.save_util import load_from_zip_file
from stable_baselines3.common.type_aliases import GymEnv, MaybeCallback, PyTorchObs, Schedule
from stable_baselines3.common.utils import FloatSchedule, get_parameters_by_name, polyak_update, update_learning_rate
from stable_baselines3.sac.policies import Actor, SACPolicy

from sb3_iq.data import ExpertData
from sb3_iq.iq import losses
from sb3_iq.iq.buffers import ExpertDictReplayBuffer, ExpertReplayBuffer, make_expert_buffer
from sb3_iq.iq.policies import SAC_POLICY_ALIASES, SOFT_Q_POLICY_ALIASES, SoftQPolicy
from sb3_iq.paths import resolve_path

SelfIQLearn = TypeVar("SelfIQLearn", bound="IQLearn")

#: What ``expert_data=`` accepts: a file path, an :class:`ExpertData`, or imitation-style trajectories.
ExpertDataLike = str | pathlib.Path | ExpertData | Sequence[Any]


class _Batch(NamedTuple):
    """Expert and agent samples of one gradient step, concatenated along the batch axis (expert first)."""

    observations: PyTorchObs  # (2B or B, *obs_shape)
    actions: th.Tensor  # (2B or B, action_dim)
    next_observations: PyTorchObs
    terminated: th.Tensor  # (2B or B,)
    n_expert: int


def _cat_obs(first: PyTorchObs, second: PyTorchObs) -> PyTorchObs:
    if isinstance(first, dict):
        assert isinstance(second, dict)
        return {key: th.cat([first[key], second[key]], dim=0) for key in first}
    assert isinstance(second, th.Tensor)
    return th.cat([first, second], dim=0)


def _split_obs(obs: PyTorchObs, size: int) -> tuple[PyTorchObs, PyTorchObs]:
    if isinstance(obs, dict):
        parts = {key: value.split(size, dim=0) for key, value in obs.items()}
        return {key: value[0] for key, value in parts.items()}, {key: value[1] for key, value in parts.items()}
    head, tail = obs.split(size, dim=0)
    return head, tail


def _batch_size_of(obs: PyTorchObs) -> int:
    return next(iter(obs.values())).shape[0] if isinstance(obs, dict) else obs.shape[0]


def load_expert_data(
    expert_data: ExpertDataLike, n_trajectories: int | None = None, subsample: int = 1, seed: int = 0, jitter: bool = False
) -> ExpertData:
    """Turn whatever ``expert_data=`` was given into an :class:`ExpertData`.

    :param expert_data: a path to a demo file, an :class:`ExpertData`, or imitation-style trajectories
    :param n_trajectories: keep this many whole trajectories, chosen at random by ``seed`` (None: all)
    :param subsample: keep every ``subsample``-th transition of each trajectory
    :param seed: seed of the trajectory choice (and of the jittered subsampling)
    :param jitter: keep a random transition in each window of ``subsample`` instead of its first
    :return: the selected demonstrations
    """
    data = _select_expert_data(expert_data, n_trajectories, seed)
    if subsample != 1:
        data = data.subsample(subsample, jitter=jitter, seed=seed)
    return data


def _select_expert_data(expert_data: ExpertDataLike, n_trajectories: int | None, seed: int) -> ExpertData:
    """:func:`load_expert_data` without the subsampling: the chosen whole trajectories."""
    if isinstance(expert_data, str | pathlib.Path):
        return ExpertData.load(resolve_path(expert_data), n_trajectories=n_trajectories, seed=seed)
    if isinstance(expert_data, ExpertData):
        data = expert_data
    elif isinstance(expert_data, Sequence) and len(expert_data) > 0 and hasattr(expert_data[0], "acts"):
        data = ExpertData.from_trajectories(expert_data)
    else:
        raise ValueError(
            f"expert_data must be a path, an ExpertData or a sequence of trajectories, got {type(expert_data).__name__}"
        )
    if n_trajectories is not None:
        data = data.select_trajectories(n_trajectories, seed=seed)
    return data


def _spaces_from(
    env: GymEnv | str | None,
    expert_data: ExpertDataLike | None,
    observation_space: spaces.Space | None,
    action_space: spaces.Space | None,
) -> tuple[spaces.Space, spaces.Space]:
    """The observation and action spaces, from the env, the explicit spaces, or the demo's ``env_id``."""
    if env is not None:
        if isinstance(env, str):
            probe = gym.make(env)
            try:
                return probe.observation_space, probe.action_space
            finally:
                probe.close()
        return env.observation_space, env.action_space
    if observation_space is not None and action_space is not None:
        return observation_space, action_space
    env_id = None
    if expert_data is not None:
        data = expert_data if isinstance(expert_data, ExpertData) else load_expert_data(expert_data)
        env_id = data.metadata.get("env_id")
    if env_id is None:
        raise ValueError(
            "IQLearn needs the observation and action spaces: pass an env, or observation_space= and action_space=, "
            "or expert data whose metadata names its env_id"
        )
    probe = gym.make(env_id)
    try:
        return probe.observation_space, probe.action_space
    finally:
        probe.close()


def _channel_first_like(data: ExpertData, observation_space: spaces.Space) -> ExpertData:
    """Transpose channel-last image demos when SB3 has wrapped the env in ``VecTransposeImage``.

    Demos are recorded from the env as it is (H, W, C); SB3 feeds CNN policies channel-first frames.
    """

    def transpose(obs: np.ndarray, space: spaces.Space) -> np.ndarray:
        shape = space.shape or ()
        channel_last = obs.ndim == 4 and len(shape) == 3 and obs.shape[1:] == (shape[1], shape[2], shape[0])
        if is_image_space(space, check_channels=False) and obs.shape[1:] != shape and channel_last:
            return np.transpose(obs, (0, 3, 1, 2))  # (N, H, W, C) -> (N, C, H, W)
        return obs

    obs: np.ndarray | dict[str, np.ndarray]
    next_obs: np.ndarray | dict[str, np.ndarray]
    if isinstance(observation_space, spaces.Dict):
        assert isinstance(data.obs, dict) and isinstance(data.next_obs, dict)
        obs = {key: transpose(value, observation_space[key]) for key, value in data.obs.items()}
        next_obs = {key: transpose(value, observation_space[key]) for key, value in data.next_obs.items()}
        changed = any(obs[key] is not data.obs[key] for key in obs)
    else:
        assert isinstance(data.obs, np.ndarray) and isinstance(data.next_obs, np.ndarray)
        obs, next_obs = transpose(data.obs, observation_space), transpose(data.next_obs, observation_space)
        changed = obs is not data.obs
    return dataclasses.replace(data, obs=obs, next_obs=next_obs) if changed else data


class NonFiniteLossError(ValueError):
    """A loss term became NaN or infinite (a ``ValueError``, so that RL Zoo's Optuna objective prunes the trial)."""


class _OfflineProgressBar(ProgressBarCallback):
    """SB3's progress bar counting gradient steps (it counts ``num_envs`` env steps per call otherwise)."""

    def _on_step(self) -> bool:
        self.pbar.update(1)
        return True


class IQLearn(OffPolicyAlgorithm):
    """
    IQ-Learn: Inverse soft-Q Learning for Imitation (Garg et al., NeurIPS 2021).

    Paper: https://arxiv.org/abs/2106.12142. One Q-function stands for both the reward and the policy:
    the critic maximises Eq. 9, ``E_{rho_E}[phi(Q(s,a) - gamma V(s'))] - (1 - gamma) E_{p0}[V(s0)]``,
    and the implicit reward ``r = Q(s,a) - gamma V(s')`` (Eq. 11) is recovered with :meth:`recover_reward`.
    ``IQLearn(...)`` returns the variant that fits the action space:

    - ``Discrete``: :class:`IQLearnSoftQ`, soft-Q learning on SB3's DQN Q-network,
      ``V(s) = alpha logsumexp(Q(s,.)/alpha)``, ``pi = softmax(Q/alpha)`` (no epsilon-greedy);
    - ``Box``: :class:`IQLearnSAC`, SB3's SAC actor and critics, ``V(s) = Q(s,a) - alpha log pi(a|s)``,
      the actor taking the SAC step towards ``exp(Q/alpha)`` (Lemma A.4).

    Defaults left as ``None`` are filled per variant from the authors' reported settings (Appendix D):
    soft-Q: critic lr 1e-4, batch 32 per source, hard target copy every 4 updates online, none offline;
    SAC-style: critic and actor lr 3e-4 (the authors use 3e-5 for the actor on harder tasks), batch 256 per
    source, soft targets with tau 0.005.
    Both: fixed temperature 0.01, chi^2 divergence with alpha_chi 0.5, value term "mixture" and chi^2
    on expert and agent samples online, "expert" and chi^2 on expert samples offline.

    :param policy: the policy model to use (``MlpPolicy``, ``CnnPolicy``, ``MultiInputPolicy``, or a class)
    :param env: the environment to learn from (if registered in Gym, can be str); offline it is only used for
        evaluation and may be ``None`` when ``observation_space`` and ``action_space`` are given or the expert
        data names its ``env_id``
    :param expert_data: the demonstrations: a path to a demo file, an :class:`~sb3_iq.data.ExpertData`, or
        imitation-style trajectories. Optional so that a saved model can be loaded without it; training needs it
    :param online: interact with ``env`` (online imitation) or learn from the demonstrations alone (offline).
        Offline, ``total_timesteps`` of :meth:`learn` counts gradient steps and the env is never stepped
    :param learning_rate: learning rate of the critic (Q-network), constant or a schedule of the progress
        remaining (from 1 to 0)
    :param actor_learning_rate: learning rate of the actor (SAC-style variant only)
    :param buffer_size: size of the agent's replay buffer (online only; allocated when training starts)
    :param learning_starts: env steps of uniformly random actions before the first update (online)
    :param batch_size: minibatch size *per source*: each update samples this many expert and (online) this
        many agent transitions
    :param tau: the soft update coefficient of the target network (1 for a hard copy)
    :param gamma: the discount factor
    :param train_freq: update the model every ``train_freq`` steps, or ``(n, "episode")`` (online)
    :param gradient_steps: gradient steps after each rollout (online; -1: as many as env steps collected)
    :param action_noise: action noise for exploration (SAC-style variant, online)
    :param replay_buffer_class: replay buffer class of the agent's transitions (default: SB3's)
    :param replay_buffer_kwargs: keyword arguments of the replay buffer
    :param optimize_memory_usage: SB3's memory-efficient replay buffer
    :param n_expert_trajectories: when ``expert_data`` is a file or needs selecting: keep this many whole
        trajectories, chosen by ``seed`` (None: all)
    :param expert_subsample: keep every ``expert_subsample``-th transition of each expert trajectory
    :param expert_subsample_jitter: keep one transition drawn at random (by ``seed``) in each window of
        ``expert_subsample`` instead of the first: not phase-locked to an expert whose actions cycle (see
        :meth:`sb3_iq.data.ExpertData.subsample`)
    :param ent_coef: entropy temperature alpha, or ``"auto"`` / ``"auto_<init>"`` to learn it towards
        ``target_entropy`` (the authors found a learned temperature unstable: fixed is the default)
    :param target_entropy: entropy kept when ``ent_coef`` is learned; ``"auto"`` is -dim(A) for Box
        actions and 0.5 log|A| for discrete ones
    :param divergence: the statistical distance (``phi``): ``chi2``, ``tv``, ``w1``, ``hellinger``, ``js``,
        ``kl`` (forward), ``reverse_kl`` (unbiased, Appendix C.3) or ``reverse_kl_dv`` (Donsker-Varadhan)
    :param alpha_chi: the chi^2 scale alpha (Appendix B.1): regulariser r^2 / (4 alpha)
    :param value_term: estimator of ``(1 - gamma) E_{p0}[V(s0)]``: ``"mixture"`` (half agent, half expert
        transitions), ``"expert"`` (expert transitions), ``"v0"`` (the expert trajectories' initial states,
        taken before any subsampling) or ``"v0_expert"`` ((1 - gamma) times the mean V over the expert batch's
        states, standing in for the initial states as the authors' code does for its "v0")
    :param chi2_on_agent: apply the chi^2 regulariser to the agent's samples as well as the expert's
        (Appendix D.1.2, F.1.1); only meaningful online with ``divergence="chi2"``
    :param use_target_network: compute V(s') with a target network (without one, V(s') is part of the
        objective's gradient, as in Eq. 9)
    :param target_update_interval: update the target network every this many gradient steps
    :param lambda_gp: weight of the gradient penalty of the W1 distance
    :param observation_space: the observation space when no env is given (offline)
    :param action_space: the action space when no env is given (offline)
    :param stats_window_size: window size of the rollout logging
    :param tensorboard_log: the log location for tensorboard (if None, no logging)
    :param policy_kwargs: additional arguments passed to the policy on creation
    :param verbose: 0 no output, 1 info messages, 2 debug messages
    :param seed: seed of the pseudo random generators (also chooses the expert trajectories)
    :param device: device (cpu, cuda, ...) on which the code should be run
    :param _init_setup_model: whether or not to build the network at the creation of the instance
    """

    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = {}
    #: Values used for the arguments left as ``None``, per variant.
    variant_defaults: ClassVar[dict[str, Any]] = {}

    expert_buffer: ExpertReplayBuffer | ExpertDictReplayBuffer | None

    def __new__(cls, policy: Any = None, env: GymEnv | str | None = None, *args: Any, **kwargs: Any) -> IQLearn:
        if cls is IQLearn:
            _, action_space = _spaces_from(
                env, kwargs.get("expert_data"), kwargs.get("observation_space"), kwargs.get("action_space")
            )
            cls = _variant_for(action_space)
        return super().__new__(cls)

    def __init__(
        self,
        policy: str | type[BasePolicy],
        env: GymEnv | str | None,
        expert_data: ExpertDataLike | None = None,
        online: bool = True,
        learning_rate: float | Schedule | None = None,
        actor_learning_rate: float | Schedule | None = None,
        buffer_size: int = 1_000_000,
        learning_starts: int = 1000,
        batch_size: int | None = None,
        tau: float | None = None,
        gamma: float = 0.99,
        train_freq: int | tuple[int, str] = 1,
        gradient_steps: int = 1,
        action_noise: Any = None,
        replay_buffer_class: type[ReplayBuffer] | None = None,
        replay_buffer_kwargs: dict[str, Any] | None = None,
        optimize_memory_usage: bool = False,
        n_expert_trajectories: int | None = None,
        expert_subsample: int = 1,
        expert_subsample_jitter: bool = False,
        ent_coef: str | float = 0.01,
        target_entropy: str | float = "auto",
        divergence: str = "chi2",
        alpha_chi: float = 0.5,
        value_term: str | None = None,
        chi2_on_agent: bool | None = None,
        use_target_network: bool | None = None,
        target_update_interval: int | None = None,
        lambda_gp: float = 10.0,
        observation_space: spaces.Space | None = None,
        action_space: spaces.Space | None = None,
        stats_window_size: int = 100,
        tensorboard_log: str | None = None,
        policy_kwargs: dict[str, Any] | None = None,
        verbose: int = 0,
        seed: int | None = None,
        device: th.device | str = "auto",
        _init_setup_model: bool = True,
    ) -> None:
        defaults = self.variant_defaults
        self.online = online
        super().__init__(
            policy,
            env,  # type: ignore[arg-type]
            learning_rate if learning_rate is not None else defaults["learning_rate"],
            buffer_size,
            learning_starts,
            batch_size if batch_size is not None else defaults["batch_size"],
            tau if tau is not None else defaults["tau"],
            gamma,
            train_freq,
            gradient_steps,
            action_noise=action_noise,
            replay_buffer_class=replay_buffer_class,
            replay_buffer_kwargs=replay_buffer_kwargs,
            optimize_memory_usage=optimize_memory_usage,
            policy_kwargs=policy_kwargs,
            stats_window_size=stats_window_size,
            tensorboard_log=tensorboard_log,
            verbose=verbose,
            device=device,
            seed=seed,
            sde_support=False,
            support_multi_env=True,
            supported_action_spaces=(defaults["action_space_class"],),
        )
        if env is None and not _init_setup_model and observation_space is None:
            pass  # loading: the spaces come from the saved model
        elif env is None:
            self.observation_space, self.action_space = _spaces_from(None, expert_data, observation_space, action_space)
            self.n_envs = 1
        self.actor_learning_rate = (
            actor_learning_rate if actor_learning_rate is not None else defaults.get("actor_learning_rate")
        )
        self.expert_data = expert_data
        self.n_expert_trajectories = n_expert_trajectories
        self.expert_subsample = expert_subsample
        self.expert_subsample_jitter = expert_subsample_jitter
        self.ent_coef = ent_coef
        self.target_entropy = target_entropy
        self.divergence = divergence
        self.alpha_chi = alpha_chi
        self.value_term = value_term if value_term is not None else ("mixture" if online else "expert")
        self.chi2_on_agent = chi2_on_agent if chi2_on_agent is not None else online
        if use_target_network is None:
            use_target_network = defaults["use_target_network"]
        self.use_target_network = online if use_target_network is None else use_target_network
        self.target_update_interval = (
            target_update_interval if target_update_interval is not None else defaults["target_update_interval"]
        )
        self.lambda_gp = lambda_gp
        self.expert_buffer = None
        self._train_history: dict[str, list[float]] = {}
        self.log_ent_coef: th.Tensor | None = None
        self.ent_coef_optimizer: th.optim.Adam | None = None
        self._validate_options()
        if _init_setup_model:
            self._setup_model()

    # ------------------------------------------------------------------ set-up
    def _validate_options(self) -> None:
        if self.divergence not in losses.DIVERGENCES:
            raise ValueError(f"divergence={self.divergence!r} is not one of {losses.DIVERGENCES}")
        if self.value_term not in losses.VALUE_TERMS:
            raise ValueError(f"value_term={self.value_term!r} is not one of {losses.VALUE_TERMS}")
        if self.value_term == "mixture" and not self.online:
            raise ValueError("value_term='mixture' needs agent samples: use 'expert' or 'v0' offline")
        if self.alpha_chi <= 0:
            raise ValueError(f"alpha_chi must be > 0, got {self.alpha_chi}")
        if self.target_update_interval < 1:
            raise ValueError(f"target_update_interval must be >= 1, got {self.target_update_interval}")
        if isinstance(self.ent_coef, str) and not self.ent_coef.startswith("auto"):
            raise ValueError(f"ent_coef must be a positive float, 'auto' or 'auto_<init>', got {self.ent_coef!r}")
        if not isinstance(self.ent_coef, str) and float(self.ent_coef) <= 0:
            raise ValueError(f"ent_coef must be > 0, got {self.ent_coef}")

    def _setup_model(self) -> None:
        if self.divergence == "w1" and (
            not isinstance(self.observation_space, spaces.Box) or is_image_space(self.observation_space)
        ):
            raise ValueError('divergence="w1" needs flat Box observations for its gradient penalty')
        # A copy: SB3 keeps the dict the user passed, which must not change under them.
        self.policy_kwargs = {**self.policy_kwargs, **self._variant_policy_kwargs()}
        # The agent's replay buffer is allocated when online training starts, not here: a model loaded
        # for inference (RL Zoo's enjoy, record_video) must not allocate a million transitions.
        allocated = self.replay_buffer
        self.replay_buffer = allocated if allocated is not None else _NOT_ALLOCATED  # type: ignore[assignment]
        super()._setup_model()
        self.replay_buffer = allocated
        self._setup_temperature()
        self._create_aliases()
        if isinstance(self.actor_learning_rate, float | int) or callable(self.actor_learning_rate):
            self.actor_lr_schedule: Schedule | None = FloatSchedule(self.actor_learning_rate)
        else:
            self.actor_lr_schedule = None
        if self.expert_data is not None:
            self.set_expert_data(self.expert_data)

    def _variant_policy_kwargs(self) -> dict[str, Any]:
        return {}

    def _create_aliases(self) -> None:
        pass

    def _initial_temperature(self) -> float:
        """alpha at the start: ``ent_coef`` itself, or ``<init>`` of ``"auto_<init>"`` (1 for plain ``"auto"``, as SAC)."""
        if isinstance(self.ent_coef, str):
            return float(self.ent_coef.split("_")[1]) if "_" in self.ent_coef else 1.0
        return float(self.ent_coef)

    def _setup_temperature(self) -> None:
        """Fixed temperature, or SAC's learned one (Haarnoja et al. 2018b) optimised on log alpha."""
        if isinstance(self.ent_coef, str):
            init_value = self._initial_temperature()
            if init_value <= 0:
                raise ValueError(f"The initial value of ent_coef must be > 0, got {self.ent_coef!r}")
            if self.log_ent_coef is None:
                self.log_ent_coef = th.log(th.full((1,), init_value, device=self.device)).requires_grad_(True)
            self.ent_coef_optimizer = th.optim.Adam([self.log_ent_coef], lr=self.lr_schedule(1))
        else:
            self.ent_coef_tensor = th.tensor(float(self.ent_coef), device=self.device)
        if self.target_entropy == "auto":
            self.target_entropy = self._auto_target_entropy()
        self.target_entropy = float(self.target_entropy)

    def _auto_target_entropy(self) -> float:
        raise NotImplementedError

    def _current_temperature(self) -> th.Tensor:
        if self.log_ent_coef is not None:
            return th.exp(self.log_ent_coef.detach()).squeeze()
        return self.ent_coef_tensor

    def _allocate_replay_buffer(self) -> None:
        if self.replay_buffer is not None:
            return
        assert self.replay_buffer_class is not None
        self.replay_buffer = self.replay_buffer_class(
            self.buffer_size,
            self.observation_space,
            self.action_space,
            device=self.device,
            n_envs=self.n_envs,
            optimize_memory_usage=self.optimize_memory_usage,
            **self.replay_buffer_kwargs,
        )

    def set_expert_data(self, expert_data: ExpertDataLike) -> None:
        """Give (or replace) the demonstrations, e.g. after :meth:`load` to go on training.

        :param expert_data: a path to a demo file, an :class:`~sb3_iq.data.ExpertData`, or imitation-style
            trajectories; ``n_expert_trajectories`` and ``expert_subsample`` apply
        """
        seed = self.seed if self.seed is not None else 0
        selected = _select_expert_data(expert_data, self.n_expert_trajectories, seed)
        selected = _channel_first_like(selected, self.observation_space)
        data = selected
        if self.expert_subsample != 1:
            jitter = getattr(self, "expert_subsample_jitter", False)  # absent from models saved by sb3-iq 0.1.0
            data = selected.subsample(self.expert_subsample, jitter=jitter, seed=seed)
        self.expert_data = expert_data
        # "v0" needs the trajectories' true first states, which a jittered subsample need not keep.
        self.expert_buffer = make_expert_buffer(
            data, self.observation_space, self.action_space, device=self.device, initial_obs=selected.initial_obs
        )

    def _excluded_save_params(self) -> list[str]:
        # The demonstrations are data, not model: they are not pickled into the zip.
        excluded = [
            "expert_data",
            "expert_buffer",
            "_train_history",
            "actor",
            "critic",
            "critic_target",
            "q_net",
            "q_net_target",
        ]
        return [*super()._excluded_save_params(), *excluded]

    # ------------------------------------------------------------------ learning
    def learn(
        self: SelfIQLearn,
        total_timesteps: int,
        callback: MaybeCallback = None,
        log_interval: int = 4,
        tb_log_name: str = "IQLearn",
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> SelfIQLearn:
        """Train: online, ``total_timesteps`` env steps; offline, ``total_timesteps`` gradient steps.

        Offline, callbacks are called once per gradient step (``num_timesteps`` counts gradient steps), so
        that ``EvalCallback`` and ``CheckpointCallback`` frequencies are in gradient steps; ``log_interval``
        is then in gradient steps too (default 1000).
        """
        if self.expert_buffer is None:
            raise ValueError("IQLearn needs expert demonstrations to train: pass expert_data=... or call set_expert_data()")
        if self.online:
            if self.env is None:
                raise ValueError("Online IQLearn needs an env: pass one, or use online=False to learn from the demos alone")
            self._allocate_replay_buffer()
            return super().learn(total_timesteps, callback, log_interval, tb_log_name, reset_num_timesteps, progress_bar)
        return self._learn_offline(total_timesteps, callback, log_interval, tb_log_name, reset_num_timesteps, progress_bar)

    def _learn_offline(
        self: SelfIQLearn,
        total_timesteps: int,
        callback: MaybeCallback,
        log_interval: int,
        tb_log_name: str,
        reset_num_timesteps: bool,
        progress_bar: bool,
    ) -> SelfIQLearn:
        # SB3's _setup_learn resets the env to start collecting; offline there is nothing to collect, and
        # possibly no env at all, so the counters, logger and callbacks are set up here instead.
        self.start_time = time.time_ns()
        if self.ep_info_buffer is None or reset_num_timesteps:
            self.ep_info_buffer = deque(maxlen=self._stats_window_size)
            self.ep_success_buffer = deque(maxlen=self._stats_window_size)
        if reset_num_timesteps:
            self.num_timesteps = 0
            self._episode_num = 0
        else:
            total_timesteps += self.num_timesteps
        self._total_timesteps = total_timesteps
        self._num_timesteps_at_start = self.num_timesteps
        if not self._custom_logger:
            self._logger = utils.configure_logger(self.verbose, self.tensorboard_log, tb_log_name, reset_num_timesteps)
        callback = self._init_callback(callback, progress_bar)
        log_every = 1000 if log_interval == 4 else log_interval  # SB3's default counts episodes
        callback.on_training_start(locals(), globals())
        while self.num_timesteps < total_timesteps:
            self._update_current_progress_remaining(self.num_timesteps, total_timesteps)
            self.train(gradient_steps=1, batch_size=self.batch_size)
            self.num_timesteps += 1
            callback.update_locals(locals())
            if not callback.on_step():
                break
            if log_every > 0 and self.num_timesteps % log_every == 0:
                self._dump_offline_logs()
        if self._train_history:
            self._flush_train_logs()
        callback.on_training_end()
        return self

    def _dump_offline_logs(self) -> None:
        time_elapsed = max((time.time_ns() - self.start_time) / 1e9, sys.float_info.epsilon)
        self.logger.record(
            "time/gradient_steps_per_second", int((self.num_timesteps - self._num_timesteps_at_start) / time_elapsed)
        )
        self.logger.record("time/time_elapsed", int(time_elapsed), exclude="tensorboard")
        self.logger.record("time/total_timesteps", self.num_timesteps, exclude="tensorboard")
        self.logger.dump(step=self.num_timesteps)

    def _init_callback(self, callback: MaybeCallback, progress_bar: bool = False) -> BaseCallback:
        if self.online:
            return super()._init_callback(callback, progress_bar)
        if isinstance(callback, list):
            callback = CallbackList(callback)
        if not isinstance(callback, BaseCallback):
            callback = ConvertCallback(callback)
        if progress_bar:
            callback = CallbackList([callback, _OfflineProgressBar()])
        callback.init_callback(self)
        return callback

    def _sample_batch(self, batch_size: int) -> _Batch:
        """``batch_size`` expert transitions, and online as many of the agent's, concatenated."""
        assert self.expert_buffer is not None
        expert = self.expert_buffer.sample(batch_size, env=self._vec_normalize_env)
        if not self.online:
            return _Batch(expert.observations, expert.actions, expert.next_observations, expert.dones.flatten(), batch_size)
        assert self.replay_buffer is not None
        agent = self.replay_buffer.sample(batch_size, env=self._vec_normalize_env)
        # (B, ...) + (B, ...) -> (2B, ...); `discounts` (n-step buffers) is not used by IQ-Learn.
        return _Batch(
            _cat_obs(expert.observations, agent.observations),
            th.cat([expert.actions, agent.actions], dim=0),
            _cat_obs(expert.next_observations, agent.next_observations),
            th.cat([expert.dones, agent.dones], dim=0).flatten(),
            batch_size,
        )

    def _initial_observations(self) -> PyTorchObs:
        assert self.expert_buffer is not None
        return self.expert_buffer.sample_initial_observations(self._vec_normalize_env)

    def _critic_objective(
        self, q_sa: th.Tensor, values: th.Tensor, next_values: th.Tensor, batch: _Batch, initial_values: th.Tensor | None
    ) -> dict[str, th.Tensor]:
        """The critic's loss terms from Q(s,a), V(s), V(s') over the concatenated batch (expert rows first)."""
        n = batch.n_expert
        # (2B,) implicit rewards r = Q(s,a) - gamma V(s') (Eq. 11)
        rewards = losses.implicit_reward(q_sa, next_values, batch.terminated, self.gamma)
        expert_reward = rewards[:n]
        terms: dict[str, th.Tensor] = {}
        # Eq. 9, first term: -E_{rho_E}[phi(r)]; the chi^2 regulariser is logged on its own (chi2_loss).
        terms["expert_loss"] = losses.expert_term(expert_reward, self.divergence, self.alpha_chi, chi2_on_expert=False)
        if self.divergence == "chi2":
            regularised = rewards if self.chi2_on_agent and self.online else expert_reward
            terms["chi2_loss"] = losses.chi2_regularizer(regularised, self.alpha_chi)
        # Eq. 9, second term, estimated as in Sec. 5.1 (Corollary A.2.1)
        if self.value_term == "v0":
            assert initial_values is not None
            terms["value_loss"] = losses.initial_value_term(initial_values, self.gamma)
        elif self.value_term == "v0_expert":
            # The expert batch's states s stand in for s0 ~ p0 (what the authors' code calls "v0"): a biased
            # estimate of (1 - gamma) E_{p0}[V(s0)], but over B states instead of one per demo.
            terms["value_loss"] = losses.initial_value_term(values[:n], self.gamma)
        else:
            rows = slice(None) if self.value_term == "mixture" else slice(0, n)
            terms["value_loss"] = losses.value_difference_term(
                values[rows], next_values[rows], batch.terminated[rows], self.gamma
            )
        terms["loss"] = th.stack(list(terms.values())).sum()
        # Diagnostics (detached): mean Q, implicit reward and V on each source
        terms["q_expert"] = q_sa[:n].detach().mean()
        terms["reward_expert"] = expert_reward.detach().mean()
        terms["value_expert"] = values[:n].detach().mean()
        if self.online:
            terms["q_agent"] = q_sa[n:].detach().mean()
            terms["reward_agent"] = rewards[n:].detach().mean()
            terms["value_agent"] = values[n:].detach().mean()
        return terms

    def _gradient_penalty(self, batch: _Batch, q_of_inputs: Any) -> th.Tensor:
        """W1: gradient penalty at random interpolates of expert and agent inputs (Appendix B.1).

        ``q_of_inputs(obs, actions)`` returns Q at the given (flat) inputs, ``(B,)`` or ``(n_critics, B)``. Online
        the two ends are expert and agent samples; offline (no agent samples) they are an expert transition's s
        and s'.

        :return: ``(n_critics,)`` one penalty per Q-function (``(1,)`` for a single Q-network)
        """
        n = batch.n_expert
        assert isinstance(batch.observations, th.Tensor) and isinstance(batch.next_observations, th.Tensor)
        expert_obs, expert_act = batch.observations[:n], batch.actions[:n]
        if self.online:
            other_obs, other_act = batch.observations[n:], batch.actions[n:]
        else:
            other_obs, other_act = batch.next_observations[:n], batch.actions[:n]
        eps = th.rand(n, 1, device=self.device)
        obs_hat = (eps * expert_obs.flatten(1) + (1 - eps) * other_obs.flatten(1)).view_as(expert_obs).requires_grad_(True)
        inputs = [obs_hat]
        act_hat = expert_act
        if isinstance(self.action_space, spaces.Box):
            act_hat = (eps * expert_act + (1 - eps) * other_act).requires_grad_(True)
            inputs.append(act_hat)
        q_hat = q_of_inputs(obs_hat, act_hat)
        q_hat = q_hat.reshape(-1, n)  # (n_critics, B)
        penalties = []
        for q_one in q_hat:
            grads = th.autograd.grad(q_one.sum(), inputs, create_graph=True, retain_graph=True)
            # (B, obs_dim [+ act_dim]) gradient of this Q with respect to its inputs
            flat = th.cat([g.flatten(1) for g in grads], dim=1)
            penalties.append(losses.gradient_penalty(flat, self.lambda_gp))
        return th.stack(penalties)

    def _check_finite(self, names: list[str], values: list[float], gradient_step: int) -> None:
        bad = [name for name, value in zip(names, values, strict=True) if not math.isfinite(value)]
        if bad:
            raise NonFiniteLossError(
                f"IQLearn: non-finite {', '.join(bad)} at gradient step {self._n_updates + gradient_step} "
                f"(timestep {self.num_timesteps}); values: "
                + ", ".join(f"{name}={value}" for name, value in zip(names, values, strict=True))
                + ". Lower the learning rate, raise alpha_chi or ent_coef, or use a target network."
            )

    def _flush_train_logs(self) -> None:
        """Record the means of the values logged since the last flush (online: every ``train()``; offline: every dump)."""
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        for name, values in self._train_history.items():
            self.logger.record(f"train/{name}", float(np.mean(values)))
        self._train_history = {}

    def _end_train(self, gradient_steps: int) -> None:
        self._n_updates += gradient_steps
        # Offline, train() runs one gradient step per callback step: recording every step would cost more than
        # the step itself, so the values are averaged until the next dump.
        if self.online:
            self._flush_train_logs()

    # ------------------------------------------------------------------ reward recovery
    def recover_reward(
        self,
        obs: np.ndarray | dict[str, np.ndarray],
        acts: np.ndarray,
        next_obs: np.ndarray | dict[str, np.ndarray],
        terminated: np.ndarray | None = None,
    ) -> np.ndarray:
        """The learned reward of transitions, Eq. 11: ``r(s, a, s') = Q(s, a) - gamma V(s')``.

        Inputs are as the env gives them (raw observations, actions in the env's action space); they are
        normalised with the model's ``VecNormalize`` statistics when it has them.

        :param obs: (N, *obs_shape) observations s
        :param acts: (N, *act_shape) actions a
        :param next_obs: (N, *obs_shape) next observations s'
        :param terminated: (N,) true where s' is terminal (V(s') = 0 there); default: none terminal
        :return: (N,) implicit rewards
        """
        self.policy.set_training_mode(False)
        norm = self._vec_normalize_env
        obs_t, _ = self.policy.obs_to_tensor(norm.normalize_obs(obs) if norm is not None else obs)
        next_t, _ = self.policy.obs_to_tensor(norm.normalize_obs(next_obs) if norm is not None else next_obs)
        acts = np.array(acts)
        if isinstance(self.action_space, spaces.Box):
            acts = self.policy.scale_action(acts.reshape(-1, *self.action_space.shape))
        acts_t = th.as_tensor(acts, device=self.device).reshape(_batch_size_of(obs_t), -1)
        n = acts_t.shape[0]
        done = np.zeros(n, dtype=np.float32) if terminated is None else np.asarray(terminated, dtype=np.float32).reshape(n)
        with th.no_grad():
            q_sa, next_values = self._q_and_next_value(obs_t, acts_t, next_t)
            rewards = losses.implicit_reward(q_sa, next_values, th.as_tensor(done, device=self.device), self.gamma)
        return rewards.cpu().numpy()

    def _q_and_next_value(self, obs: PyTorchObs, actions: th.Tensor, next_obs: PyTorchObs) -> tuple[th.Tensor, th.Tensor]:
        raise NotImplementedError

    @classmethod
    def load(  # type: ignore[override]
        cls: type[SelfIQLearn],
        path: str | pathlib.Path,
        env: GymEnv | None = None,
        device: th.device | str = "auto",
        custom_objects: dict[str, Any] | None = None,
        print_system_info: bool = False,
        force_reset: bool = True,
        **kwargs: Any,
    ) -> SelfIQLearn:
        """Load a saved IQ-Learn model as the variant it was saved as (see SB3's ``BaseAlgorithm.load``).

        Pass ``expert_data=`` to go on training; prediction needs no demonstrations.
        """
        options: dict[str, Any] = dict(
            env=env, device=device, custom_objects=custom_objects, print_system_info=print_system_info, force_reset=force_reset
        )
        if cls is IQLearn:
            data, _, _ = load_from_zip_file(path, device=device, custom_objects=custom_objects, load_data=True)
            assert data is not None
            return _variant_for(data["action_space"]).load(path, **options, **kwargs)  # type: ignore[return-value]
        return super().load(path, **options, **kwargs)


class _NotAllocated:
    """Placeholder that stops SB3's ``_setup_model`` from allocating the agent's replay buffer."""


_NOT_ALLOCATED = _NotAllocated()


class IQLearnSoftQ(IQLearn):
    """IQ-Learn for discrete actions: soft-Q learning (Section 4.1). See :class:`IQLearn` for the parameters."""

    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = SOFT_Q_POLICY_ALIASES  # type: ignore[assignment]
    variant_defaults: ClassVar[dict[str, Any]] = dict(
        action_space_class=spaces.Discrete,
        learning_rate=1e-4,
        batch_size=32,
        # Hard copies every 4 updates online (Appendix D); none offline, as the authors: with one on, offline
        # CartPole from one demo diverged on one seed in three (docs/benchmarks.md). None means "when online".
        tau=1.0,
        target_update_interval=4,
        use_target_network=None,
    )
    policy: SoftQPolicy

    def _variant_policy_kwargs(self) -> dict[str, Any]:
        temperature = self._initial_temperature()
        assert isinstance(self.action_space, spaces.Discrete)
        q_bound = math.inf
        if self.divergence == "tv":
            q_bound = losses.tv_q_bound(self.gamma, math.log(int(self.action_space.n)), temperature)
        return dict(temperature=temperature, q_bound=q_bound)

    def _auto_target_entropy(self) -> float:
        assert isinstance(self.action_space, spaces.Discrete)
        return 0.5 * math.log(int(self.action_space.n))

    def _create_aliases(self) -> None:
        self.q_net = self.policy.q_net
        self.q_net_target = self.policy.q_net_target
        # Copy running stats of batch norm layers, if any (SB3 GH#996)
        self.batch_norm_stats = get_parameters_by_name(self.q_net, ["running_"])
        self.batch_norm_stats_target = get_parameters_by_name(self.q_net_target, ["running_"])

    def train(self, gradient_steps: int, batch_size: int = 32) -> None:
        self.policy.set_training_mode(True)
        optimizers: list[th.optim.Optimizer] = [self.policy.optimizer]
        if self.ent_coef_optimizer is not None:
            optimizers.append(self.ent_coef_optimizer)
        self._update_learning_rate(optimizers)
        history = self._train_history
        needs_initial = self.value_term == "v0"
        for gradient_step in range(gradient_steps):
            batch = self._sample_batch(batch_size)
            temperature = self._current_temperature()
            n_rows = _batch_size_of(batch.observations)
            actions = batch.actions.long()  # (2B, 1)
            # One Q-network forward over [s; s'] (4B rows), or over [s] with a target network for s'.
            inputs = batch.observations if self.use_target_network else _cat_obs(batch.observations, batch.next_observations)
            if needs_initial:
                initial_obs = self._initial_observations()
                inputs = _cat_obs(inputs, initial_obs)
            q_all = self.policy.q_values(inputs)  # (rows, n_actions)
            q_s = q_all[:n_rows]
            values = losses.soft_value_discrete(q_s, temperature)  # (2B,)
            if self.use_target_network:
                with th.no_grad():
                    next_values = losses.soft_value_discrete(
                        self.policy.q_values(batch.next_observations, target=True), temperature
                    )
            else:
                next_values = losses.soft_value_discrete(q_all[n_rows : 2 * n_rows], temperature)
            initial_values = None
            if needs_initial:
                initial_values = losses.soft_value_discrete(q_all[-_batch_size_of(initial_obs) :], temperature)
            q_sa = q_s.gather(1, actions).flatten()  # (2B,)
            terms = self._critic_objective(q_sa, values, next_values, batch, initial_values)
            loss = terms["loss"]
            if self.divergence == "w1":
                terms["gp_loss"] = self._gradient_penalty(
                    batch, lambda obs, act: self.policy.q_values(obs).gather(1, act.long()).flatten()
                ).sum()
                loss = loss + terms["gp_loss"]
                terms["loss"] = loss
            if self.ent_coef_optimizer is not None and self.log_ent_coef is not None:
                # Entropy of softmax(Q / alpha) at the batch states; SAC-discrete's temperature step.
                log_pi = th.log_softmax(q_s.detach() / temperature, dim=1)
                entropy = -(log_pi.exp() * log_pi).sum(dim=1)
                terms["ent_coef_loss"] = losses.temperature_loss(self.log_ent_coef, -entropy, float(self.target_entropy))
            terms["ent_coef"] = temperature
            names = list(terms)
            values_logged = th.stack([terms[name].detach().reshape(()) for name in names]).tolist()
            self._check_finite(names, values_logged, gradient_step)
            for name, value in zip(names, values_logged, strict=True):
                history.setdefault(name, []).append(value)

            self.policy.optimizer.zero_grad()
            loss.backward()
            self.policy.optimizer.step()
            if "ent_coef_loss" in terms:
                assert self.ent_coef_optimizer is not None and self.log_ent_coef is not None
                self.ent_coef_optimizer.zero_grad()
                terms["ent_coef_loss"].backward()
                self.ent_coef_optimizer.step()
                self.policy.temperature.copy_(th.exp(self.log_ent_coef.detach()).squeeze())

            if self.use_target_network and (self._n_updates + gradient_step + 1) % self.target_update_interval == 0:
                polyak_update(self.q_net.parameters(), self.q_net_target.parameters(), self.tau)
                polyak_update(self.batch_norm_stats, self.batch_norm_stats_target, 1.0)
        self._end_train(gradient_steps)

    def _q_and_next_value(self, obs: PyTorchObs, actions: th.Tensor, next_obs: PyTorchObs) -> tuple[th.Tensor, th.Tensor]:
        temperature = self._current_temperature()
        q_sa = self.policy.q_values(obs).gather(1, actions.long()).flatten()
        next_values = losses.soft_value_discrete(self.policy.q_values(next_obs), temperature)
        return q_sa, next_values

    def _get_torch_save_params(self) -> tuple[list[str], list[str]]:
        state_dicts = ["policy", "policy.optimizer"]
        if self.ent_coef_optimizer is not None:
            state_dicts.append("ent_coef_optimizer")
            return state_dicts, ["log_ent_coef"]
        return state_dicts, ["ent_coef_tensor"]


class IQLearnSAC(IQLearn):
    """IQ-Learn for continuous actions: SAC-style actor-critic (Section 4.2). See :class:`IQLearn`."""

    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = SAC_POLICY_ALIASES  # type: ignore[assignment]
    policy: SACPolicy
    actor: Actor
    critic: ContinuousCritic
    critic_target: ContinuousCritic
    variant_defaults: ClassVar[dict[str, Any]] = dict(
        action_space_class=spaces.Box,
        learning_rate=3e-4,
        # The authors' 3e-5 is for "complex environments" (Appendix D.1.2: 3e-4 can be better on simpler ones);
        # with 3e-5 Pendulum was still at a random policy's return after 20k steps. hyperparams/iq.yml uses
        # 3e-5 for MuJoCo.
        actor_learning_rate=3e-4,
        batch_size=256,
        tau=0.005,
        target_update_interval=1,
        use_target_network=True,
    )

    def _variant_policy_kwargs(self) -> dict[str, Any]:
        # The authors use a single critic (Appendix D); SB3's SAC default is two.
        kwargs: dict[str, Any] = {}
        if "n_critics" not in self.policy_kwargs:
            kwargs["n_critics"] = 1
        return kwargs

    def _auto_target_entropy(self) -> float:
        return float(-np.prod(self.action_space.shape))  # type: ignore[arg-type]

    def _create_aliases(self) -> None:
        self.actor = self.policy.actor
        self.critic = self.policy.critic
        self.critic_target = self.policy.critic_target
        self.batch_norm_stats = get_parameters_by_name(self.critic, ["running_"])
        self.batch_norm_stats_target = get_parameters_by_name(self.critic_target, ["running_"])
        self.q_bound = math.inf
        if self.divergence == "tv":
            # Entropy of a policy squashed into [-1, 1]^d is at most d log 2.
            max_entropy = float(np.prod(self.action_space.shape)) * math.log(2.0)  # type: ignore[arg-type]
            self.q_bound = losses.tv_q_bound(self.gamma, max_entropy, float(self._current_temperature()))

    def _critic_q(self, obs: PyTorchObs, actions: th.Tensor, target: bool = False) -> th.Tensor:
        """All critics' Q(s, a), squashed when a TV bound is set: (n_critics, batch)."""
        q = th.cat((self.critic_target if target else self.critic)(obs, actions), dim=1).T
        return losses.bound_q(q, self.q_bound)

    def train(self, gradient_steps: int, batch_size: int = 256) -> None:
        self.policy.set_training_mode(True)
        optimizers: list[th.optim.Optimizer] = [self.critic.optimizer]
        if self.ent_coef_optimizer is not None:
            optimizers.append(self.ent_coef_optimizer)
        self._update_learning_rate(optimizers)
        if self.actor_lr_schedule is not None:
            lr = self.actor_lr_schedule(self._current_progress_remaining)
            update_learning_rate(self.actor.optimizer, lr)
            self.logger.record("train/actor_learning_rate", lr)
        critic_params = [p for group in self.critic.optimizer.param_groups for p in group["params"]]
        actor_params = [p for group in self.actor.optimizer.param_groups for p in group["params"]]
        history = self._train_history
        for gradient_step in range(gradient_steps):
            batch = self._sample_batch(batch_size)
            temperature = self._current_temperature()
            n_rows = batch.actions.shape[0]
            # The actor is sampled once per state and its actions reused: with gradient at s (V(s) and the actor
            # loss), without at s' and s0, whose actions only enter the critic's loss as data.
            pi_s, log_prob_s = self.actor.action_log_prob(batch.observations)  # (2B, act_dim), (2B,)
            other_obs = batch.next_observations
            if self.value_term == "v0":
                initial_obs = self._initial_observations()
                other_obs = _cat_obs(other_obs, initial_obs)
            with th.no_grad():
                other_actions, other_log_prob = self.actor.action_log_prob(other_obs)
            pi_next, log_prob_next = other_actions[:n_rows], other_log_prob[:n_rows]
            # Q(s, a~pi), shared by V(s) in the critic's loss and by the actor's loss: (n_critics, 2B)
            q_pi = self._critic_q(batch.observations, pi_s)
            # One critic forward over the rest: [(s, a); (s', a'~pi) without a target network; (s0, a0~pi) for "v0"]
            data_obs, data_actions = batch.observations, [batch.actions]
            if not self.use_target_network:
                data_obs = _cat_obs(data_obs, batch.next_observations)
                data_actions.append(pi_next)
            if self.value_term == "v0":
                data_obs = _cat_obs(data_obs, initial_obs)
                data_actions.append(other_actions[n_rows:])
            q_data = self._critic_q(data_obs, th.cat(data_actions, dim=0))  # (n_critics, rows)
            q_sa = q_data[:, :n_rows]
            # V(s) = Q(s, a~pi) - alpha log pi(a|s); the critic's loss sees the actor's output as data.
            values = losses.soft_value_continuous(q_pi, log_prob_s.detach(), temperature)  # (n_critics, 2B)
            if self.use_target_network:
                with th.no_grad():
                    q_next = self._critic_q(batch.next_observations, pi_next, target=True).min(dim=0).values
                    next_values = losses.soft_value_continuous(q_next, log_prob_next, temperature).expand_as(values)
            else:
                q_next = q_data[:, n_rows : 2 * n_rows]
                next_values = losses.soft_value_continuous(q_next, log_prob_next, temperature)
            initial_values = None
            if self.value_term == "v0":
                n_init = _batch_size_of(initial_obs)
                initial_values = losses.soft_value_continuous(
                    q_data[:, -n_init:], other_log_prob[n_rows:], temperature
                )  # (n_critics, n_init)
            # One IQ objective per critic, summed (each critic is its own Q-function).
            per_critic = [
                self._critic_objective(
                    q_sa[i], values[i], next_values[i], batch, None if initial_values is None else initial_values[i]
                )
                for i in range(q_data.shape[0])
            ]
            terms = {name: th.stack([t[name] for t in per_critic]).mean() for name in per_critic[0]}
            critic_loss = th.stack([t["loss"] for t in per_critic]).sum()
            assert isinstance(critic_loss, th.Tensor)
            if self.divergence == "w1":
                # Each critic is its own Q-function and must be 1-Lipschitz on its own: one penalty per critic,
                # summed like their objectives (a penalty on Q1 + Q2 would constrain only the sum).
                penalties = self._gradient_penalty(batch, self._critic_q)  # (n_critics,)
                terms["gp_loss"] = penalties.mean()
                critic_loss = critic_loss + penalties.sum()
            terms["loss"] = critic_loss
            # SAC actor step (Lemma A.4) on expert and agent states (Appendix D.1.2), min over critics.
            actor_loss = (temperature * log_prob_s - q_pi.min(dim=0).values).mean()
            terms["actor_loss"] = actor_loss
            if self.ent_coef_optimizer is not None and self.log_ent_coef is not None:
                terms["ent_coef_loss"] = losses.temperature_loss(self.log_ent_coef, log_prob_s, float(self.target_entropy))
            terms["ent_coef"] = temperature
            names = list(terms)
            values_logged = th.stack([terms[name].detach().reshape(()) for name in names]).tolist()
            self._check_finite(names, values_logged, gradient_step)
            for name, value in zip(names, values_logged, strict=True):
                history.setdefault(name, []).append(value)

            # One forward, two backward passes restricted to each network's parameters: the critic's loss
            # does not move the actor and the actor's loss does not move the critic.
            critic_grads = th.autograd.grad(critic_loss, critic_params, retain_graph=True, allow_unused=True)
            actor_grads = th.autograd.grad(actor_loss, actor_params, allow_unused=True)
            for param, grad in zip(critic_params, critic_grads, strict=True):
                param.grad = grad
            for param, grad in zip(actor_params, actor_grads, strict=True):
                param.grad = grad
            self.critic.optimizer.step()
            self.actor.optimizer.step()
            if "ent_coef_loss" in terms:
                assert self.ent_coef_optimizer is not None
                self.ent_coef_optimizer.zero_grad()
                terms["ent_coef_loss"].backward()
                self.ent_coef_optimizer.step()

            if self.use_target_network and (self._n_updates + gradient_step + 1) % self.target_update_interval == 0:
                polyak_update(self.critic.parameters(), self.critic_target.parameters(), self.tau)
                polyak_update(self.batch_norm_stats, self.batch_norm_stats_target, 1.0)
        self._end_train(gradient_steps)

    def _q_and_next_value(
        self, obs: PyTorchObs, actions: th.Tensor, next_obs: PyTorchObs, n_action_samples: int = 16
    ) -> tuple[th.Tensor, th.Tensor]:
        temperature = self._current_temperature()
        q_sa = self._critic_q(obs, actions.float()).min(dim=0).values
        # V(s') = E_{a'~pi}[Q(s', a') - alpha log pi(a'|s')], averaged over n_action_samples actions.
        estimates = []
        for _ in range(n_action_samples):
            next_actions, next_log_prob = self.actor.action_log_prob(next_obs)
            q_next = self._critic_q(next_obs, next_actions).min(dim=0).values
            estimates.append(losses.soft_value_continuous(q_next, next_log_prob, temperature))
        return q_sa, th.stack(estimates).mean(dim=0)

    def _get_torch_save_params(self) -> tuple[list[str], list[str]]:
        state_dicts = ["policy", "actor.optimizer", "critic.optimizer"]
        if self.ent_coef_optimizer is not None:
            state_dicts.append("ent_coef_optimizer")
            return state_dicts, ["log_ent_coef"]
        return state_dicts, ["ent_coef_tensor"]


def _variant_for(action_space: spaces.Space) -> type[IQLearn]:
    if isinstance(action_space, spaces.Discrete):
        return IQLearnSoftQ
    if isinstance(action_space, spaces.Box):
        return IQLearnSAC
    raise ValueError(f"IQLearn supports Discrete and Box action spaces, not {action_space}")


__all__ = ["IQLearn", "IQLearnSAC", "IQLearnSoftQ", "NonFiniteLossError", "load_expert_data"]
