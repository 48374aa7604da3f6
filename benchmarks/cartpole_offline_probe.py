"""Probes of offline CartPole's shortfall (docs/benchmarks.md): a training trace, and demo-normalised observations.

Usage::

    python benchmarks/cartpole_offline_probe.py trace --n-trajectories 3 --seed 2
    python benchmarks/cartpole_offline_probe.py normalised

``trace`` trains with the defaults and prints, every 2500 gradient steps, the greedy policy's accuracy on the training
demos and on 5 held-out expert trajectories, the return over 10 episodes, and Q(s, .) on the first states of three
episodes. ``normalised`` trains on demos whose observations are standardised with the whole demo file's mean and std
(the eval env standardised the same way) and prints the final return. Output goes to stdout and to
``benchmarks/results/cartpole_offline_probe_<mode>.txt``.
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch as th
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.monitor import Monitor

from sb3_iq import ExpertData, IQLearn

DEMOS = Path(__file__).resolve().parents[1] / "expert_data" / "CartPole-v1.npz"  # the DQN expert
RESULTS = Path(__file__).resolve().parent / "results"


def trace(n_trajectories: int, seed: int, out: list[str]) -> None:
    demos = ExpertData.load(DEMOS, n_trajectories=n_trajectories, subsample=20, seed=seed)
    held_out = ExpertData.load(DEMOS, n_trajectories=5, seed=seed + 100)
    model = IQLearn("MlpPolicy", "CartPole-v1", expert_data=demos, online=False, seed=seed)
    env = Monitor(gym.make("CartPole-v1"))
    for _ in range(8):
        model.learn(2500, reset_num_timesteps=False)
        accuracy = (model.predict(np.array(demos.obs), deterministic=True)[0] == demos.acts).mean()
        held_out_accuracy = (model.predict(np.array(held_out.obs), deterministic=True)[0] == held_out.acts).mean()
        env.reset(seed=seed)
        mean_return, _ = evaluate_policy(model, env, n_eval_episodes=10)
        out.append(
            f"step {model.num_timesteps:6d}  train accuracy {accuracy:.2f}  held-out accuracy {held_out_accuracy:.2f}"
            f"  return {mean_return:6.1f}"
        )
    probe = gym.make("CartPole-v1")
    for episode in range(3):
        obs, _ = probe.reset(seed=episode)
        for t in range(3):
            q = model.policy.q_values(th.as_tensor(obs[None], dtype=th.float32)).detach().numpy()[0]
            out.append(f"episode {episode} t {t} obs {np.round(obs, 3)} Q(s, left/right) {np.round(q, 4)}")
            obs, *_ = probe.step(int(q.argmax()))


def normalised(out: list[str]) -> None:
    everything = np.array(ExpertData.load(DEMOS).obs)
    mean, std = everything.mean(0), everything.std(0) + 1e-8
    space = gym.spaces.Box(-np.inf, np.inf, (4,), np.float32)
    for n_trajectories, seed in [(1, 0), (1, 1), (1, 2), (3, 2)]:
        demos = ExpertData.load(DEMOS, n_trajectories=n_trajectories, subsample=20, seed=seed)
        scaled = dataclasses.replace(
            demos,
            obs=((np.array(demos.obs) - mean) / std).astype(np.float32),
            next_obs=((np.array(demos.next_obs) - mean) / std).astype(np.float32),
        )
        action_space = gym.make("CartPole-v1").action_space
        model = IQLearn(
            "MlpPolicy", None, expert_data=scaled, online=False, seed=seed, observation_space=space, action_space=action_space
        )
        model.learn(20_000)
        env = Monitor(
            gym.wrappers.TransformObservation(gym.make("CartPole-v1"), lambda o: ((o - mean) / std).astype(np.float32), space)
        )
        env.reset(seed=10_000 + seed)
        mean_return, std_return = evaluate_policy(model, env, n_eval_episodes=30)
        out.append(f"{n_trajectories} demo(s), seed {seed}: return {mean_return:.1f} +- {std_return:.1f} (30 episodes)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("mode", choices=["trace", "normalised"])
    parser.add_argument("--n-trajectories", type=int, default=3)
    parser.add_argument("--seed", type=int, default=2)
    args = parser.parse_args()
    th.set_num_threads(1)
    out: list[str] = []
    if args.mode == "trace":
        trace(args.n_trajectories, args.seed, out)
    else:
        normalised(out)
    print("\n".join(out))
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / f"cartpole_offline_probe_{args.mode}.txt").write_text("\n".join(out) + "\n")


if __name__ == "__main__":
    main()
