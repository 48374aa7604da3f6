"""IQ-Learn's shared machinery on Stable-Baselines3's off-policy algorithm: options, demos, batches, learning, files.

Implemented from the equations of Garg et al. (NeurIPS 2021, https://arxiv.org/abs/2106.12142); the objective's
terms live in :mod:`sb3_iq.iq.losses` with their equation numbers, and :mod:`sb3_iq.iq.objective` puts them together
for a batch. The two variants' update loops are in
:mod:`sb3_iq.iq.soft_q` (discrete actions) and :mod:`sb3_iq.iq.sac` (continuous actions).
"""

from __future__ import annotations

import io
import math
import pathlib
import sys
import time
import warnings
from collections import deque
from typing import Any, ClassVar, NamedTuple, TypeVar

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common import utils
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.callbacks import BaseCallback, CallbackList, ConvertCallback, ProgressBarCallback
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.preprocessing import is_image_space
from stable_baselines3.common.type_aliases import GymEnv, MaybeCallback, PyTorchObs, Schedule
from stable_baselines3.common.utils import FloatSchedule

from sb3_iq.common.files import atomic_write
from sb3_iq.common.model_files import IQ_DATA_KEYS, describe_model, read_model_data
from sb3_iq.iq import losses, objective
from sb3_iq.iq.buffers import ExpertDictReplayBuffer, ExpertReplayBuffer, make_expert_buffer
from sb3_iq.iq.demos import ExpertDataLike, channel_first_like, select_expert_data, spaces_from, time_limit_of
from sb3_iq.iq.inverse_dynamics import InverseDynamicsModel, reads_observation_space
from sb3_iq.iq.options import (
    check_batch_size,
    check_expert_obs_noise,
    check_gamma,
    check_options,
    check_replay_buffer_class,
    default_gradient_penalty,
    resolve_actor_learning_rate,
    resolve_target_clip,
    resolve_weight_decay,
)

SelfIQLearn = TypeVar("SelfIQLearn", bound="IQLearn")

#: Offline, ``log_interval`` counts gradient steps; this many when it is not given.
OFFLINE_LOG_INTERVAL = 1000
#: Online, ``log_interval`` counts episodes, as in SB3; this many when it is not given.
ONLINE_LOG_INTERVAL = 4


class _Batch(NamedTuple):
    """Expert and agent samples of one gradient step, concatenated along the batch axis (expert first)."""

    observations: PyTorchObs  # (2B or B, *obs_shape)
    actions: th.Tensor  # (2B or B, action_dim)
    next_observations: PyTorchObs
    terminated: th.Tensor  # (2B or B,)
    n_expert: int


def cat_obs(first: PyTorchObs, second: PyTorchObs) -> PyTorchObs:
    """Concatenate two observation batches (tensors, or dicts of tensors) along the batch axis."""
    if isinstance(first, dict):
        assert isinstance(second, dict)
        return {key: th.cat([first[key], second[key]], dim=0) for key in first}
    assert isinstance(second, th.Tensor)
    return th.cat([first, second], dim=0)


def head_obs(obs: PyTorchObs, n: int) -> PyTorchObs:
    """The first ``n`` rows of an observation batch (tensors, or dicts of tensors): a batch's expert rows."""
    if isinstance(obs, dict):
        return {key: value[:n] for key, value in obs.items()}
    return obs[:n]


def batch_size_of(obs: PyTorchObs) -> int:
    """Rows of an observation batch."""
    return next(iter(obs.values())).shape[0] if isinstance(obs, dict) else obs.shape[0]


class NonFiniteLossError(ValueError):
    """A loss term became NaN or infinite (a ``ValueError``, so that RL Zoo's Optuna objective prunes the trial)."""


class _OfflineProgressBar(ProgressBarCallback):
    """SB3's progress bar counting gradient steps (it counts ``num_envs`` env steps per call otherwise)."""

    def _on_step(self) -> bool:
        self.pbar.update(1)
        return True


class _NotAllocated:
    """Placeholder that stops SB3's ``_setup_model`` from allocating the agent's replay buffer."""


_NOT_ALLOCATED = _NotAllocated()


