"""IQLearn's arguments: their checks, and how the ones left as None resolve to a variant's defaults.

Kept apart from :mod:`sb3_iq.iq.base` so that the errors a user meets for a bad argument read in one place.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.buffers import NStepReplayBuffer
from stable_baselines3.common.utils import LinearSchedule
from stable_baselines3.her.her_replay_buffer import HerReplayBuffer

from sb3_iq.iq import losses
from sb3_iq.iq.inverse_dynamics import check_observation_space as check_inverse_dynamics_observations

if TYPE_CHECKING:
    from sb3_iq.iq.base import IQLearn

#: The inputs whose gradient the penalty takes (``gradient_penalty_inputs``).
GRADIENT_PENALTY_INPUTS: tuple[str, ...] = ("raw", "standardized")


#: The values of ``state_only_expert_term``
STATE_ONLY_EXPERT_TERMS = ("auto", "sample", "expectation", "inverse_dynamics")


def check_options(model: IQLearn) -> None:
    """Raise ``ValueError`` naming the argument and its value for any option, or pair of options, out of range."""
    if model.divergence not in losses.DIVERGENCES:
        raise ValueError(f"divergence={model.divergence!r} is not one of {losses.DIVERGENCES}")
    if model.value_term not in losses.VALUE_TERMS:
        raise ValueError(f"value_term={model.value_term!r} is not one of {losses.VALUE_TERMS}")
    if model.value_term == "mixture" and not model.online:
        raise ValueError("value_term='mixture' needs agent samples: use 'expert' or 'v0' offline")
    if model.alpha_chi <= 0:
        raise ValueError(f"alpha_chi must be > 0, got {model.alpha_chi}")
    if model.target_update_interval < 1:
        raise ValueError(f"target_update_interval must be >= 1, got {model.target_update_interval}")
    if not 0 < model.tau <= 1:
        raise ValueError(f"tau must be in (0, 1], got {model.tau}")
    if isinstance(model.ent_coef, str) and not _is_auto_ent_coef(model.ent_coef):
        raise ValueError(
            f"ent_coef must be a positive float, 'auto' or 'auto_<init>' with a float <init> > 0 (e.g. 'auto_0.1'), "
            f"got {model.ent_coef!r}"
        )
    if not isinstance(model.ent_coef, str) and float(model.ent_coef) <= 0:
        raise ValueError(f"ent_coef must be > 0, got {model.ent_coef}")
    check_replay_buffer_class(model.replay_buffer_class)
    if model.gradient_penalty not in losses.GRADIENT_PENALTIES:
        raise ValueError(
            f"gradient_penalty must be one of {losses.GRADIENT_PENALTIES} or None, got {model.gradient_penalty!r}"
        )
    if model.divergence == "w1" and model.gradient_penalty == "none":
        raise ValueError(
            'divergence="w1" needs a 1-Lipschitz Q, which its gradient penalty enforces: gradient_penalty="none" '
            'leaves the objective unbounded; use "one_centered" (WGAN-GP, the default for w1) or "zero_centered"'
        )
    if isinstance(model.lambda_gp, bool) or not float(model.lambda_gp) >= 0:
        raise ValueError(f"lambda_gp must be a number >= 0, got {model.lambda_gp!r}")
    if model.gradient_penalty_inputs not in GRADIENT_PENALTY_INPUTS:
        raise ValueError(
            f"gradient_penalty_inputs must be one of {GRADIENT_PENALTY_INPUTS}, got {model.gradient_penalty_inputs!r}"
        )
    if model.terminal_value not in ("zero", "learned", "soft", "bounds", "failure"):
        raise ValueError(
            f"terminal_value must be 'zero', 'learned', 'soft', 'bounds' or 'failure', got {model.terminal_value!r}"
        )
    if model.terminal_value in ("bounds", "failure"):
        if model.gamma >= 1:
            raise ValueError(
                f"terminal_value={model.terminal_value!r} fixes V after a termination at +-r_max / (1 - gamma):"
                " it needs gamma < 1"
            )
        if model.divergence not in losses.REWARD_BOUNDED_DIVERGENCES:
            raise ValueError(
                f"terminal_value={model.terminal_value!r} needs a divergence that bounds the reward"
                f" {losses.REWARD_BOUNDED_DIVERGENCES},"
                f" got divergence={model.divergence!r}"
            )
    if model.terminal_value == "soft" and model.gamma >= 1:
        raise ValueError("terminal_value='soft' is alpha H_max / (1 - gamma): it needs gamma < 1")
    if model.terminal_value == "learned" and model.gamma >= 1:
        raise ValueError("terminal_value='learned' learns (1 - gamma) V of the absorbing state: it needs gamma < 1")
    if model.gamma >= 1 and model.divergence == "tv":
        raise ValueError("divergence='tv' bounds Q by (r_max + alpha H_max) / (1 - gamma): it needs gamma < 1")
    if model.gamma >= 1 and model.target_clip == "auto":
        raise ValueError(
            "target_clip='auto' clips V(s') at (r_max + alpha H_max) / (1 - gamma): it needs gamma < 1; pass "
            "target_clip='none' or a bound"
        )
    if model.optimize_memory_usage:
        # SB3's memory-efficient buffer keeps no next observations, and refuses to tell time limits from terminations
        raise ValueError(
            "optimize_memory_usage=True: SB3's memory-efficient replay buffer works only with "
            "handle_timeout_termination=False, which stores every time limit as a termination, and IQ-Learn's reward "
            "r = Q(s, a) - gamma V(s') would then take V(s') = 0 at each. Use optimize_memory_usage=False (the default)"
        )
    clip = model.target_clip
    if clip is not None and clip != "auto" and (isinstance(clip, str) or not float(clip) > 0):
        raise ValueError(f"target_clip must be a number > 0, 'auto', 'none' or None, got {model.target_clip!r}")
    if model.target_clip == "auto":
        losses.reward_bound(model.divergence, model.alpha_chi, model._chi2_covers_agent())  # raises for other distances
    if isinstance(model.absorbing_chi2_weight, bool) or not float(model.absorbing_chi2_weight) > 0:
        raise ValueError(f"absorbing_chi2_weight must be a number > 0, got {model.absorbing_chi2_weight!r}")
    if float(model.absorbing_chi2_weight) != 1.0 and (model.terminal_value != "learned" or model.divergence != "chi2"):
        raise ValueError(
            f"absorbing_chi2_weight={model.absorbing_chi2_weight!r} weighs the chi^2 regulariser on the absorbing state's"
            f" own rows: it needs terminal_value='learned' and divergence='chi2', got terminal_value="
            f"{model.terminal_value!r} and divergence={model.divergence!r}"
        )
    if model.averaged_policy_tau is not None and not 0 < float(model.averaged_policy_tau) <= 1:
        raise ValueError(f"averaged_policy_tau must be in (0, 1] or None, got {model.averaged_policy_tau!r}")
    delay = model.policy_delay
    if isinstance(delay, bool) or not isinstance(delay, (int, np.integer)) or delay < 1:
        raise ValueError(f"policy_delay must be an integer >= 1, got {delay!r}")
    if delay != 1 and not isinstance(model.action_space, spaces.Box):
        raise ValueError(
            f"policy_delay={delay!r} delays the actor's updates of the continuous (SAC-style) variant; with "
            f"{type(model.action_space).__name__} actions there is no actor: the policy is softmax(Q / alpha)"
        )
    weight = model.actor_bc_weight
    if isinstance(weight, bool) or not isinstance(weight, (int, float)) or not weight >= 0 or not np.isfinite(weight):
        raise ValueError(f"actor_bc_weight must be a number >= 0, got {weight!r}")
    if weight > 0 and not isinstance(model.action_space, spaces.Box):
        raise ValueError(
            f"actor_bc_weight={weight!r} clones the demos' actions into the actor of the continuous (SAC-style) variant; "
            f"with {type(model.action_space).__name__} actions there is no actor: the policy is softmax(Q / alpha), and "
            "value_term='expert' already puts the demos' log-likelihood in the objective"
        )
    expert_term = model.state_only_expert_term
    if expert_term not in STATE_ONLY_EXPERT_TERMS:
        raise ValueError(
            f"state_only_expert_term must be 'auto', 'sample', 'expectation' or 'inverse_dynamics', got {expert_term!r}"
        )
    if expert_term == "inverse_dynamics" and model.observation_space is not None:
        check_inverse_dynamics_observations(model.observation_space)
    if expert_term == "expectation" and not isinstance(model.action_space, spaces.Discrete):
        raise ValueError(
            f"state_only_expert_term='expectation' sums over a discrete policy's actions; with "
            f"{type(model.action_space).__name__} actions the expert term takes one action from the actor: use 'sample'"
        )
    if expert_term == "expectation" and model.divergence not in losses.EXACT_EXPECTATION_DIVERGENCES:
        raise ValueError(
            "state_only_expert_term='expectation' has a closed form for divergence 'chi2' or 'tv' only, got "
            f"divergence={model.divergence!r}: use 'sample'"
        )
    check_expert_obs_noise(model.expert_obs_noise, getattr(model, "observation_space", None))
    warmup = model.offline_warmup_steps
    if isinstance(warmup, bool) or not isinstance(warmup, int) or warmup < 0:
        raise ValueError(f"offline_warmup_steps must be an integer >= 0, got {warmup!r}")
    if warmup > 0 and not model.online:
        raise ValueError(
            f"offline_warmup_steps={warmup} warms an online run up on the demos alone: offline, every step is such a step"
        )


def check_expert_obs_noise(noise: Any, observation_space: spaces.Space | None) -> None:
    """``expert_obs_noise``: a number >= 0, and above 0 only with flat ``Box`` observations (None: not known yet)."""
    if isinstance(noise, bool) or not isinstance(noise, int | float) or not noise >= 0 or not np.isfinite(noise):
        raise ValueError(f"expert_obs_noise must be a number >= 0, got {noise!r}")
    space = observation_space
    if noise > 0 and space is not None and not (isinstance(space, spaces.Box) and len(space.shape) == 1):
        raise ValueError(
            f"expert_obs_noise={noise!r} adds noise to flat Box observations, in units of the demos' spread; the "
            f"observation space is {space}: use expert_obs_noise=0"
        )


def _is_auto_ent_coef(ent_coef: str) -> bool:
    """``"auto"``, or ``"auto_<init>"`` with ``<init>`` a float > 0 (SAC's spelling of a learned temperature)."""
    if ent_coef == "auto":
        return True
    prefix, _, init = ent_coef.partition("_")
    try:
        return prefix == "auto" and float(init) > 0
    except ValueError:
        return False


def check_batch_size(batch_size: Any) -> None:
    if batch_size is None:
        return
    if isinstance(batch_size, bool) or not isinstance(batch_size, int | np.integer) or batch_size <= 0:
        raise ValueError(f"batch_size must be an int > 0 (per source), got {batch_size!r}")


def default_gradient_penalty(divergence: str) -> str:
    """W1 needs its Lipschitz penalty (WGAN-GP's, one-centred); the other distances need none."""
    return "one_centered" if divergence == "w1" else "none"


def resolve_target_clip(target_clip: float | str | None, default: float | str | None, divergence: str) -> float | str | None:
    """The clip a model trains with: None (no clip), a bound, or ``"auto"``.

    ``None`` takes the variant's default, ``"auto"`` only where the divergence bounds the reward (chi^2, TV); ``"none"``
    asks for no clip where the default has one.
    """
    if target_clip is None:
        return default if default != "auto" or divergence in losses.REWARD_BOUNDED_DIVERGENCES else None
    if isinstance(target_clip, str) and target_clip == "none":
        return None
    return target_clip


def resolve_weight_decay(weight_decay: float | None, policy_kwargs: dict[str, Any] | None, default: float) -> float:
    """The optimisers' weight decay: the argument, else ``policy_kwargs["optimizer_kwargs"]``'s, else the default."""
    given = (policy_kwargs or {}).get("optimizer_kwargs", {}).get("weight_decay")
    if weight_decay is None:
        return float(given) if given is not None else float(default)
    if not isinstance(weight_decay, float | int) or not weight_decay >= 0:
        raise ValueError(f"weight_decay must be a number >= 0, got {weight_decay!r}")
    if given is not None and float(given) != float(weight_decay):
        raise ValueError(
            f"weight_decay={weight_decay} and policy_kwargs['optimizer_kwargs']['weight_decay']={given} disagree: give one"
        )
    return float(weight_decay)


def resolve_actor_learning_rate(value: Any) -> Any:
    """The actor's learning rate: a number, a schedule, None (the variant's default), or RL Zoo's ``"lin_<x>"``.

    RL Zoo turns ``lin_<x>`` strings into linear schedules for ``learning_rate`` only, so ``actor_learning_rate:
    lin_3e-5`` in a YAML arrives here as the string; it means the same schedule, ``x`` times the progress remaining.
    """
    if not isinstance(value, str):
        return value
    head, _, rest = value.partition("_")
    try:
        initial = float(rest) if head == "lin" else None
    except ValueError:
        initial = None
    if initial is None or not initial > 0:
        raise ValueError(
            f"actor_learning_rate={value!r}: expected a number, a schedule, or 'lin_<x>' (RL Zoo's linear schedule from "
            "x > 0 down to 0)"
        )
    return LinearSchedule(initial, 0.0, 1.0)


def check_gamma(gamma: Any) -> None:
    # 0 is allowed: it removes the dynamics from the objective (the paper's ablation, Appendix E.2)
    if not isinstance(gamma, float | int | np.floating) or not 0 <= float(gamma) <= 1:
        raise ValueError(f"gamma must be in [0, 1], got {gamma!r}")


def check_replay_buffer_class(replay_buffer_class: type | None) -> None:
    if replay_buffer_class is None:
        return
    if issubclass(replay_buffer_class, NStepReplayBuffer):
        raise ValueError(
            f"replay_buffer_class={replay_buffer_class.__name__} gives n-step returns, which IQ-Learn's one-step objective "
            "(r = Q(s,a) - gamma V(s')) cannot use: use SB3's ReplayBuffer (the default)"
        )
    if issubclass(replay_buffer_class, HerReplayBuffer):
        raise ValueError(
            "replay_buffer_class=HerReplayBuffer relabels goals and env rewards; IQ-Learn learns its reward from the "
            "demonstrations and would imitate relabelled, never-demonstrated goals: use SB3's DictReplayBuffer"
        )
