"""What a trained IQ-Learn model makes of demos it was and was not trained on.

For a model (a saved zip, or a checkpoint of ``grid.py run --checkpoints``) and the demo file it learned from, prints
the mean implicit reward per step (Eq. 11, ``model.recover_reward``) on the run's own demos (drawn as the grid draws
them: ``n`` whole trajectories chosen by ``seed``), on the file's other demos, and on the agent's latest transitions
when a replay buffer is given; how closely the greedy policy reproduces the actions of the run's demos; and a few
episodes of the greedy policy; how many of the run's demos end in a termination (a goal, or on envs that end an
episode on failure a fall of the expert's, which ``terminal_value`` "learned" and "bounds" take for a wanted end). A
reward that is high on the run's demos only marks those trajectories, not the task::

    python benchmarks/demo_rewards.py MODEL.zip --demos LunarLanderContinuous-v3 --n 1 --seed 0 \\
        [--replay-buffer rl_model_replay_buffer_75000_steps.pkl] [--episodes 4] [--results FILE.jsonl]

With a replay buffer it also shows what the critic makes of the agent's terminations (falls, on envs that end an
episode on failure): the absorbing state's reward ``(1 - gamma) V_a``, earned at every step after a termination (0
unless ``terminal_value="learned"``), the reward of the terminating transitions among those scored and of the
``BEFORE_FALL`` steps before each. A terminating transition that earns more than the agent's other transitions, with
an absorbing reward not below theirs, rewards the agent for falling. ``Q(s0, pi(s0))`` at the demos' first states is
printed beside ``2 alpha_chi / (1 - gamma)``, the bound that chi^2's rewards (at most ``2 alpha_chi``) put on Q.
``--results`` appends every figure as one JSON line.
"""

from __future__ import annotations

import argparse
import json

import gymnasium as gym
import numpy as np
import torch as th
from gymnasium import spaces
from provenance import provenance
from stable_baselines3.common.save_util import load_from_pkl

from sb3_iq import IQLearn, expert_data_path
from sb3_iq.data import ExpertData

BEFORE_FALL = 20  # steps before a termination whose rewards are averaged


def action_agreement(model: IQLearn, data: ExpertData) -> str:
    """Greedy actions against the demo's: mean absolute error (Box) or accuracy (Discrete)."""
    assert data.acts is not None
    actions, _ = model.predict(data.obs, deterministic=True)
    if isinstance(model.action_space, spaces.Discrete):
        return f"accuracy {np.mean(actions.reshape(-1) == data.acts.reshape(-1)):.3f}"
    return f"mean absolute action error {np.mean(np.abs(actions - data.acts.reshape(actions.shape))):.4f}"


def reward_line(name: str, rewards: np.ndarray) -> str:
    return f"{name}: {len(rewards)} transitions, implicit reward per step {rewards.mean():+.3f}"


def termination_figures(
    model: IQLearn, rewards: np.ndarray, terminated: np.ndarray, dones: np.ndarray
) -> dict[str, float | int | None]:
    """The absorbing reward and the agent's (N,) rewards at its terminations and in the ``BEFORE_FALL`` steps of the
    same episode before each; ``dones`` (N,) marks every episode end, truncations included."""
    falls = np.flatnonzero(terminated)
    ends = np.flatnonzero(dones)
    before = []
    for fall in falls:
        previous_end = ends[ends < fall]
        start = max(fall - BEFORE_FALL, previous_end[-1] + 1 if len(previous_end) else 0)
        before.append(np.arange(start, fall))
    before_rows = np.concatenate(before) if before else np.zeros(0, dtype=int)
    return {
        "absorbing_reward": model.absorbing_reward(),
        "terminations": len(falls),
        "reward_terminating": float(rewards[falls].mean()) if len(falls) else None,
        "reward_before_termination": float(rewards[before_rows].mean()) if len(before_rows) else None,
    }