class IQLearn(OffPolicyAlgorithm):
    """
    IQ-Learn: Inverse soft-Q Learning for Imitation (Garg et al., NeurIPS 2021).

    Paper: https://arxiv.org/abs/2106.12142. One Q-function stands for both the reward and the policy:
    the critic maximises Eq. 9, ``E_{rho_E}[phi(Q(s,a) - gamma V(s'))] - (1 - gamma) E_{p0}[V(s0)]``,
    and the implicit reward ``r = Q(s,a) - gamma V(s')`` (Eq. 11) is recovered with :meth:`recover_reward`.
    ``IQLearn(...)`` returns the variant that fits the action space:

    - ``Discrete``: :class:`~sb3_iq.iq.soft_q.IQLearnSoftQ`, soft-Q learning on SB3's DQN Q-network,
      ``V(s) = alpha logsumexp(Q(s,.)/alpha)``, ``pi = softmax(Q/alpha)`` (no epsilon-greedy);
    - ``Box``: :class:`~sb3_iq.iq.sac.IQLearnSAC`, SB3's SAC actor and critics, ``V(s) = Q(s,a) - alpha log pi(a|s)``,
      the actor taking the SAC step towards ``exp(Q/alpha)`` (Lemma A.4).

    Defaults left as ``None`` are filled per variant from the authors' reported settings (Appendix D):
    soft-Q: critic lr 1e-4, batch 32 per source; online, hard target copies every 4 updates, the learned value of
    absorbing states (``terminal_value="learned"``) and LS-IQ's bootstrap clip (``target_clip="auto"``); offline, where the
    authors use no target network, a soft one (tau 0.005 every update) and weight decay 1e-4, which keep the final
    policy from collapsing on tiny demo sets;
    SAC-style: critic and actor lr 3e-4 (the authors use 3e-5 for the actor on harder tasks), batch 256 per
    source, soft targets with tau 0.005; online, the learned value of absorbing states too.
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
    :param actor_learning_rate: learning rate of the actor (SAC-style variant only), constant or a schedule; RL Zoo's
        ``"lin_<x>"`` strings are read as its linear schedule from x to 0
    :param buffer_size: size of the agent's replay buffer (online only; allocated when training starts)
    :param learning_starts: env steps of uniformly random actions before the first update (online)
    :param batch_size: minibatch size *per source*: each update samples this many expert and (online) this
        many agent transitions
    :param tau: the soft update coefficient of the target network (1 for a hard copy)
    :param gamma: the discount factor, in [0, 1]
    :param train_freq: update the model every ``train_freq`` steps, or ``(n, "episode")`` (online)
    :param gradient_steps: gradient steps after each rollout (online; -1: as many as env steps collected)
    :param action_noise: action noise for exploration (SAC-style variant, online)
    :param replay_buffer_class: replay buffer class of the agent's transitions (default: SB3's). One-step buffers
        only: SB3's ``NStepReplayBuffer`` and ``HerReplayBuffer`` are refused
    :param replay_buffer_kwargs: keyword arguments of the replay buffer
    :param optimize_memory_usage: refused (``True`` raises): SB3's memory-efficient replay buffer stores time limits
        as terminations, where IQ-Learn's reward needs V(s') (kept for SB3's signature)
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
        ``kl`` (forward), ``reverse_kl`` (unbiased, Appendix C.3), ``reverse_kl_original`` (Table 4's form) or
        ``reverse_kl_dv`` (Donsker-Varadhan)
    :param alpha_chi: the chi^2 scale alpha (Appendix B.1): regulariser r^2 / (4 alpha)
    :param value_term: estimator of ``(1 - gamma) E_{p0}[V(s0)]``: ``"mixture"`` (half agent, half expert
        transitions), ``"expert"`` (expert transitions), ``"v0"`` (the expert trajectories' initial states,
        taken before any subsampling) or ``"v0_expert"`` ((1 - gamma) times the mean V over the expert batch's
        states, standing in for the initial states as the authors' code does for its "v0"). With state-only demos
        ``"expert"`` is refused: over the expert's states with the policy's own actions it cancels the expert term but
        for the policy's entropy
    :param chi2_on_agent: apply the chi^2 regulariser to the agent's samples as well as the expert's
        (Appendix D.1.2, F.1.1); only meaningful online with ``divergence="chi2"``
    :param use_target_network: compute V(s') with a target network (without one, V(s') is part of the
        objective's gradient, as in Eq. 9)
    :param target_update_interval: update the target network every this many gradient steps
    :param gradient_penalty: a penalty on the gradient of Q with respect to its inputs (flat Box observations), at
        random interpolates of expert and agent samples (offline: of an expert transition's s and s'):
        ``"one_centered"``, WGAN-GP's ``lambda_gp E[(||grad Q|| - 1)^2]``, which W1 needs (Appendix B.1);
        ``"zero_centered"``, ``lambda_gp E[||grad Q||^2]``, a smoothness regulariser for any distance against a
        critic that marks the demonstrations themselves instead of what they do; or ``"none"``. None:
        ``"one_centered"`` for W1, ``"none"`` otherwise
    :param lambda_gp: weight of the gradient penalty
    :param gradient_penalty_inputs: the inputs whose gradient is penalised: ``"raw"``, the observations and actions as
        they are, or ``"standardized"``, each input dimension divided by its standard deviation over the batch's expert
        and agent samples (the ends of the interpolates), that is ``sigma * grad Q`` elementwise. With raw inputs a
        weight's effect depends on the scale of an env's observations (Q must be steeper where the expert's and the
        agent's states lie closer together); standardized, ``lambda_gp`` bounds how far Q may move over one standard
        deviation of the data, whatever the units
    :param terminal_value: V(s') after a termination: ``"zero"`` (Eq. 11 as written), ``"soft"``: the soft value of
        an absorbing state with reward 0 where every action is alike, ``alpha H_max / (1 - gamma)`` (with V = 0 the
        entropy bonus that every other state's soft value carries makes a termination look worse than going on, a bias
        against ending an episode, even at a goal), or ``"learned"``, the learned
        value of an absorbing state that the episode moves into (one parameter per Q-network), with the absorbing
        state's own transitions in the objective (LS-IQ, Al-Hafez et al. 2023; see
        :func:`sb3_iq.iq.losses.with_absorbing_rows`). It is learned from the difference between expert and agent
        terminations, so it matters online; offline with a target network only the chi^2 term of the absorbing state's
        own rows reaches it and it stays at 0, as ``"zero"``; under ``value_term="v0"`` or ``"v0_expert"`` the agent's
        terminations reach it only through the chi^2 term, so a fall costs about what any transition off the demos
        does. ``"bounds"``: the bounds of the value that the divergence's reward bound r_max implies, fixed by
        source (LS-IQ's treatment of absorbing states): ``+r_max / (1 - gamma)`` after the expert's terminations,
        ``-r_max / (1 - gamma)`` after the agent's, so that ending an episode the expert does not end costs the most
        any transition can (chi^2 and TV only; rewards are recovered with V = 0 there, which keeps that cost in the
        terminating transition's own reward). It takes the expert's terminations for wanted ones (a goal): on demos
        whose episodes end in a failure the expert did not mean (a fall), it makes that failure the place to reach.
        ``"failure"``: ``-r_max / (1 - gamma)`` after every termination, the expert's and the agent's alike, for envs
        that end an episode only on failure (a fall); it differs from ``"bounds"`` only where the demos end in a
        termination, and there it makes the expert's fall the costliest place to be rather than the one to reach.
        None: ``"learned"`` online, where with ``"zero"`` an agent on an env that ends episodes on failure can learn to
        end them at once, ``"zero"`` offline
    :param target_clip: clip the bootstrapped V(s') to ``[-target_clip, target_clip]`` (LS-IQ), or ``"auto"``:
        ``(r_max + alpha H_max) / (1 - gamma)`` with r_max the bound on the implicit reward that the divergence and
        its regulariser imply (chi^2 and TV only, :func:`sb3_iq.iq.losses.reward_bound`); ``"none"``: no clip.
        None: ``"auto"`` online for discrete actions with chi^2 or TV, where unclipped runs that reached the expert
        drifted off it; no clip otherwise
    :param absorbing_chi2_weight: weight of the chi^2 regulariser on the absorbing state's own rows
        (``terminal_value="learned"``, chi^2 only). When only the agent's episodes end, the objective settles the
        absorbing reward at ``-2 alpha_chi / w``. It drives the agent's transitions in states the expert never visits
        to ``-2 alpha_chi``, so with w = 1 a fall there ties with going on, and with w < 1 a fall is worth less.
        Episodes the expert ends pull the absorbing reward up, and a small w lets them pull harder
    :param averaged_policy_tau: act (``predict``) with a Polyak average of the policy's weights (the Q-network for
        discrete actions, the actor for continuous ones), updated with this coefficient after every gradient step;
        None: act with the trained network itself
    :param policy_delay: continuous actions: update the actor (and a learned temperature) once every
        this many critic updates, TD3's delayed policy update (Fujimoto et al., 2018): the actor climbs a critic that
        has had more steps to correct what the actor last exploited. 1: the actor steps with every critic step, as
        SAC and the authors do
    :param actor_bc_weight: continuous actions: add behavioural cloning of the demos' actions to the actor's step, in
        TD3+BC's form (Fujimoto and Gu, 2021): the SAC actor loss over the batch's mean |Q| plus this weight times the
        mean squared error between the actor's deterministic action and the demo's, in the demo states of the batch
        (:func:`sb3_iq.iq.losses.cloning_regularised_actor_loss`; TD3+BC's own weight is 0.4). It ties the actor to the
        demos' actions where the critic alone does not. It needs the demos' actions. 0: the SAC step alone (Lemma
        A.4). Discrete actions have no actor: their policy is softmax(Q / alpha), whose likelihood of the demos' actions
        the objective with ``value_term="expert"`` already contains
    :param state_only_expert_term: with state-only demos, which action the expert term of Eq. 16 takes at the
        expert's states. Over the policy's own actions, ``E_{a~pi}[phi(Q(s, a) - gamma V(s'))]``: ``"sample"``, one
        action drawn from the policy per state (unbiased), or, for discrete actions, ``"expectation"``, exactly over
        every action (the same expected gradient without the draw's noise; chi^2 and TV only, where it has a closed
        form, :func:`sb3_iq.iq.losses.policy_expected_q`). Or ``"inverse_dynamics"``: the action that an inverse
        dynamics model ``p(a | s, s')`` finds most likely to take the demo's ``s`` to its ``s'``, the model (an MLP
        of the critic's hidden sizes on ``[s, s' - s]``, flat observations only) taking one gradient step on the
        batch's agent transitions before it labels the expert ones (BCO's labelling, Torabi et al. 2018;
        :mod:`sb3_iq.iq.inverse_dynamics`); the objective is then the one with actions. ``"auto"`` (the default):
        ``"inverse_dynamics"`` where the model reads the observations (flat ``Box`` or ``Discrete``), ``"sample"``
        otherwise. Demos with actions have no use for it: anything but ``"auto"`` or ``"sample"`` is then refused
    :param offline_warmup_steps: online, gradient steps of the offline objective (expert transitions alone, value
        term ``"expert"``) taken when learning starts on a model that has not been trained yet, before the first env
        step, so that the agent's own transitions come from a policy that already imitates the demos rather than from a
        random one (the first ``learning_starts`` steps still act at random, as in SB3). It needs the demos' actions.
        0: none
    :param expert_obs_noise: add Gaussian noise to the states of every batch of demo transitions, per dimension this
        many standard deviations of the demos' observations (``s`` and ``s'`` the same draw, so that the transition's
        step is kept; :meth:`~sb3_iq.iq.buffers.ExpertReplayBuffer.with_observation_noise`). It asks the Q-function to
        keep the demo's action preferred in a neighbourhood of each demo state rather than at the state alone, which
        matters where there are a few dozen demo transitions (training with input noise is a smoothness regulariser,
        Bishop 1995). Flat ``Box`` observations only. 0: none
    :param weight_decay: L2 penalty of the optimisers (Adam's ``weight_decay``, set through the policy's
        ``optimizer_kwargs``). None: the variant's default, 1e-4 for soft-Q offline, where without it the Q-values keep
        growing once the demo actions are fitted and the greedy policy drifts away from the expert's late in training,
        0 otherwise. A ``weight_decay`` given in ``policy_kwargs["optimizer_kwargs"]`` is used when this is None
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

    policy_aliases: ClassVar[dict[str, type[Any]]] = {}
    #: Values used for the arguments left as ``None``, per variant (empty on the classes that pick a variant).
    variant_defaults: ClassVar[dict[str, Any]] = {}
    #: The error for demos without actions, on an algorithm that cannot learn from states alone (None: it can).
    state_only_refusal: ClassVar[str | None] = None

    expert_buffer: ExpertReplayBuffer | ExpertDictReplayBuffer | None

    def __new__(cls, policy: Any = None, env: GymEnv | str | None = None, *args: Any, **kwargs: Any) -> IQLearn:
        if not cls.variant_defaults:
            expert_data = kwargs.get("expert_data", args[0] if args else None)  # the third argument of __init__
            _, action_space = spaces_from(env, expert_data, kwargs.get("observation_space"), kwargs.get("action_space"))
            cls = cls._variant_for(action_space)
        return super().__new__(cls)

    @classmethod
    def _variant_for(cls, action_space: spaces.Space) -> type[IQLearn]:
        """The variant class of this algorithm for ``action_space``."""
        from sb3_iq.iq.sac import IQLearnSAC
        from sb3_iq.iq.soft_q import IQLearnSoftQ

        if isinstance(action_space, spaces.Discrete):
            return IQLearnSoftQ
        if isinstance(action_space, spaces.Box):
            return IQLearnSAC
        raise ValueError(f"{cls.__name__} supports Discrete and Box action spaces, not {action_space}")

    def __init__(
        self,
        policy: str | type[Any],
        env: GymEnv | str | None,
        expert_data: ExpertDataLike | None = None,
        online: bool = True,
        learning_rate: float | Schedule | None = None,
        actor_learning_rate: float | Schedule | str | None = None,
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
        gradient_penalty: str | None = None,
        lambda_gp: float = 10.0,
        gradient_penalty_inputs: str = "raw",
        terminal_value: str | None = None,
        target_clip: float | str | None = None,
        absorbing_chi2_weight: float = 1.0,
        averaged_policy_tau: float | None = None,
        policy_delay: int = 1,
        actor_bc_weight: float = 0.0,
        state_only_expert_term: str = "auto",
        offline_warmup_steps: int = 0,
        expert_obs_noise: float = 0.0,
        weight_decay: float | None = None,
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
        # A variant's defaults, with those of the mode (its "online" or "offline" entry) on top.
        defaults = {**self.variant_defaults, **self.variant_defaults.get("online" if online else "offline", {})}
        self.online = online
        # Checked before SB3 builds anything: a bad batch size otherwise surfaces as a misleading loss error.
        check_batch_size(batch_size)
        check_gamma(gamma)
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
            self.observation_space, self.action_space = spaces_from(None, expert_data, observation_space, action_space)
            self.n_envs = 1
        #: The class that saved a model zip (checked by :meth:`load`).
        self.sb3_iq_class = type(self).__name__
        self.actor_learning_rate = resolve_actor_learning_rate(
            actor_learning_rate if actor_learning_rate is not None else defaults.get("actor_learning_rate")
        )
        self.expert_data = expert_data
        self.expert_time_limit = time_limit_of(env)
        self.n_expert_trajectories = n_expert_trajectories
        self.expert_subsample = expert_subsample
        self.expert_subsample_jitter = expert_subsample_jitter
        self.ent_coef = ent_coef
        self.target_entropy = target_entropy
        self.divergence = divergence
        self.alpha_chi = alpha_chi
        self.value_term = value_term if value_term is not None else ("mixture" if online else "expert")
        self.chi2_on_agent = chi2_on_agent if chi2_on_agent is not None else online
        self.use_target_network = use_target_network if use_target_network is not None else defaults["use_target_network"]
        self.target_update_interval = (
            target_update_interval if target_update_interval is not None else defaults["target_update_interval"]
        )
        self.gradient_penalty = gradient_penalty if gradient_penalty is not None else default_gradient_penalty(divergence)
        self.lambda_gp = lambda_gp
        self.gradient_penalty_inputs = gradient_penalty_inputs
        self.terminal_value = terminal_value if terminal_value is not None else defaults.get("terminal_value", "zero")
        self.target_clip = resolve_target_clip(target_clip, defaults.get("target_clip"), divergence)
        self.absorbing_chi2_weight = absorbing_chi2_weight
        self.averaged_policy_tau = averaged_policy_tau
        self.policy_delay = policy_delay
        self.actor_bc_weight = actor_bc_weight
        self.state_only_expert_term = state_only_expert_term
        self.offline_warmup_steps = offline_warmup_steps
        self.expert_obs_noise = expert_obs_noise
        self.weight_decay = resolve_weight_decay(weight_decay, policy_kwargs, defaults.get("weight_decay", 0.0))
        self.expert_buffer = None
        self.state_only = False
        self.inverse_dynamics: InverseDynamicsModel | None = None
        self.inverse_dynamics_optimizer: th.optim.Optimizer | None = None
        #: set by learn() on a VecNormalize-d env (see recover_reward)
        self.trained_on_normalized_obs = False
        self.log_ent_coef: th.Tensor | None = None
        self.ent_coef_optimizer: th.optim.Adam | None = None
        check_options(self)
        if _init_setup_model:
            self._setup_model()

    # ------------------------------------------------------------------ set-up
    def _chi2_covers_agent(self) -> bool:
        """Whether the chi^2 regulariser is applied to the agent's samples as well as the expert's."""
        return bool(self.chi2_on_agent and self.online)

    def _target_clip_bound(self) -> float | None:
        """|V(s')| allowed in the bootstrapped targets, or None (no clip)."""
        if self.target_clip is None:
            return None
        if self.target_clip != "auto":
            return float(self.target_clip)
        r_max = losses.reward_bound(self.divergence, self.alpha_chi, self._chi2_covers_agent())
        return (r_max + float(self._current_temperature()) * self._max_entropy()) / (1.0 - self.gamma)

    def _max_entropy(self) -> float:
        """The largest entropy of the policy class (log |A|, or dim(A) log 2 for actions squashed into [-1, 1])."""
        raise NotImplementedError

    def _common_policy_kwargs(self) -> dict[str, Any]:
        """Policy arguments of the options both variants share."""
        kwargs: dict[str, Any] = {}
        if getattr(self, "averaged_policy_tau", None) is not None:  # absent from models saved by sb3-iq 0.1.0
            kwargs["averaged_acting"] = True
        if getattr(self, "terminal_value", "zero") == "learned":
            kwargs["learned_terminal_value"] = True
        weight_decay = getattr(self, "weight_decay", 0.0)  # absent from models saved by sb3-iq 0.1.0
        if weight_decay:
            kwargs["optimizer_kwargs"] = {**self.policy_kwargs.get("optimizer_kwargs", {}), "weight_decay": weight_decay}
        return kwargs

    def _setup_model(self) -> None:
        if self._gradient_penalty_form() != "none" and (
            not isinstance(self.observation_space, spaces.Box) or is_image_space(self.observation_space)
        ):
            raise ValueError(
                f"gradient_penalty={self._gradient_penalty_form()!r} (divergence={self.divergence!r}) needs flat Box "
                f"observations, got {self.observation_space}"
            )
        # A copy: SB3 keeps the dict the user passed, which must not change under them.
        self.policy_kwargs = {**self.policy_kwargs, **self._common_policy_kwargs(), **self._variant_policy_kwargs()}
        # The agent's replay buffer is allocated when online training starts, not here: a model loaded
        # for inference (RL Zoo's enjoy, record_video) must not allocate a million transitions.
        allocated = self.replay_buffer
        self.replay_buffer = allocated if allocated is not None else _NOT_ALLOCATED  # type: ignore[assignment]
        super()._setup_model()
        self.replay_buffer = allocated
        self._setup_temperature()
        self._create_aliases()
        self._setup_inverse_dynamics()
        if isinstance(self.actor_learning_rate, float | int) or callable(self.actor_learning_rate):
            self.actor_lr_schedule: Schedule | None = FloatSchedule(self.actor_learning_rate)
        else:
            self.actor_lr_schedule = None
        if self.expert_data is not None:
            self.set_expert_data(self.expert_data)

    def _state_only_expert_term_in_use(self) -> str:
        """The form of Eq. 16's expert term that state-only demos get, ``"auto"`` resolved."""
        expert_term = getattr(self, "state_only_expert_term", "sample")  # absent from models saved before it
        if expert_term != "auto":
            return expert_term
        return "inverse_dynamics" if reads_observation_space(self.observation_space) else "sample"

    def _setup_inverse_dynamics(self) -> None:
        # Asked for by name, the model comes with the policy; under "auto" only once demos without actions are given
        # (or a model trained on them is loaded), so that models trained with actions carry no unused network.
        asked = getattr(self, "state_only_expert_term", "sample") == "inverse_dynamics"  # absent from older models
        if not (asked or (self.state_only and self._state_only_expert_term_in_use() == "inverse_dynamics")):
            self.inverse_dynamics, self.inverse_dynamics_optimizer = None, None
            return
        net_arch = self.policy_kwargs.get("net_arch")
        if isinstance(net_arch, dict):
            net_arch = net_arch.get("qf")
        if net_arch is None:
            net_arch = [256, 256] if isinstance(self.action_space, spaces.Box) else [64, 64]
        model = InverseDynamicsModel(self.observation_space, self.action_space, list(net_arch)).to(self.device)
        self.inverse_dynamics = model
        # the critic's optimiser and learning rate (and so its weight decay), following the same schedule
        self.inverse_dynamics_optimizer = self.policy.optimizer_class(
            model.parameters(), lr=self.lr_schedule(1), **self.policy.optimizer_kwargs  # type: ignore[call-arg]
        )

    def _inverse_dynamics_optimizers(self) -> list[th.optim.Optimizer]:
        return [] if self.inverse_dynamics_optimizer is None else [self.inverse_dynamics_optimizer]

    def _inverse_dynamics_state_dicts(self) -> list[str]:
        return [] if self.inverse_dynamics is None else ["inverse_dynamics", "inverse_dynamics_optimizer"]

    def _expert_term_over_policy(self) -> bool:
        """Eq. 16's expert term over the policy's actions: state-only demos that no inverse dynamics model labels."""
        return self.state_only and self.inverse_dynamics is None

    def _label_expert_actions(self, batch: _Batch) -> tuple[_Batch, dict[str, th.Tensor]]:
        """With an inverse dynamics model and state-only demos: one step of the model on the batch's agent
        transitions, then the batch with its expert rows' actions replaced by the model's most likely ones."""
        if not self.state_only or self.inverse_dynamics is None:
            return batch, {}
        assert self.inverse_dynamics_optimizer is not None
        assert isinstance(batch.observations, th.Tensor) and isinstance(batch.next_observations, th.Tensor)
        n = batch.n_expert
        loss, accuracy = self.inverse_dynamics.loss(batch.observations[n:], batch.actions[n:], batch.next_observations[n:])
        self.inverse_dynamics_optimizer.zero_grad()
        loss.backward()
        self.inverse_dynamics_optimizer.step()
        labels = self.inverse_dynamics.label(batch.observations[:n], batch.next_observations[:n])
        terms = {"inverse_dynamics_loss": loss.detach()}
        if accuracy is not None:
            terms["inverse_dynamics_accuracy"] = accuracy
        actions = th.cat([labels.to(batch.actions.dtype), batch.actions[n:]], dim=0)
        return batch._replace(actions=actions), terms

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
        check_replay_buffer_class(self.replay_buffer_class)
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
        time_limit = getattr(self, "expert_time_limit", None)  # absent from models saved by sb3-iq 0.1.0
        selected = select_expert_data(expert_data, self.n_expert_trajectories, seed, time_limit)
        selected = channel_first_like(selected, self.observation_space)
        data = selected
        if self.expert_subsample != 1:
            jitter = getattr(self, "expert_subsample_jitter", False)  # absent from models saved by sb3-iq 0.1.0
            data = selected.subsample(self.expert_subsample, jitter=jitter, seed=seed)
        # Eq. 16: without the expert's actions the expert term takes the policy's own actions in the expert's states
        state_only = not data.has_actions  # set on the model only once every check has passed
        if state_only and self.state_only_refusal is not None:
            raise ValueError(self.state_only_refusal)
        if state_only and not self.online:
            raise ValueError(
                "the demonstrations hold states alone (no 'acts'): state-only imitation (Eq. 16) needs the agent's own "
                "transitions and is online only; pass online=True, or demos with actions"
            )
        if state_only and self._gradient_penalty_form() != "none":
            raise ValueError(
                f"gradient_penalty={self._gradient_penalty_form()!r} (divergence={self.divergence!r}) interpolates expert "
                "actions, which state-only demos do not have"
            )
        if state_only and getattr(self, "actor_bc_weight", 0.0) > 0:  # absent from models saved before it
            raise ValueError(
                f"actor_bc_weight={self.actor_bc_weight!r} clones the demos' actions, which state-only demos (no 'acts') "
                "do not have: use actor_bc_weight=0"
            )
        expert_term = getattr(self, "state_only_expert_term", "sample")  # absent from models saved before it
        if not state_only and expert_term not in ("auto", "sample"):
            raise ValueError(
                f"state_only_expert_term={expert_term!r} is a form of the expert term for demos without actions; these "
                "demos have actions ('acts'), which the expert term uses: leave it at 'auto'"
            )
        if state_only and self.value_term == "expert":
            # -E_E[E_pi Q(s, .) - gamma V(s')] + E_E[V(s) - gamma V(s')] = E_E[V(s) - E_pi Q(s, .)]: the policy's
            # entropy at the expert's states, whatever the policy does; only the agent's samples tell it apart.
            raise ValueError(
                "value_term='expert' with state-only demos (no 'acts') leaves nothing to imitate: with the policy's own "
                "actions in the expert's states the expert term and the value term cancel but for the policy's entropy. "
                "Use value_term='mixture' (the agent's transitions too), 'v0' or 'v0_expert'"
            )
        if self.batch_size > len(data):
            warnings.warn(
                f"batch_size={self.batch_size} is larger than the {len(data)} expert transitions: each batch repeats "
                "demo transitions (they are drawn with replacement). That is fine, but a smaller batch costs less.",
                stacklevel=2,
            )
        check_expert_obs_noise(getattr(self, "expert_obs_noise", 0.0), self.observation_space)
        # "v0" needs the trajectories' true first states, which a jittered subsample need not keep.
        expert_buffer = make_expert_buffer(
            data, self.observation_space, self.action_space, device=self.device, initial_obs=selected.initial_obs
        )
        self.expert_data, self.expert_buffer, self.state_only = expert_data, expert_buffer, state_only
        if self.inverse_dynamics is None:  # "auto" builds its labeller once demos without actions come
            self._setup_inverse_dynamics()

    def _excluded_save_params(self) -> list[str]:
        # The demonstrations are data, not model: they are not pickled into the zip.
        excluded = ["expert_data", "expert_buffer", "actor", "critic", "critic_target", "q_net", "q_net_target"]
        excluded += ["inverse_dynamics", "inverse_dynamics_optimizer"]  # saved as state dicts when there is one
        return [*super()._excluded_save_params(), *excluded]

    # ------------------------------------------------------------------ learning
    def learn(  # type: ignore[override]
        self: SelfIQLearn,
        total_timesteps: int,
        callback: MaybeCallback = None,
        log_interval: int | None = None,
        tb_log_name: str = "IQLearn",
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> SelfIQLearn:
        """Train: online, ``total_timesteps`` env steps; offline, ``total_timesteps`` gradient steps.

        Offline, callbacks are called once per gradient step (``num_timesteps`` counts gradient steps), so
        that ``EvalCallback`` and ``CheckpointCallback`` frequencies are in gradient steps, and ``log_interval``
        counts gradient steps too (default 1000). Online it counts episodes, as in SB3 (default 4).
        """
        if self.expert_buffer is None:
            raise ValueError("IQLearn needs expert demonstrations to train: pass expert_data=... or call set_expert_data()")
        if self._vec_normalize_env is not None and self._vec_normalize_env.norm_obs:
            # SB3 does not save VecNormalize's statistics with the model: remembered so that recover_reward on a
            # loaded model refuses raw observations instead of scoring them with a network trained on normalised ones.
            self.trained_on_normalized_obs = True
        if self.online:
            if self.env is None:
                raise ValueError("Online IQLearn needs an env: pass one, or use online=False to learn from the demos alone")
            self._allocate_replay_buffer()
            interval = ONLINE_LOG_INTERVAL if log_interval is None else log_interval
            return super().learn(total_timesteps, callback, interval, tb_log_name, reset_num_timesteps, progress_bar)
        interval = OFFLINE_LOG_INTERVAL if log_interval is None else log_interval
        return self._learn_offline(total_timesteps, callback, interval, tb_log_name, reset_num_timesteps, progress_bar)

    def _setup_learn(
        self,
        total_timesteps: int,
        callback: MaybeCallback = None,
        reset_num_timesteps: bool = True,
        tb_log_name: str = "run",
        progress_bar: bool = False,
    ) -> tuple[int, BaseCallback]:
        total_timesteps, callback = super()._setup_learn(
            total_timesteps, callback, reset_num_timesteps, tb_log_name, progress_bar
        )
        if self.offline_warmup_steps > 0 and self._n_updates == 0:
            self._warm_up_offline(self.offline_warmup_steps)
        return total_timesteps, callback

    def _warm_up_offline(self, gradient_steps: int) -> None:
        """``gradient_steps`` updates of the offline objective, before an online run collects anything."""
        if self.state_only:
            raise ValueError(
                "offline_warmup_steps needs the demos' actions: these demos are state-only, and state-only learning is"
                " online only"
            )
        online, value_term = self.online, self.value_term
        # The offline objective is the online one on expert rows alone with the value term over the expert's
        # transitions (Sec. 5.1): switching the two attributes selects it in _sample_batch and _critic_objective.
        self.online, self.value_term = False, "expert"
        try:
            self.train(gradient_steps=gradient_steps, batch_size=self.batch_size)
        finally:
            self.online, self.value_term = online, value_term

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
        callback.on_training_start(locals(), globals())
        last_dump = self.num_timesteps
        while self.num_timesteps < total_timesteps:
            self._update_current_progress_remaining(self.num_timesteps, total_timesteps)
            self.train(gradient_steps=1, batch_size=self.batch_size)
            self.num_timesteps += 1
            callback.update_locals(locals())
            if not callback.on_step():
                break
            if log_interval > 0 and self.num_timesteps % log_interval == 0:
                self._dump_offline_logs()
                last_dump = self.num_timesteps
        if log_interval > 0 and self.num_timesteps > last_dump:
            self._dump_offline_logs()  # the values of the last, partial interval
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
        noise = getattr(self, "expert_obs_noise", 0.0)  # absent from models saved before it
        if noise > 0:
            assert isinstance(self.expert_buffer, ExpertReplayBuffer)  # check_options refuses dict observations
            expert = self.expert_buffer.with_observation_noise(expert, noise, env=self._vec_normalize_env)
        if not self.online:
            return _Batch(expert.observations, expert.actions, expert.next_observations, expert.dones.flatten(), batch_size)
        assert self.replay_buffer is not None
        agent = self.replay_buffer.sample(batch_size, env=self._vec_normalize_env)
        if agent.discounts is not None:
            raise ValueError(
                f"{type(self.replay_buffer).__name__} returns n-step samples (discounts), which IQ-Learn's one-step "
                "objective cannot use: use SB3's ReplayBuffer (or DictReplayBuffer)"
            )
        # (B, ...) + (B, ...) -> (2B, ...)
        return _Batch(
            cat_obs(expert.observations, agent.observations),
            th.cat([expert.actions, agent.actions], dim=0),
            cat_obs(expert.next_observations, agent.next_observations),
            th.cat([expert.dones, agent.dones], dim=0).flatten(),
            batch_size,
        )

    def _initial_observations(self) -> PyTorchObs:
        assert self.expert_buffer is not None
        return self.expert_buffer.sample_initial_observations(self._vec_normalize_env)

    def _objective_settings(self) -> objective.ObjectiveSettings:
        return objective.ObjectiveSettings(
            divergence=self.divergence,
            alpha_chi=self.alpha_chi,
            gamma=self.gamma,
            value_term=self.value_term,
            terminal_value=self.terminal_value,
            online=self.online,
            chi2_covers_agent=self._chi2_covers_agent(),
            target_clip_bound=self._target_clip_bound(),
            # only "soft" uses it, and with a learned temperature it costs a device sync
            soft_absorbing_value=self._soft_absorbing_value() if self.terminal_value == "soft" else 0.0,
            absorbing_chi2_weight=float(self.absorbing_chi2_weight),
        )

    def _critic_objective(
        self,
        q_sa: th.Tensor,
        values: th.Tensor,
        next_values: th.Tensor,
        batch: _Batch,
        initial_values: th.Tensor | None,
        terminal_value: th.Tensor | None = None,
        terminal_value_target: th.Tensor | None = None,
        expert_q_variances: th.Tensor | None = None,
    ) -> dict[str, th.Tensor]:
        """The critic's loss terms from Q(s,a), V(s), V(s') over the concatenated batch (expert rows first), by
        :func:`sb3_iq.iq.objective.critic_objective` with this model's settings.

        ``terminal_value`` (with gradient) and ``terminal_value_target`` (bootstrapped, from the target network) are the
        absorbing state's learned value when ``terminal_value="learned"``; ``expert_q_variances`` the variance of Q
        over the policy's actions at the expert's states, where their ``q_sa`` is its mean (state-only, exact).
        """
        return objective.critic_objective(
            q_sa,
            values,
            next_values,
            batch.terminated,
            batch.n_expert,
            self._objective_settings(),
            initial_values,
            terminal_value,
            terminal_value_target,
            expert_q_variances,
        )

    def _gradient_penalty_form(self) -> str:
        """The gradient penalty in use (models saved before ``gradient_penalty`` existed had one for W1 alone)."""
        return getattr(self, "gradient_penalty", None) or default_gradient_penalty(self.divergence)

    def _gradient_penalty(self, batch: _Batch, q_of_inputs: Any) -> th.Tensor:
        """The gradient penalty at random interpolates of expert and agent inputs (Appendix B.1 for W1), by
        :func:`sb3_iq.iq.objective.interpolated_gradient_penalty`.

        ``q_of_inputs(obs, actions)`` returns Q at the given (flat) inputs, ``(B,)`` or ``(n_critics, B)``. Online
        the two ends are expert and agent samples; offline (no agent samples) they are an expert transition's s
        and s'.

        :return: ``(n_critics,)`` one penalty per Q-function (``(1,)`` for a single Q-network)
        """
        n = batch.n_expert
        assert isinstance(batch.observations, th.Tensor) and isinstance(batch.next_observations, th.Tensor)
        expert = (batch.observations[:n], batch.actions[:n])
        if self.online:
            other = (batch.observations[n:], batch.actions[n:])
        else:
            other = (batch.next_observations[:n], batch.actions[:n])
        return objective.interpolated_gradient_penalty(
            expert,
            other,
            q_of_inputs,
            self.lambda_gp,
            zero_centered=self._gradient_penalty_form() == "zero_centered",
            interpolate_actions=isinstance(self.action_space, spaces.Box),
            # models saved before the option existed penalised the raw inputs
            standardized=getattr(self, "gradient_penalty_inputs", "raw") == "standardized",
        )

    def _record_terms(self, terms: dict[str, th.Tensor], gradient_step: int) -> None:
        """Check every loss term is finite (one device sync for all of them) and add it to the logger's means.

        SB3's ``record_mean`` averages the values until the next dump (every ``log_interval`` episodes online, gradient
        steps offline), which writes them to stdout, CSV and TensorBoard.
        """
        names = list(terms)
        values = th.stack([terms[name].detach().reshape(()) for name in names]).tolist()
        bad = [name for name, value in zip(names, values, strict=True) if not math.isfinite(value)]
        if bad:
            raise NonFiniteLossError(
                f"{type(self).__name__}: non-finite {', '.join(bad)} at gradient step {self._n_updates + gradient_step} "
                f"(timestep {self.num_timesteps}); values: "
                + ", ".join(f"{name}={value}" for name, value in zip(names, values, strict=True))
                + ". Lower the learning rate, raise alpha_chi or ent_coef, or use a target network."
            )
        for name, value in zip(names, values, strict=True):
            self.logger.record_mean(f"train/{name}", value)

    def _end_train(self, gradient_steps: int) -> None:
        self._n_updates += gradient_steps
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")

    # ------------------------------------------------------------------ reward recovery
    def recover_reward(
        self,
        obs: np.ndarray | dict[str, np.ndarray],
        acts: np.ndarray | None,
        next_obs: np.ndarray | dict[str, np.ndarray],
        terminated: np.ndarray | None = None,
        relative_to_absorbing: bool = False,
    ) -> np.ndarray:
        """The learned reward of transitions, Eq. 11: ``r(s, a, s') = Q(s, a) - gamma V(s')``.

        Without actions (``acts=None``, as a state-only model learns it, Eq. 16) it is the reward of ``(s, s')``:
        ``E_{a~pi}[Q(s, a)] - gamma V(s')``. Inputs are as the env gives them (raw observations, actions in the env's
        action space); they are normalised with the model's ``VecNormalize`` statistics when it has them (a loaded
        model trained on normalised observations needs them back: load it with ``env=`` a ``VecNormalize``), and
        actions outside a ``Box`` are clipped to it, as the env does. V(s') is clipped as the critic's targets were
        (``target_clip``). With continuous actions V(s') (and ``E_pi[Q(s, .)]`` without actions) is an average over 16
        actions drawn from the policy with torch's global generator: seed it (``torch.manual_seed``) for rewards that
        repeat exactly.

        :param obs: (N, *obs_shape) observations s
        :param acts: (N, *act_shape) actions a, or None
        :param next_obs: (N, *obs_shape) next observations s'
        :param terminated: (N,) true where s' is terminal (V(s') = 0 there, or the learned absorbing value with
            ``terminal_value="learned"``); default: none terminal
        :param relative_to_absorbing: subtract the absorbing state's own reward (:meth:`absorbing_reward`) from every
            transition's. The model's MDP goes on after a termination, in an absorbing state that earns that reward at
            every step; an env that ends the episode there drops that stream, which favours or penalises ending early
            by an amount the model did not learn. Shifted so that the absorbing reward is 0, every return changes by
            the same constant and nothing is dropped at a termination: the reward to train an agent on with episodes
            that end (what :class:`~sb3_iq.RecoveredRewardWrapper` gives by default).
        :return: (N,) implicit rewards
        """
        self.policy.set_training_mode(False)
        norm = self._vec_normalize_env
        if norm is None and getattr(self, "trained_on_normalized_obs", False):
            raise ValueError(
                "recover_reward: this model was trained on observations normalised by VecNormalize, whose statistics are"
                " not saved with the model; give them back first (IQLearn.load(path, env=VecNormalize.load(stats_path,"
                " venv)) or model.set_env(vec_normalize_env)), or the rewards are those of unnormalised observations"
            )
        obs_t, _ = self.policy.obs_to_tensor(norm.normalize_obs(obs) if norm is not None else obs)
        next_t, _ = self.policy.obs_to_tensor(norm.normalize_obs(next_obs) if norm is not None else next_obs)
        n = batch_size_of(obs_t)
        acts_t = None
        if acts is not None:
            acts = np.array(acts)
            if isinstance(self.action_space, spaces.Box):
                # The env clips out-of-bounds actions before acting, and Q was trained on actions within them
                acts = np.clip(acts.reshape(-1, *self.action_space.shape), self.action_space.low, self.action_space.high)
                acts = self.policy.scale_action(acts)
            acts_t = th.as_tensor(acts, device=self.device).reshape(n, -1)
        done = np.zeros(n, dtype=np.float32) if terminated is None else np.asarray(terminated, dtype=np.float32).reshape(n)
        with th.no_grad():
            q_sa, next_values = self._q_and_next_value(obs_t, acts_t, next_t)
            done_t = th.as_tensor(done, device=self.device)
            terminal_value = self._terminal_value_for_rewards()
            bound = self._target_clip_bound()
            if bound is not None:
                # the reward the critic was trained on: its targets bootstrap a clipped V(s') (target_clip)
                next_values = next_values.clamp(-bound, bound)
                terminal_value = None if terminal_value is None else terminal_value.clamp(-bound, bound)
            if terminal_value is not None:
                next_values = th.where(done_t.bool(), terminal_value.reshape(()).expand_as(next_values), next_values)
                done_t = th.zeros_like(done_t)
            rewards = losses.implicit_reward(q_sa, next_values, done_t, self.gamma)
        if relative_to_absorbing:
            rewards = rewards - self.absorbing_reward()
        return rewards.cpu().numpy()

    def absorbing_reward(self) -> float:
        """The implicit reward ``(1 - gamma) V_a`` of the absorbing state after a termination, earned at every step
        there: with ``terminal_value="learned"`` the learned one; 0 otherwise (``"zero"``: V = 0 there; ``"soft"``: the
        absorbing state's reward is 0, its value is the entropy's; ``"bounds"`` and ``"failure"``: rewards are
        recovered with V = 0 there, the fixed values being a device of training)."""
        if self.terminal_value != "learned":
            return 0.0
        value = self._terminal_value_for_rewards()
        assert value is not None
        bound = self._target_clip_bound()
        if bound is not None:  # as the critic's targets bootstrap it
            value = value.clamp(-bound, bound)
        return float((1.0 - self.gamma) * value.detach().reshape(()).item())

    def _terminal_value_for_rewards(self) -> th.Tensor | None:
        """V(s') after a termination for :meth:`recover_reward` (None: V = 0 there)."""
        if self.terminal_value == "soft":
            return th.tensor(self._soft_absorbing_value(), device=self.device)
        return None

    def _soft_absorbing_value(self) -> float:
        """``alpha H_max / (1 - gamma)``: the soft Bellman value ``V = alpha log sum_a exp(Q/alpha)`` of an absorbing
        state with reward 0 where every action is alike (``Q = gamma V`` for each)."""
        return float(self._current_temperature()) * self._max_entropy() / (1.0 - self.gamma)

    def _q_and_next_value(
        self, obs: PyTorchObs, actions: th.Tensor | None, next_obs: PyTorchObs
    ) -> tuple[th.Tensor, th.Tensor]:
        """Q(s, a) (``E_{a~pi}[Q(s, a)]`` when ``actions`` is None) and V(s'), for :meth:`recover_reward`."""
        raise NotImplementedError

    # ------------------------------------------------------------------ files
    def save(
        self,
        path: str | pathlib.Path | io.BufferedIOBase,
        exclude: Any = None,
        include: Any = None,
    ) -> None:
        """SB3's ``save``, written atomically: to a temporary file beside ``path``, then renamed over it.

        A kill during the save leaves the previous file (or none), never a truncated one. As with SB3, ``.zip`` is
        appended to a path without a suffix.
        """
        if not isinstance(path, str | pathlib.Path):
            super().save(path, exclude=exclude, include=include)
            return
        path = pathlib.Path(path)
        if path.suffix == "":
            path = path.with_suffix(".zip")
        with atomic_write(path) as file:
            super().save(file, exclude=exclude, include=include)  # type: ignore[arg-type]

    def save_replay_buffer(self, path: str | pathlib.Path | io.BufferedIOBase) -> None:
        """SB3's ``save_replay_buffer``, written atomically (``.pkl`` appended to a path without a suffix).

        A model without a replay buffer (offline, or online before training) writes nothing and warns, where SB3 raises:
        RL Zoo's ``--save-replay-buffer`` then ends an offline run as it ends without the flag.
        """
        if self.replay_buffer is None:
            warnings.warn(
                f"{path}: no replay buffer written: this model has none (offline training never fills one; online, it "
                "is allocated when training starts)",
                stacklevel=2,
            )
            return
        if not isinstance(path, str | pathlib.Path):
            super().save_replay_buffer(path)
            return
        path = pathlib.Path(path)
        if path.suffix == "":
            path = path.with_suffix(".pkl")
        with atomic_write(path) as file:
            super().save_replay_buffer(file)  # type: ignore[arg-type]

    @classmethod
    def load(  # type: ignore[override]
        cls: type[SelfIQLearn],
        path: str | pathlib.Path | io.BufferedIOBase,
        env: GymEnv | None = None,
        device: th.device | str = "auto",
        custom_objects: dict[str, Any] | None = None,
        print_system_info: bool = False,
        force_reset: bool = True,
        **kwargs: Any,
    ) -> SelfIQLearn:
        """Load a saved model as the variant it was saved as (see SB3's ``BaseAlgorithm.load``).

        Pass ``expert_data=`` to go on training; prediction needs no demonstrations. Like every SB3 model zip, the
        file holds pickled Python objects that run code when loaded: load only files you trust.

        :raises ValueError: when the file is not a complete model zip, or was saved by another algorithm or variant
        """
        options: dict[str, Any] = dict(
            env=env, device=device, custom_objects=custom_objects, print_system_info=print_system_info, force_reset=force_reset
        )
        data = read_model_data(path, device, custom_objects)
        saved = data.get("sb3_iq_class")
        # The class that picks the variant: IQLearn itself (or SQIL), the first one up the MRO without variant defaults
        family: Any = cls
        if cls.variant_defaults:
            family = next(c for c in cls.__mro__[1:] if not getattr(c, "variant_defaults", True))
        if saved is None and not all(key in data for key in IQ_DATA_KEYS):
            raise ValueError(f"{path}: is {describe_model(data)}, which {cls.__name__}.load cannot load: use that class")
        try:
            variant = family._variant_for(data["action_space"])
        except (KeyError, ValueError) as err:
            raise ValueError(f"{path}: is not a model {family.__name__}.load can load ({err})") from err
        if saved is not None and saved != variant.__name__:
            raise ValueError(f"{path}: is {describe_model(data)}, which {cls.__name__}.load cannot load: use that class")
        if cls.variant_defaults and variant is not cls:
            raise ValueError(
                f"{path}: is a {variant.__name__} model, not a {cls.__name__} one: load it with {variant.__name__}"
            )
        if isinstance(path, io.BufferedIOBase):
            path.seek(0)
        return super(IQLearn, variant).load(path, **options, **kwargs)  # type: ignore[return-value]


__all__ = ["IQLearn", "NonFiniteLossError", "batch_size_of", "cat_obs"]
