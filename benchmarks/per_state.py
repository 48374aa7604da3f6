"""One IQ-Learn run of the grid again, its policy and critic kept at every curve point: where a late fall comes from.

The run is the grid's (same cell, settings and seed; the rollouts here use the policy's deterministic actions and
their own env, so the final policy is the grid row's to the last digit, which the script checks when the row is
given). At every curve point the acting policy is rolled out from the curve's own initial states (the same states at
every point), its episodes kept, and the policy's and critic's weights copied. After training, each kept critic
scores every point's episodes by the reward it implies (Eq. 11, ``recover_reward``), beside the demos the run
learned from. Printed:

- the true return from each initial state at every point: which starts a fall loses;
- for the critics of the best point and of the last: the mean implicit reward per step of each point's episodes and
  of the demos. If the last critic still ranks the best point's episodes above the last point's, the policy moved away
  from what its own reward prefers (the policy step failed); if it ranks them below, the reward itself moved.

    python benchmarks/per_state.py --suite online-report --env Pendulum-v1 --seed 3 --expect-final -443.922 \\
        --save benchmarks/results/per_state_pendulum_seed3.npz
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch as th
from grid import CURVE_EPISODES, Curve, CurveCallback, final_score, load_demos, make_model, settings_of
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.env_util import make_vec_env
from training_log import named_cell, print_final, rerun_parser


@dataclass
class Episodes:
    """The transitions of one set of episodes, stacked: (n_episodes, T, ...) arrays."""

    obs: np.ndarray
    actions: np.ndarray
    next_obs: np.ndarray
    rewards: np.ndarray

    @property
    def returns(self) -> np.ndarray:
        return self.rewards.sum(axis=1)


def roll_out(model, env_id: str, env_seed: int, episodes: int) -> Episodes:
    """Deterministic episodes of ``model`` from the states ``Curve`` starts from (one per sub-env, all the same length).

    Only envs whose episodes all last as long as each other (a time limit, no terminations) are supported.
    """
    env = make_vec_env(env_id, n_envs=episodes, seed=env_seed)
    env.seed(env_seed)
    obs = env.reset()
    steps: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []
    while True:
        actions, _ = model.predict(obs, deterministic=True)
        next_obs, rewards, dones, infos = env.step(actions)
        # at the end of an episode the VecEnv has reset already: the true next state is in the info
        true_next = np.array(
            [info["terminal_observation"] if done else o for o, done, info in zip(next_obs, dones, infos, strict=True)]
        )
        if any(info.get("TimeLimit.truncated") is False and done for done, info in zip(dones, infos, strict=True)):
            raise ValueError(f"{env_id}: an episode terminated; per_state.py needs episodes of one length")
        steps.append((obs, actions, true_next, rewards))
        obs = next_obs
        if dones.all():
            break
        if dones.any():
            raise ValueError(f"{env_id}: episodes of different lengths; per_state.py needs episodes of one length")
    env.close()
    stacked = [np.stack([step[i] for step in steps], axis=1) for i in range(4)]
    return Episodes(*stacked)


class KeepCallback(BaseCallback):
    """Every ``every`` steps: the acting policy's episodes from the curve's states and a copy of the weights."""

    def __init__(self, env_id: str, env_seed: int, every: int) -> None:
        super().__init__()
        self.env_id, self.env_seed, self.every = env_id, env_seed, every
        self.points: list[tuple[int, Episodes, dict]] = []

    def _on_step(self) -> bool:
        if self.num_timesteps % self.every == 0:
            episodes = roll_out(self.model, self.env_id, self.env_seed, CURVE_EPISODES)
            self.points.append((self.num_timesteps, episodes, copy.deepcopy(self.model.policy.state_dict())))
        return True


def mean_implicit_reward(model, episodes: Episodes) -> float:
    """The mean reward per step that ``model``'s critic implies for ``episodes`` (its V(s') sampled with a fixed seed)."""
    th.manual_seed(0)
    shape = episodes.obs.shape
    flat = lambda x: x.reshape(shape[0] * shape[1], *x.shape[2:])  # noqa: E731
    return float(model.recover_reward(flat(episodes.obs), flat(episodes.actions), flat(episodes.next_obs)).mean())


def pendulum_behaviour(episodes: Episodes) -> tuple[float, float, float, float]:
    """Over the second half of Pendulum episodes: mean |angle| (0 upright), mean |angular velocity|, mean |torque|,
    and the share of steps within 0.1 rad of upright."""
    obs, actions = episodes.obs[:, episodes.obs.shape[1] // 2 :], episodes.actions[:, episodes.obs.shape[1] // 2 :]
    angle = np.abs(np.arctan2(obs[..., 1], obs[..., 0]))
    return float(angle.mean()), float(np.abs(obs[..., 2]).mean()), float(np.abs(actions).mean()), float((angle < 0.1).mean())


def pusher_behaviour(episodes: Episodes) -> tuple[float, float, float, float]:
    """Over Pusher episodes (from the states reached, ``next_obs``): the object's mean and last distance to the goal,
    the fingertip's mean distance to the object, and the sum of squared actions per step, averaged over the steps (the
    control cost is -0.1 times it)."""
    tip, puck, goal = episodes.next_obs[..., 14:17], episodes.next_obs[..., 17:20], episodes.next_obs[..., 20:23]
    to_goal, to_puck = np.linalg.norm(puck - goal, axis=-1), np.linalg.norm(puck - tip, axis=-1)
    control = np.square(episodes.actions).sum(axis=-1)
    return float(to_goal.mean()), float(to_goal[:, -1].mean()), float(to_puck.mean()), float(control.mean())


def main() -> None:
    parser = rerun_parser(__doc__)
    parser.add_argument("--save", default=None, help="an .npz file for every point's episodes (obs, actions, rewards)")
    args = parser.parse_args()
    th.set_num_threads(1)
    cell = named_cell(parser, args)
    if not cell.online:
        parser.error("per_state.py follows online runs (a policy acting in the env along training)")
    demos = load_demos(cell, args.seed)
    model = make_model(cell, "iq", settings_of(cell, {}), args.seed, demos)
    curve = Curve(cell.env_id, args.seed, CURVE_EPISODES)
    keep = KeepCallback(cell.env_id, curve.env_seed, cell.eval_every)
    model.learn(args.budget or cell.budget, callback=[CurveCallback(curve, cell.eval_every), keep])
    final, _ = final_score(cell, model, args.seed)
    print_final(cell, args.seed, final, args.expect_final)

    steps = [step for step, _, _ in keep.points]
    if args.save:
        arrays = {f"{name}_{step}": getattr(e, name) for step, e, _ in keep.points for name in ("obs", "actions", "rewards")}
        tmp = Path(args.save).with_suffix(".tmp.npz")
        np.savez_compressed(tmp, **arrays)
        tmp.replace(args.save)
    returns = np.array([episodes.returns for _, episodes, _ in keep.points])  # (points, episodes)
    print("\nTrue return from each initial state (rows: the curve's states, in order; columns: steps)")
    print("| state | " + " | ".join(f"{step // 1000}k" for step in steps) + " |")
    print("|---" * (len(steps) + 1) + "|")
    for i in range(returns.shape[1]):
        print(f"| {i} | " + " | ".join(f"{value:.0f}" for value in returns[:, i]) + " |")
    print("| mean | " + " | ".join(f"{value:.0f}" for value in returns.mean(axis=1)) + " |")
    print("| the curve's point | " + " | ".join(f"{value:.0f}" for _, value in curve.points) + " |")

    if cell.env_id == "Pendulum-v1":
        print("\nOver the second half of the episodes (steps 100-199), mean over the curve's states")
        print("| steps | return | mean abs angle (rad) | mean abs angular velocity | mean abs torque | share within 0.1 rad |")
        print("|---|---|---|---|---|---|")
        for (step, episodes, _), value in zip(keep.points, returns.mean(axis=1), strict=True):
            angle, velocity, torque, upright = pendulum_behaviour(episodes)
            print(f"| {step // 1000}k | {value:.0f} | {angle:.3f} | {velocity:.3f} | {torque:.3f} | {upright:.2f} |")

    if cell.env_id == "Pusher-v5":
        print("\nWhat the arm does, mean over the curve's states (distances in metres)")
        print(
            "| steps | return | object to goal, mean | object to goal, last step | fingertip to object, mean"
            " | sum of squared actions |"
        )
        print("|---|---|---|---|---|---|")
        for (step, episodes, _), value in zip(keep.points, returns.mean(axis=1), strict=True):
            to_goal, last, to_puck, control = pusher_behaviour(episodes)
            print(f"| {step // 1000}k | {value:.1f} | {to_goal:.3f} | {last:.3f} | {to_puck:.3f} | {control:.3f} |")

    best = int(np.argmax(returns.mean(axis=1)))
    print("\nMean implicit reward per step of each point's episodes, by the critic (and actor, for V(s')) of a point")
    print("| critic of | demos | " + " | ".join(f"{step // 1000}k" for step in steps) + " |")
    print("|---" * (len(steps) + 2) + "|")
    for k in sorted({best, len(steps) - 1}):
        model.policy.load_state_dict(keep.points[k][2])
        th.manual_seed(0)
        demo_reward = float(model.recover_reward(demos.obs, demos.acts, demos.next_obs).mean())
        scores = [mean_implicit_reward(model, episodes) for _, episodes, _ in keep.points]
        label = f"{steps[k] // 1000}k ({'best' if k == best else 'last'})"
        print(f"| {label} | {demo_reward:.3f} | " + " | ".join(f"{score:.3f}" for score in scores) + " |")


if __name__ == "__main__":
    main()
