"""Does IQLearn learn? Final-policy scores on the paper's imitation tasks, from the shipped demos.

Each run trains with the documented defaults of :class:`sb3_iq.IQLearn` (plus the task's setting:
online or offline, demo count and subsampling, budget), then scores the *final* policy with SB3's
``evaluate_policy`` (deterministic, ``--eval-episodes`` episodes; no best-checkpoint selection).
Results are appended to ``benchmarks/results/learn.jsonl`` one run per line as they finish, so an
interrupted sweep resumes where it stopped (a run already recorded with the same task, overrides and
seed is skipped).

Usage::

    python benchmarks/learn.py cartpole-offline --seeds 0 1 2
    python benchmarks/learn.py pendulum-online --seeds 0 1 2
    python benchmarks/learn.py cartpole-offline --seeds 0 --set learning_rate=1e-3 --set ent_coef=0.001
    python benchmarks/learn.py cartpole-offline-jitter --seeds 0 --budget 100000   # train longer than the task's budget
    python benchmarks/learn.py --summary               # table of the recorded runs
    nohup python benchmarks/learn.py hopper-online --seeds 0 --progress-every 50000 > logs/hopper.log &

``--progress-every N`` prints a 5-episode evaluation every N steps (SB3's ``EvalCallback``) to follow a long run;
those figures are for watching only: the recorded score is always the final policy's.
"""

from __future__ import annotations

import argparse
import ast
import json
import platform
import time
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import stable_baselines3
import torch as th
from stable_baselines3.common.callbacks import EvalCallback
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv

import sb3_iq
from sb3_iq import ExpertData, IQLearn

REPO = Path(__file__).resolve().parents[1]
RESULTS = Path(__file__).resolve().parent / "results" / "learn.jsonl"


@dataclass(frozen=True)
class Task:
    """One imitation task: ``score`` is normalised as (return - random) / (expert - random)."""

    env_id: str
    online: bool
    n_trajectories: int
    subsample: int
    budget: int  # gradient steps offline, env steps online
    target: float  # what the issue asks of the final policy (a return, or a normalised score if normalised)
    normalised: bool = False
    kwargs: dict[str, Any] = field(default_factory=dict)
    subsample_jitter: bool = False  # one random row per window of `subsample` rows instead of the first
    demo_file: str | None = None  # file in expert_data/ (None: <env_id>.npz)

    @property
    def demos_path(self) -> Path:
        return REPO / "expert_data" / (self.demo_file or f"{self.env_id}.npz")

    def load_demos(self, seed: int) -> ExpertData:
        """The task's demos as a run with this seed sees them: its trajectories, subsampled (and jittered) by seed."""
        return ExpertData.load(
            self.demos_path,
            n_trajectories=self.n_trajectories,
            subsample=self.subsample,
            seed=seed,
            subsample_jitter=self.subsample_jitter,
        )