def first_state_q(model: IQLearn, data: ExpertData) -> float:
    """Mean ``Q(s0, pi(s0))``, the greedy action's (the lowest critic's), over the demos' first observations."""
    first = np.asarray(data.initial_obs)
    obs_t, _ = model.policy.obs_to_tensor(first)
    actions, _ = model.predict(first, deterministic=True)
    with th.no_grad():
        if isinstance(model.action_space, spaces.Box):
            scaled = th.as_tensor(model.policy.scale_action(np.asarray(actions)), dtype=th.float32)  # as the critic takes them
            q = th.stack(model.critic(obs_t, scaled)).min(dim=0).values
        else:
            q = model.policy.q_values(obs_t).gather(1, th.as_tensor(actions).long().reshape(-1, 1))
    return float(q.mean())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("model", help="a model zip of sb3_iq.IQLearn")
    parser.add_argument("--demos", required=True, help="the demo file the model learned from (a name or a path)")
    parser.add_argument("--n", type=int, required=True, help="how many whole demos the run drew")
    parser.add_argument("--seed", type=int, required=True, help="the run's seed (it chose the demos)")
    parser.add_argument("--replay-buffer", help="the run's replay buffer (.pkl), for the agent's own transitions")
    parser.add_argument("--agent-transitions", type=int, default=5000, help="the latest transitions of the buffer to score")
    parser.add_argument("--episodes", type=int, default=4, help="greedy episodes to play (seeded 100, 101, ...)")
    parser.add_argument("--results", help="append the figures as one JSON line to this file")
    args = parser.parse_args()
    th.set_num_threads(1)

    model = IQLearn.load(args.model, device="cpu")
    every = ExpertData.load(expert_data_path(args.demos))
    own = every.select_trajectories(args.n, seed=args.seed)  # as ExpertData.load(..., n_trajectories=n, seed=seed)
    # The run's trajectories, told apart in the whole file by their first observations
    own_starts = np.asarray(own.initial_obs)
    starts = np.asarray(every.initial_obs)
    is_own = np.array([np.any(np.all(start == own_starts, axis=-1)) for start in starts])
    others = ~is_own[every.trajectory_ids]
    figures: dict[str, object] = {"model": args.model, "demos": args.demos, "n": args.n, "seed": args.seed}
    own_rewards = model.recover_reward(own.obs, own.acts, own.next_obs, own.terminated)
    other_rewards = model.recover_reward(
        every.obs[others], every.acts[others], every.next_obs[others], every.terminated[others]
    )
    figures.update(reward_own_demos=float(own_rewards.mean()), reward_other_demos=float(other_rewards.mean()))
    print(reward_line(f"the run's {args.n} demos", own_rewards))
    # A demo that ends in a termination marks what follows as the expert's: a goal, or a fall the expert did not mean
    own_ends = int(own.terminated.sum())
    figures["own_demos_terminated"] = own_ends
    print(f"  {own_ends} of them end in a termination; {action_agreement(model, own)}")
    print(reward_line(f"the file's {int((~is_own).sum())} other demos", other_rewards))
    figures.update(q_first_states=first_state_q(model, own))
    bound = 2 * float(model.alpha_chi) / (1 - model.gamma) if model.divergence == "chi2" else None
    print(f"Q(s0, pi(s0)) at the run's demos' first states: {figures['q_first_states']:.2f}"
          + (f" (chi^2 bound 2 alpha_chi / (1 - gamma) = {bound:.0f})" if bound is not None else ""))  # fmt: skip
    if args.replay_buffer:
        buffer = load_from_pkl(args.replay_buffer)
        end = buffer.buffer_size if buffer.full else buffer.pos
        rows = slice(max(0, end - args.agent_transitions), end)
        obs, next_obs = buffer.observations[rows, 0], buffer.next_observations[rows, 0]
        acts, dones = buffer.actions[rows, 0], buffer.dones[rows, 0]
        if isinstance(model.action_space, spaces.Box):
            acts = model.policy.unscale_action(acts)  # the buffer keeps actions scaled to [-1, 1]
        timeouts = getattr(buffer, "timeouts", None)
        terminated = dones * (1 - timeouts[rows, 0]) if timeouts is not None else dones
        agent_rewards = model.recover_reward(obs, acts, next_obs, terminated)
        print(reward_line("the agent's latest transitions", agent_rewards))
        ends = termination_figures(model, agent_rewards, terminated, dones)
        figures.update(reward_agent=float(agent_rewards.mean()), agent_transitions=len(agent_rewards), **ends)
        print(f"  absorbing reward (1 - gamma) V_a {ends['absorbing_reward']:+.3f}; {ends['terminations']} terminations")
        if ends["terminations"]:
            print(f"  terminating transitions: implicit reward {ends['reward_terminating']:+.3f}")
        if ends["reward_before_termination"] is not None:
            print(f"  the up to {BEFORE_FALL} steps before each: implicit reward {ends['reward_before_termination']:+.3f}")
    env_id = every.metadata.get("env_id")
    if not env_id:
        raise SystemExit(f"{args.demos}: the demo file names no env_id, so there is no env to play episodes in")
    env = gym.make(env_id)
    returns = []
    for episode in range(args.episodes):
        obs, _ = env.reset(seed=100 + episode)
        total, steps, terminated, truncated = 0.0, 0, False, False
        while not (terminated or truncated):
            action, _ = model.predict(obs, deterministic=True)
            obs, reward, terminated, truncated, _ = env.step(action)
            total, steps = total + float(reward), steps + 1
        print(f"episode {episode}: return {total:.1f} in {steps} steps ({'terminated' if terminated else 'truncated'})")
        returns.append(total)
    figures["episode_returns"] = returns
    if args.results:
        with open(args.results, "a") as out:
            out.write(json.dumps({**figures, **provenance()}) + "\n")


if __name__ == "__main__":
    main()
