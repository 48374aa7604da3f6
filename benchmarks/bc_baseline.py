"""Behavioural cloning on the same demos, network and budget as ``benchmarks/learn.py``'s offline tasks.

The paper's offline figure compares IQ-Learn with behavioural cloning (BC); this script gives that baseline here, so
that an offline IQ-Learn score can be read against what the demos alone support. BC is the classifier that IQ-Learn's
offline objective reduces to without its chi^2 term (Eq. 12: the term E[Q(s,a) - V(s)] is alpha times the
log-likelihood of softmax(Q / alpha)): the same MLP as :class:`sb3_iq.IQLearn`'s discrete policy (SB3's
``create_mlp``, 2 x 64 ELU), trained with cross-entropy, Adam at IQ-Learn's learning rate, batches of 32 drawn with
replacement, for the task's gradient-step budget. The demo selection (``ExpertData.load(..., seed=seed)``, the same
subsampling and jitter), the evaluation (final policy, deterministic, 50 episodes from ``reset(seed=10_000 + seed)``)
and the result format are ``benchmarks/learn.py``'s, so rows compare seed for seed.

Usage::

    python benchmarks/bc_baseline.py cartpole-offline-jitter --seeds 0 1 2 3 4 5 6 7 8 9

One JSON line per run is appended to ``benchmarks/results/bc.jsonl``; a run already recorded (same task, seed, learning
rate and batch size) is skipped.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch as th
from learn import TASKS, provenance
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.torch_layers import create_mlp

RESULTS = Path(__file__).resolve().parent / "results" / "bc.jsonl"


class GreedyClassifier:
    """SB3's ``predict`` protocol over a logits network, so that ``evaluate_policy`` can score it."""

    def __init__(self, net: th.nn.Module) -> None:
        self.net = net

    def predict(self, observation: np.ndarray, state: Any = None, episode_start: Any = None, deterministic: bool = True):
        with th.no_grad():
            logits = self.net(th.as_tensor(observation, dtype=th.float32))  # (n_envs, n_actions)
        return logits.argmax(dim=1).numpy(), state


def run(task_name: str, seed: int, learning_rate: float, batch_size: int, eval_episodes: int) -> dict[str, Any]:
    task = TASKS[task_name]
    if task.online:
        raise ValueError(f"{task_name} is an online task: BC here is the offline baseline")
    demos_path = task.demos_path
    demos = task.load_demos(seed)
    env = Monitor(gym.make(task.env_id))
    assert isinstance(env.action_space, gym.spaces.Discrete)
    th.manual_seed(seed)
    obs = th.tensor(np.asarray(demos.obs), dtype=th.float32).flatten(1)  # (N, obs_dim)
    actions = th.tensor(np.asarray(demos.acts)).long().flatten()  # (N,)
    net = th.nn.Sequential(*create_mlp(obs.shape[1], int(env.action_space.n), [64, 64], th.nn.ELU))
    optimizer = th.optim.Adam(net.parameters(), lr=learning_rate)
    rng = np.random.default_rng(seed)
    start = time.perf_counter()
    for _ in range(task.budget):
        rows = th.as_tensor(rng.integers(0, len(actions), batch_size))
        loss = th.nn.functional.cross_entropy(net(obs[rows]), actions[rows])
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    train_seconds = time.perf_counter() - start
    with th.no_grad():
        accuracy = float((net(obs).argmax(dim=1) == actions).float().mean())
    env.reset(seed=10_000 + seed)
    mean_return, std_return = evaluate_policy(GreedyClassifier(net), env, n_eval_episodes=eval_episodes)  # type: ignore[arg-type]
    return dict(
        task=task_name,
        seed=seed,
        method="bc",
        mean_return=float(mean_return),
        std_return=float(std_return),
        train_accuracy=round(accuracy, 3),
        demo_file=demos_path.name,
        demo_transitions=len(demos),
        budget=task.budget,
        learning_rate=learning_rate,
        batch_size=batch_size,
        eval_episodes=eval_episodes,
        train_seconds=round(train_seconds, 1),
        **provenance(),
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("task", choices=[name for name, task in TASKS.items() if not task.online])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--learning-rate", type=float, default=1e-4, help="IQLearn's discrete default")
    parser.add_argument("--batch-size", type=int, default=32, help="IQLearn's discrete default")
    parser.add_argument("--eval-episodes", type=int, default=50)
    args = parser.parse_args()
    th.set_num_threads(1)
    done = set()
    if RESULTS.exists():
        rows = [json.loads(line) for line in RESULTS.read_text().splitlines() if line.strip()]
        done = {(r["task"], r["seed"], r["learning_rate"], r["batch_size"]) for r in rows}
    for seed in args.seeds:
        if (args.task, seed, args.learning_rate, args.batch_size) in done:
            print(f"{args.task} seed {seed}: already in {RESULTS.name}, skipped")
            continue
        row = run(args.task, seed, args.learning_rate, args.batch_size, args.eval_episodes)
        print(json.dumps(row), flush=True)
        with RESULTS.open("a") as f:
            f.write(json.dumps(row) + "\n")


if __name__ == "__main__":
    main()