TASKS: dict[str, Task] = {
    "cartpole-offline": Task("CartPole-v1", False, 1, 20, 20_000, 475.0),
    "cartpole-offline-jitter": Task("CartPole-v1", False, 1, 20, 20_000, 475.0, subsample_jitter=True),
    "cartpole-offline-3": Task("CartPole-v1", False, 3, 20, 20_000, 475.0),
    "cartpole-offline-10": Task("CartPole-v1", False, 10, 20, 20_000, 475.0),
    "cartpole-offline-3-jitter": Task("CartPole-v1", False, 3, 20, 20_000, 475.0, subsample_jitter=True),
    "cartpole-offline-7-jitter": Task("CartPole-v1", False, 7, 20, 20_000, 475.0, subsample_jitter=True),
    "cartpole-offline-10-jitter": Task("CartPole-v1", False, 10, 20, 20_000, 475.0, subsample_jitter=True),
    "cartpole-offline-1-full": Task("CartPole-v1", False, 1, 1, 20_000, 475.0),  # every step of one demo
    "cartpole-offline-10-full": Task("CartPole-v1", False, 10, 1, 20_000, 475.0),
    "cartpole-offline-ppo-jitter": Task(
        "CartPole-v1", False, 1, 20, 20_000, 475.0, subsample_jitter=True, demo_file="CartPole-v1_ppo.npz"
    ),
    "cartpole-offline-ppo-deterministic-jitter": Task(
        "CartPole-v1", False, 1, 20, 20_000, 475.0, subsample_jitter=True, demo_file="CartPole-v1_ppo-deterministic.npz"
    ),
    "cartpole-offline-ppo-3-jitter": Task(
        "CartPole-v1", False, 3, 20, 20_000, 475.0, subsample_jitter=True, demo_file="CartPole-v1_ppo.npz"
    ),
    "cartpole-offline-ppo-7-jitter": Task(
        "CartPole-v1", False, 7, 20, 20_000, 475.0, subsample_jitter=True, demo_file="CartPole-v1_ppo.npz"
    ),
    "acrobot-offline": Task("Acrobot-v1", False, 1, 5, 50_000, -80.0),
    "acrobot-offline-jitter": Task("Acrobot-v1", False, 1, 5, 50_000, -80.0, subsample_jitter=True),
    "lunarlander-offline": Task("LunarLander-v3", False, 1, 5, 100_000, 200.0),
    "lunarlander-offline-jitter": Task("LunarLander-v3", False, 1, 5, 100_000, 200.0, subsample_jitter=True),
    "lunarlander-offline-3": Task("LunarLander-v3", False, 3, 5, 100_000, 250.0),
    "lunarlander-offline-3-jitter": Task("LunarLander-v3", False, 3, 5, 100_000, 250.0, subsample_jitter=True),
    "pendulum-online": Task("Pendulum-v1", True, 3, 1, 20_000, 0.9, normalised=True),
    "hopper-online": Task("Hopper-v5", True, 1, 1, 300_000, 0.9, normalised=True),
    "halfcheetah-online": Task("HalfCheetah-v5", True, 1, 1, 300_000, 0.9, normalised=True),
}


def random_policy_return(env_id: str, n_episodes: int, seed: int) -> float:
    """Mean return of the uniform random policy (score 0 of the normalised score)."""
    env = gym.make(env_id)
    env.action_space.seed(seed)
    returns = []
    for episode in range(n_episodes):
        env.reset(seed=seed + episode)
        total, done = 0.0, False
        while not done:
            _, reward, terminated, truncated, _ = env.step(env.action_space.sample())
            total += float(reward)
            done = terminated or truncated
        returns.append(total)
    return float(np.mean(returns))


def parse_overrides(items: list[str]) -> dict[str, Any]:
    overrides = {}
    for item in items:
        key, _, value = item.partition("=")
        try:
            overrides[key] = ast.literal_eval(value)
        except (ValueError, SyntaxError):
            overrides[key] = value
    return overrides


def provenance() -> dict[str, Any]:
    """The machine and package versions recorded beside every result row."""
    return dict(
        machine=f"{platform.processor() or platform.machine()}, torch threads {th.get_num_threads()}",
        versions=dict(sb3_iq=sb3_iq.__version__, stable_baselines3=stable_baselines3.__version__, torch=th.__version__),
    )


