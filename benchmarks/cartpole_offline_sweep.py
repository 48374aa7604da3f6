"""Offline CartPole from one demo (every 20th step): final return per seed for one setting, with its training curve.

Usage::

    python benchmarks/cartpole_offline_sweep.py '{}' --seeds 0 1 2 3 4 5 6 7
    python benchmarks/cartpole_offline_sweep.py '{"ent_coef": 0.1}' --seeds 0 1 2 3 4 5 6 7
    python benchmarks/cartpole_offline_sweep.py '{"jitter": True}' --seeds 0 1 2 3 4 5 6 7

The first argument holds IQLearn keyword arguments (a Python dict literal), plus ``jitter`` (jittered subsampling of
the demo, :meth:`sb3_iq.data.ExpertData.subsample`) and ``every`` (evaluation period in gradient steps, 5000 by
default). Each seed picks its trajectory (``ExpertData.load(..., seed=seed)``), trains 20k gradient steps and
evaluates the greedy policy on 10 episodes every ``every`` steps; the last evaluation is the final policy's. Besides
the return it prints the greedy policy's accuracy on the training states, the median Q gap between the expert's action
and the other, mean Q, the implicit reward on the demo, and the demo's cross-entropy under softmax(Q / alpha).
One JSON line per seed is appended to ``benchmarks/results/cartpole_offline_sweep.jsonl``. Cheaper than
``benchmarks/learn.py`` (10 evaluation episodes, not 50), for comparing settings; the reported figures of
``docs/benchmarks.md`` come from ``benchmarks/learn.py``.
"""

from __future__ import annotations

import argparse
import ast
import json
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch as th
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.monitor import Monitor

from sb3_iq import ExpertData, IQLearn

DEMOS = Path(__file__).resolve().parents[1] / "expert_data" / "CartPole-v1.npz"  # the DQN expert
RESULTS = Path(__file__).resolve().parent / "results" / "cartpole_offline_sweep.jsonl"


def run(seed: int, setting: str, steps: int = 20_000) -> dict[str, Any]:
    kwargs = ast.literal_eval(setting)
    jitter, every = bool(kwargs.pop("jitter", False)), int(kwargs.pop("every", 5000))
    demos = ExpertData.load(DEMOS, n_trajectories=1, subsample=20, seed=seed, subsample_jitter=jitter)
    model = IQLearn("MlpPolicy", "CartPole-v1", expert_data=demos, online=False, seed=seed, **kwargs)
    env = Monitor(gym.make("CartPole-v1"))
    env.reset(seed=10_000 + seed)
    obs, next_obs = th.as_tensor(np.array(demos.obs)), th.as_tensor(np.array(demos.next_obs))
    acts = th.as_tensor(np.array(demos.acts)).long()[:, None]  # (N, 1)
    policy: Any = model.policy
    curve = []
    for k in range(steps // every):
        model.learn(every, reset_num_timesteps=False)
        with th.no_grad():
            q, q_next = policy.q_values(obs), policy.q_values(next_obs)  # (N, 2)
            temperature = float(model._current_temperature())
            q_expert = q.gather(1, acts).flatten()  # (N,)
            gap = q_expert - q.gather(1, 1 - acts).flatten()
            value = temperature * th.logsumexp(q / temperature, dim=1)
            reward = q_expert - model.gamma * temperature * th.logsumexp(q_next / temperature, dim=1)
            cross_entropy = ((value - q_expert) / temperature).mean().item()
            accuracy = (q.argmax(dim=1) == acts.flatten()).float().mean().item()
        mean_return = float(np.mean(evaluate_policy(model, env, n_eval_episodes=10)[0]))
        curve.append(mean_return)
        print(
            f"seed {seed} step {(k + 1) * every} accuracy {accuracy:.2f} gap median {gap.median():.3f} "
            f"Q mean {q.mean():.3f} reward {reward.mean():.4f} +- {reward.std():.4f} cross-entropy {cross_entropy:.3f} "
            f"return {mean_return:.1f}",
            flush=True,
        )
    return dict(seed=seed, kw=setting, final=curve[-1], curve=curve)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("setting", help="IQLearn keyword arguments as a dict literal, plus 'jitter' and 'every'")
    parser.add_argument("--seeds", type=int, nargs="+", default=list(range(8)))
    args = parser.parse_args()
    th.set_num_threads(1)
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    for seed in args.seeds:
        result = run(seed, args.setting)
        print(json.dumps(result), flush=True)
        with RESULTS.open("a") as out:
            out.write(json.dumps(result) + "\n")


if __name__ == "__main__":
    main()
