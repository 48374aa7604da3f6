"""How far above a policy's own level its best-of-training evaluation lands by the evaluations' noise alone.

A policy that never changes, evaluated at every point of a cell's curve (10 episodes a point) as the grid's curves
were until their points started from the same states (each point drawing new initial states), still has a best point
above its mean: the spread of 10-episode means, maxed over the curve's points. This script measures that floor with a
fixed policy per cell, behavioural cloning trained as the grid trains it on the cell's 10 report demos, and prints the
points' mean, their standard deviation and their best, normalised as the grid normalises, and the ratio
final / best that a perfectly steady run would show (its final taken as the points' mean).

    python benchmarks/best_noise.py                    # CartPole, Acrobot, LunarLander offline; Pendulum online
"""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np
import torch as th
from grid import CURVE_EPISODES, OFFLINE, PENDULUM, Cell, expert_return, random_returns, settings_of, train
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.evaluation import evaluate_policy


class _NoCurve:
    """Training's own curve, not wanted here."""

    def __call__(self, model: object, step: int) -> None:
        pass


def floor(cell: Cell, seed: int, bc_steps: int) -> dict[str, float]:
    policy = train(cell, "bc", settings_of(cell, {}), seed, bc_steps, _NoCurve(), bc_steps)  # type: ignore[arg-type]
    env = make_vec_env(cell.env_id, n_envs=CURVE_EPISODES, seed=10_000 + seed)  # the curve env, never re-seeded
    points = np.array(
        [
            evaluate_policy(policy, env, n_eval_episodes=CURVE_EPISODES, deterministic=True)[0]
            for _ in range(cell.budget // cell.eval_every)
        ]
    )
    expert, random = expert_return(cell), random_returns(cell.env_id)
    normalised = (points - random) / (expert - random)
    return dict(points=len(points), mean=normalised.mean(), std=normalised.std(ddof=1), best=normalised.max())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--bc-steps", type=int, default=20_000, help="cloning's gradient steps (online: env steps)")
    parser.add_argument("--env", nargs="+", default=None, help="only these envs (default: all four)")
    args = parser.parse_args()
    th.set_num_threads(1)
    cells = [cell for cell in OFFLINE if cell.split == "report" and cell.n_demos == 10]
    cells += [cell for cell in PENDULUM if cell.split == "report"]
    cells = [cell for cell in cells if args.env is None or cell.env_id in args.env]
    print("| cell (10-episode points, one fixed policy) | points | mean | std of a point | best | mean / best |")
    print("|---|---|---|---|---|---|")
    for cell in cells:
        cell = dataclasses.replace(cell, n_demos=10)
        result = floor(cell, args.seed, args.bc_steps)
        print(
            f"| {cell.env_id} ({cell.budget:,} {'env steps' if cell.online else 'updates'}, a point every "
            f"{cell.eval_every:,}) | {result['points']} | {result['mean']:.3f} | {result['std']:.3f} | "
            f"{result['best']:.3f} | {result['mean'] / result['best']:.3f} |"
        )


if __name__ == "__main__":
    main()
