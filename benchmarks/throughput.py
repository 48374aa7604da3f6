"""Seconds per gradient step of IQLearn against SB3's SAC and DQN, same network, same batch per source.

Each algorithm gets its replay buffer filled with the same number of random-policy transitions; IQLearn
also gets demonstrations recorded from a random policy (the content does not change the cost). Then
``model.train(gradient_steps, batch_size)`` is timed, best of ``--repeats``, single-threaded.

Usage::

    python benchmarks/throughput.py                 # prints a table, writes benchmarks/results/throughput.json
    python benchmarks/throughput.py --steps 500 --repeats 3
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import stable_baselines3
import torch as th
from stable_baselines3 import DQN, SAC
from stable_baselines3.common.base_class import BaseAlgorithm

import sb3_iq
from sb3_iq import ExpertData, IQLearn

RESULTS = Path(__file__).resolve().parent / "results"


def fill(model: BaseAlgorithm, n_steps: int) -> None:
    """Collect ``n_steps`` random-action transitions into the model's replay buffer without training."""
    model.learning_starts = n_steps + 1  # type: ignore[attr-defined]
    model.learn(n_steps)


def time_train(model: Any, steps: int, batch_size: int, repeats: int) -> float:
    model.train(gradient_steps=10, batch_size=batch_size)  # warm-up
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        model.train(gradient_steps=steps, batch_size=batch_size)
        best = min(best, (time.perf_counter() - start) / steps)
    return best


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def row(env_id: str, baseline: str, base: float, base_double: float, iq: float) -> dict[str, Any]:
    return dict(
        env=env_id,
        baseline=baseline,
        baseline_s=base,
        baseline_double_batch_s=base_double,
        iq_s=iq,
        ratio=iq / base,
        ratio_same_samples=iq / base_double,
    )


def random_demos(env_id: str, n_episodes: int, seed: int) -> ExpertData:
    class RandomPolicy:
        def __init__(self, space: gym.Space) -> None:
            self.space = space

        def predict(self, obs: Any, state: Any = None, episode_start: Any = None, deterministic: bool = False) -> Any:
            return np.array([self.space.sample() for _ in range(len(obs))]), None

    env = gym.make(env_id)
    return ExpertData.collect(RandomPolicy(env.action_space), env_id, n_episodes, seed=seed)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=300, help="gradient steps per timing")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--continuous-env", default="Hopper-v5")
    parser.add_argument("--discrete-env", default="LunarLander-v3")
    args = parser.parse_args()
    th.set_num_threads(1)
    # Other jobs on the machine slow both sides alike; the load is recorded so that absolute times can be read.
    machine = f"{cpu_model()}, {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} at start, 1 torch thread"
    rows = []

    # Continuous: SAC vs IQLearn (SAC-style), 2 x 256 ReLU actor and critic, batch 256 per source.
    kwargs: dict[str, Any] = dict(batch_size=256, policy_kwargs=dict(net_arch=[256, 256], n_critics=1), seed=0, device="cpu")
    demos = random_demos(args.continuous_env, 5, seed=0)
    sac = SAC("MlpPolicy", args.continuous_env, ent_coef=0.01, **kwargs)
    iq = IQLearn("MlpPolicy", args.continuous_env, expert_data=demos, **kwargs)
    for model in (sac, iq):
        fill(model, 2000)
    sac_time = time_train(sac, args.steps, 256, args.repeats)
    sac_double = time_train(sac, args.steps, 512, args.repeats)
    iq_time = time_train(iq, args.steps, 256, args.repeats)
    rows.append(row(args.continuous_env, "SAC", sac_time, sac_double, iq_time))

    # Discrete: DQN vs IQLearn (soft-Q), 2 x 64 network, batch 32 per source, target network on both.
    kwargs = dict(batch_size=32, policy_kwargs=dict(net_arch=[64, 64]), seed=0, device="cpu", target_update_interval=4)
    demos = random_demos(args.discrete_env, 5, seed=0)
    dqn = DQN("MlpPolicy", args.discrete_env, **kwargs)
    iq = IQLearn("MlpPolicy", args.discrete_env, expert_data=demos, **kwargs)
    for model in (dqn, iq):
        fill(model, 2000)
    dqn_time = time_train(dqn, args.steps, 32, args.repeats)
    dqn_double = time_train(dqn, args.steps, 64, args.repeats)
    iq_time = time_train(iq, args.steps, 32, args.repeats)
    rows.append(row(args.discrete_env, "DQN", dqn_time, dqn_double, iq_time))

    print("seconds per gradient step; IQLearn samples B expert + B agent transitions, the baseline B (or 2B)")
    columns = ("base, B", "base, 2B", "IQ, B+B", "IQ/base B", "IQ/base 2B")
    print(f"{'env':16s} {'baseline':8s} " + " ".join(f"{name:>11s}" for name in columns))
    for r in rows:
        print(
            f"{r['env']:16s} {r['baseline']:8s} {r['baseline_s']:11.5f} {r['baseline_double_batch_s']:11.5f} {r['iq_s']:11.5f}"
            f" {r['ratio']:11.2f} {r['ratio_same_samples']:11.2f}"
        )
    RESULTS.mkdir(exist_ok=True)
    meta = dict(
        command="python benchmarks/throughput.py " + " ".join(f"--{k.replace('_', '-')} {v}" for k, v in vars(args).items()),
        machine=machine,
        versions=dict(sb3_iq=sb3_iq.__version__, stable_baselines3=stable_baselines3.__version__, torch=th.__version__),
    )
    (RESULTS / "throughput.json").write_text(json.dumps(dict(meta=meta, rows=rows), indent=2) + "\n")


if __name__ == "__main__":
    main()
