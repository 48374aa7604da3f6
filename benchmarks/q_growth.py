"""How the Q-values of offline soft-Q IQ-Learn grow once the demo actions are fitted, with and without weight decay.

Trains the LunarLander-v3 tuning cell of ``benchmarks/grid.py`` (1 demo, every 5th step, hyperparams/iq.yml) on one
seed and prints, every 1e4 gradient steps: the return (10 episodes), the mean Q and the mean gap between the best and
the median action's Q over 2000 states of a random policy (states off the demos), and the accuracy on the demo actions.

    python benchmarks/q_growth.py --seed 2 --weight-decay 0      # a soft target network, no weight decay
    python benchmarks/q_growth.py --seed 2 --weight-decay 1e-4   # the offline defaults

One JSON line per run is appended to ``benchmarks/results/q_growth.jsonl``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch as th
from grid import OFFLINE, load_demos, settings_of
from provenance import provenance
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.evaluation import evaluate_policy

from sb3_iq import IQLearn

RESULTS = Path(__file__).resolve().parent / "results" / "q_growth.jsonl"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seed", type=int, default=2)
    parser.add_argument("--weight-decay", type=float, default=1e-4)
    parser.add_argument("--steps", type=int, default=100_000)
    args = parser.parse_args()
    th.set_num_threads(1)
    cell = next(c for c in OFFLINE if c.env_id == "LunarLander-v3" and c.split == "tune" and c.n_demos == 1)
    settings = {**settings_of(cell, {}), "weight_decay": args.weight_decay}
    demos = load_demos(cell, args.seed)
    model = IQLearn("MlpPolicy", cell.env_id, expert_data=demos, seed=args.seed, **settings)
    env = gym.make(cell.env_id)
    obs, _ = env.reset(seed=0)
    states = []
    for _ in range(2000):
        obs, _, terminated, truncated, _ = env.step(env.action_space.sample())
        states.append(obs)
        if terminated or truncated:
            obs, _ = env.reset()
    off_demo = th.as_tensor(np.array(states))
    demo_obs, demo_acts = th.as_tensor(np.array(demos.obs)), np.asarray(demos.acts).flatten()
    eval_env = make_vec_env(cell.env_id, n_envs=10, seed=123)
    trace = []
    for step in range(10_000, args.steps + 1, 10_000):
        model.learn(10_000, reset_num_timesteps=False)
        with th.no_grad():
            q = model.policy.q_values(off_demo)
            accuracy = float((model.policy.q_values(demo_obs).argmax(1).numpy() == demo_acts).mean())
        ret, _ = evaluate_policy(model, eval_env, n_eval_episodes=10)
        gap = (q.max(1).values - q.median(1).values).mean().item()
        point = dict(step=step, ret=round(float(ret), 1), q_off_mean=round(q.mean().item(), 2), q_off_gap=round(gap, 3),
                     demo_accuracy=round(accuracy, 3))  # fmt: skip
        trace.append(point)
        print(json.dumps(point), flush=True)
    row = dict(seed=args.seed, weight_decay=args.weight_decay, settings={k: repr(v) for k, v in settings.items()},
               trace=trace, **provenance())  # fmt: skip
    with RESULTS.open("a") as out:
        out.write(json.dumps(row) + "\n")


if __name__ == "__main__":
    main()
