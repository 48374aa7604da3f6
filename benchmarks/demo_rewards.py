"""What a trained IQ-Learn model makes of demos it was and was not trained on.

For a model (a saved zip, or a checkpoint of ``grid.py run --checkpoints``) and the demo file it learned from, prints
the mean implicit reward per step (Eq. 11, ``model.recover_reward``) on the run's own demos (drawn as the grid draws
them: ``n`` whole trajectories chosen by ``seed``), on the file's other demos, and on the agent's latest transitions
when a replay buffer is given; how closely the greedy policy reproduces the actions of the run's demos; and a few
episodes of the greedy policy. A reward that is high on the run's demos only marks those trajectories, not the task::

    python benchmarks/demo_rewards.py MODEL.zip --demos LunarLanderContinuous-v3 --n 1 --seed 0 \\
        [--replay-buffer rl_model_replay_buffer_75000_steps.pkl] [--episodes 4]
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.save_util import load_from_pkl

from sb3_iq import IQLearn, expert_data_path
from sb3_iq.data import ExpertData


def action_agreement(model: IQLearn, data: ExpertData) -> str:
    """Greedy actions against the demo's: mean absolute error (Box) or accuracy (Discrete)."""
    assert data.acts is not None
    actions, _ = model.predict(data.obs, deterministic=True)
    if isinstance(model.action_space, spaces.Discrete):
        return f"accuracy {np.mean(actions.reshape(-1) == data.acts.reshape(-1)):.3f}"
    return f"mean absolute action error {np.mean(np.abs(actions - data.acts.reshape(actions.shape))):.4f}"


def reward_line(name: str, model: IQLearn, obs, acts, next_obs, terminated) -> str:
    rewards = model.recover_reward(obs, acts, next_obs, terminated)
    return f"{name}: {len(rewards)} transitions, implicit reward per step {rewards.mean():+.3f}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("model", help="a model zip of sb3_iq.IQLearn")
    parser.add_argument("--demos", required=True, help="the demo file the model learned from (a name or a path)")
    parser.add_argument("--n", type=int, required=True, help="how many whole demos the run drew")
    parser.add_argument("--seed", type=int, required=True, help="the run's seed (it chose the demos)")
    parser.add_argument("--replay-buffer", help="the run's replay buffer (.pkl), for the agent's own transitions")
    parser.add_argument("--agent-transitions", type=int, default=5000, help="the latest transitions of the buffer to score")
    parser.add_argument("--episodes", type=int, default=4, help="greedy episodes to play (seeded 100, 101, ...)")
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
    print(reward_line(f"the run's {args.n} demos", model, own.obs, own.acts, own.next_obs, own.terminated))
    print(f"  {action_agreement(model, own)}")
    print(reward_line(f"the file's {int((~is_own).sum())} other demos", model, every.obs[others], every.acts[others],
                      every.next_obs[others], every.terminated[others]))  # fmt: skip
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
        print(reward_line("the agent's latest transitions", model, obs, acts, next_obs, terminated))
    env_id = every.metadata.get("env_id")
    if not env_id:
        raise SystemExit(f"{args.demos}: the demo file names no env_id, so there is no env to play episodes in")
    env = gym.make(env_id)
    for episode in range(args.episodes):
        obs, _ = env.reset(seed=100 + episode)
        total, steps, terminated, truncated = 0.0, 0, False, False
        while not (terminated or truncated):
            action, _ = model.predict(obs, deterministic=True)
            obs, reward, terminated, truncated, _ = env.step(action)
            total, steps = total + float(reward), steps + 1
        print(f"episode {episode}: return {total:.1f} in {steps} steps ({'terminated' if terminated else 'truncated'})")


if __name__ == "__main__":
    main()
