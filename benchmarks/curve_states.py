"""How much of a Pendulum learning curve is the draw of its evaluation states, from the results file alone.

The curve of a row whose evaluations drew new initial states at each point (rows without ``curve_states``) is set
beside how hard those states were: the mean |angle| of the 10 episodes' initial states at each point (0 is upright;
a uniform draw averages pi/2), replayed from the curve env's seeds, the initial states being drawn by the env whatever
the policy does. Over the points from 8k steps on, each run's returns and hardness are centred on the run's own means.

    python benchmarks/curve_states.py                 # benchmarks/results/grid.jsonl
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
from stable_baselines3.common.env_util import make_vec_env

ENV_ID = "Pendulum-v1"
#: the points of a 20k-step curve from which on a run has left the random policy behind
FIRST_POINT = 3


def initial_state_hardness(seed: int, points: int, episodes: int = 10, episode_steps: int = 200) -> np.ndarray:
    """Mean |angle| of each point's initial states, as the grid's curve env (seed ``10_000 + seed``) drew them."""
    env = make_vec_env(ENV_ID, n_envs=episodes, seed=10_000 + seed)
    hardness = []
    for _ in range(points):
        obs = env.reset()  # evaluate_policy starts each evaluation with a reset
        hardness.append(float(np.mean(np.abs(np.arctan2(obs[:, 1], obs[:, 0])))))
        for _ in range(episode_steps):
            obs, *_ = env.step(np.zeros((episodes, 1), dtype=np.float32))
    return np.array(hardness)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--results", type=Path, default=Path(__file__).parent / "results" / "grid.jsonl")
    args = parser.parse_args()
    rows = [json.loads(line) for line in args.results.read_text().splitlines() if line.strip()]
    rows = [
        row
        for row in rows
        if row["env_id"] == ENV_ID and not row.get("quick") and "curve_states" not in row and len(row["curve"]) == 10
    ]
    cache: dict[int, np.ndarray] = {}
    returns, hardness = [], []
    for row in rows:
        if row["seed"] not in cache:
            cache[row["seed"]] = initial_state_hardness(row["seed"], 10)
        curve = np.array([value for _, value in row["curve"]])[FIRST_POINT:]
        hard = cache[row["seed"]][FIRST_POINT:]
        returns.append(curve - curve.mean())
        hardness.append(hard - hard.mean())
    print(f"{len(rows)} rows of {ENV_ID} (every method), points {2 * (FIRST_POINT + 1)}k-20k steps")
    print("mean |angle| of the initial states at each point, seeds " + ", ".join(str(seed) for seed in sorted(cache)) + ":")
    for seed in sorted(cache):
        print(f"  seed {seed}: " + " ".join(f"{value:.2f}" for value in cache[seed]))
    x, y = np.concatenate(hardness), np.concatenate(returns)
    slope = np.polyfit(x, y, 1)[0]
    print(f"correlation of a point's return with its states' mean |angle|: {np.corrcoef(x, y)[0, 1]:.2f}")
    print(f"return per radian of mean |angle|: {slope:.0f}")


if __name__ == "__main__":
    main()
