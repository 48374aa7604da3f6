"""Resident memory over a long online run: does it stay flat once the replay buffer is full?

An online IQ-Learn run of ``--steps`` env steps with a replay buffer of ``--buffer-size`` transitions; a callback reads
the process's resident set size (``/proc/self/statm``) every ``--every`` steps. Once the buffer is full nothing should
grow: the result line gives the RSS when the buffer filled, at the end, and the largest growth in between.

Usage::

    python benchmarks/memory.py soft-q      # CartPole-v1, discrete
    python benchmarks/memory.py sac         # Pendulum-v1, continuous

Writes one JSON line per run to ``benchmarks/results/memory.jsonl`` (with the machine and versions).
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path
from typing import Any

import torch as th
from provenance import provenance
from stable_baselines3.common.callbacks import BaseCallback

from sb3_iq import ExpertData, IQLearn, expert_data_path

RESULTS = Path(__file__).resolve().parent / "results" / "memory.jsonl"
RUNS = {"soft-q": ("CartPole-v1", "CartPole-v1_ppo"), "sac": ("Pendulum-v1", "Pendulum-v1")}


def resident_mb() -> float:
    """The process's resident set size, in MB (Linux)."""
    with open("/proc/self/statm") as file:
        pages = int(file.read().split()[1])
    return pages * os.sysconf("SC_PAGE_SIZE") / 1e6


class MemoryTrace(BaseCallback):
    """Reads the resident memory every ``every`` steps."""

    def __init__(self, every: int) -> None:
        super().__init__()
        self.every = every
        self.trace: list[tuple[int, float]] = []

    def _on_step(self) -> bool:
        if self.num_timesteps % self.every == 0:
            self.trace.append((self.num_timesteps, round(resident_mb(), 1)))
        return True


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("variant", choices=sorted(RUNS))
    parser.add_argument("--steps", type=int, default=200_000)
    parser.add_argument("--buffer-size", type=int, default=50_000)
    parser.add_argument("--every", type=int, default=5_000)
    args = parser.parse_args()
    th.set_num_threads(1)
    env_id, demos = RUNS[args.variant]
    data = ExpertData.load(expert_data_path(demos), n_trajectories=3, seed=0)
    model = IQLearn(
        "MlpPolicy",
        env_id,
        expert_data=data,
        buffer_size=args.buffer_size,
        learning_starts=1000,
        policy_kwargs=dict(net_arch=[64, 64]),
        seed=0,
    )
    trace = MemoryTrace(args.every)
    start = time.perf_counter()
    model.learn(args.steps, callback=trace)
    seconds = time.perf_counter() - start
    full = [(step, mb) for step, mb in trace.trace if step >= args.buffer_size]
    at_full, at_end = full[0][1], full[-1][1]
    row: dict[str, Any] = dict(
        variant=args.variant,
        env=env_id,
        steps=args.steps,
        buffer_size=args.buffer_size,
        rss_mb_when_buffer_full=at_full,
        rss_mb_at_end=at_end,
        growth_after_full_mb=round(at_end - at_full, 1),
        largest_after_full_mb=max(mb for _, mb in full),
        trace=trace.trace,
        seconds=round(seconds, 1),
    )
    row.update(provenance())
    print(json.dumps({key: value for key, value in row.items() if key != "trace"}))
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    with RESULTS.open("a") as out:
        out.write(json.dumps(row) + "\n")


if __name__ == "__main__":
    main()