def run(
    task_name: str,
    seed: int,
    overrides: dict[str, Any],
    eval_episodes: int,
    progress_every: int = 0,
    budget: int | None = None,
) -> dict[str, Any]:
    task = TASKS[task_name]
    budget = task.budget if budget is None else budget
    demos_path = task.demos_path
    demos = task.load_demos(seed)
    expert = ExpertData.load(demos_path)
    assert expert.episode_returns is not None
    expert_return = float(np.mean(expert.episode_returns))
    kwargs = {**task.kwargs, **overrides}
    model = IQLearn("MlpPolicy", task.env_id, expert_data=demos, online=task.online, seed=seed, **kwargs)
    start = time.perf_counter()
    progress = None
    if progress_every:
        # SB3's EvalCallback, printing only (no best-model saving): the recorded score stays the final policy's.
        watch_env = DummyVecEnv([lambda: Monitor(gym.make(task.env_id))])
        watch_env.seed(30_000 + seed)
        progress = EvalCallback(watch_env, n_eval_episodes=5, eval_freq=progress_every, deterministic=True, verbose=1)
    model.learn(budget, callback=progress)
    train_seconds = time.perf_counter() - start
    eval_env = Monitor(gym.make(task.env_id))
    eval_env.reset(seed=10_000 + seed)
    mean_return, std_return = evaluate_policy(model, eval_env, n_eval_episodes=eval_episodes, deterministic=True)
    random_return = random_policy_return(task.env_id, eval_episodes, seed=20_000 + seed)
    score = (mean_return - random_return) / (expert_return - random_return)
    return dict(
        task=task_name,
        seed=seed,
        overrides=overrides,
        mean_return=float(mean_return),
        std_return=float(std_return),
        normalised_score=float(score),
        expert_return=expert_return,
        random_return=random_return,
        demo_file=demos_path.name,
        demo_returns=[float(r) for r in (demos.episode_returns if demos.episode_returns is not None else [])],
        demo_transitions=len(demos),
        budget=budget,
        eval_episodes=eval_episodes,
        train_seconds=round(train_seconds, 1),
        **provenance(),
    )


def done_runs() -> set[tuple[str, int, str, int]]:
    if not RESULTS.exists():
        return set()
    rows = [json.loads(line) for line in RESULTS.read_text().splitlines() if line.strip()]
    return {(r["task"], r["seed"], json.dumps(r["overrides"], sort_keys=True), r["budget"]) for r in rows}


def summary() -> None:
    rows = [json.loads(line) for line in RESULTS.read_text().splitlines() if line.strip()] if RESULTS.exists() else []
    groups: dict[tuple[str, str], list[dict[str, Any]]] = defaultdict(list)
    for row in rows:
        overrides = json.dumps(row["overrides"], sort_keys=True)
        if row["budget"] != TASKS[row["task"]].budget:
            overrides += f" budget={row['budget']}"
        groups[(row["task"], overrides)].append(row)
    print(f"{'task':24s} {'overrides':48s} {'seeds':>5s} {'return':>16s} {'norm.':>6s} {'target':>7s}")
    for (task_name, overrides), runs in sorted(groups.items()):
        returns = [r["mean_return"] for r in runs]
        scores = [r["normalised_score"] for r in runs]
        task = TASKS[task_name]
        print(
            f"{task_name:24s} {overrides:48s} {len(runs):5d} {np.mean(returns):9.1f} +- {np.std(returns):5.1f}"
            f" {np.mean(scores):6.2f} {task.target:7.1f}"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("task", nargs="?", choices=sorted(TASKS))
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override an IQLearn argument")
    parser.add_argument("--eval-episodes", type=int, default=50)
    parser.add_argument("--budget", type=int, default=None, help="steps to train instead of the task's own budget")
    parser.add_argument("--progress-every", type=int, default=0, metavar="N", help="print a 5-episode eval every N steps")
    parser.add_argument("--summary", action="store_true", help="print the recorded results and exit")
    args = parser.parse_args()
    if args.summary or args.task is None:
        summary()
        return
    th.set_num_threads(1)
    overrides = parse_overrides(args.set)
    finished = done_runs()
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    budget = TASKS[args.task].budget if args.budget is None else args.budget
    for seed in args.seeds:
        if (args.task, seed, json.dumps(overrides, sort_keys=True), budget) in finished:
            print(f"{args.task} seed {seed} {overrides} budget {budget}: already recorded")
            continue
        result = run(args.task, seed, overrides, args.eval_episodes, args.progress_every, budget)
        print(json.dumps(result), flush=True)
        with RESULTS.open("a") as out:
            out.write(json.dumps(result) + "\n")


if __name__ == "__main__":
    main()
