"""What online soft-Q IQ-Learn's Q-function looks like while it imitates CartPole from one demo.

Trains online IQ-Learn (library defaults, or ``--set`` overrides) on one whole demo of a CartPole-v1 expert file and
prints, every 5k env steps (``--every``): the return (5 episodes), the mean soft value V at the agent's last 5000
states and at the demo's states, the mean implicit reward (Eq. 11) of those agent and demo transitions, the absorbing
state's reward, the share of the agent's states where the greedy action is 0 (push left), the agent's mean cart
position and the mean episode length of its last 5000 steps.

    python benchmarks/online_probe.py --demos CartPole-v1 --seed 0                          # the defaults
    python benchmarks/online_probe.py --demos CartPole-v1 --seed 0 --set value_term=expert  # the value term on the demos

One JSON line per run is appended to ``benchmarks/results/online_probe.jsonl``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np
import torch as th
from grid import parse_overrides
from provenance import provenance
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.evaluation import evaluate_policy

from sb3_iq import ExpertData, IQLearn, expert_data_path
from sb3_iq.iq import losses

RESULTS = Path(__file__).resolve().parent / "results" / "online_probe.jsonl"
ENV_ID = "CartPole-v1"


class Probe(BaseCallback):
    """Every ``every`` env steps, the statistics of the module docstring (appended to ``points``)."""

    def __init__(self, demos: ExpertData, seed: int, every: int = 5000) -> None:
        super().__init__()
        self.demos, self.seed, self.every = demos, seed, every
        self.points: list[dict[str, float]] = []

    def _on_step(self) -> bool:
        if self.num_timesteps % self.every:
            return True
        model, buffer = self.model, self.model.replay_buffer
        recent = slice(max(0, buffer.size() - self.every), buffer.size())
        obs, acts = buffer.observations[recent, 0], buffer.actions[recent, 0]
        next_obs = buffer.next_observations[recent, 0]
        terminated = buffer.dones[recent, 0] * (1 - buffer.timeouts[recent, 0])
        demos = self.demos
        with th.no_grad():
            temperature = model._current_temperature()
            q_agent = model.policy.q_values(th.as_tensor(obs, dtype=th.float32))
            q_demo = model.policy.q_values(th.as_tensor(np.array(demos.obs), dtype=th.float32))
            v_agent = losses.soft_value_discrete(q_agent, temperature)
            v_demo = losses.soft_value_discrete(q_demo, temperature)
        r_agent = model.recover_reward(obs, acts, next_obs, terminated)
        r_demo = model.recover_reward(demos.obs, demos.acts, demos.next_obs, demos.terminated)
        eval_env = make_vec_env(ENV_ID, n_envs=5, seed=900 + self.seed)
        mean_return, _ = evaluate_policy(model, eval_env, n_eval_episodes=5)
        episodes = max(1, int(buffer.dones[recent, 0].sum()))
        point = dict(step=self.num_timesteps, eval=round(float(mean_return), 1), V_agent=round(v_agent.mean().item(), 2),
                     V_demo=round(v_demo.mean().item(), 2), r_agent=round(float(np.mean(r_agent)), 3),
                     r_demo=round(float(np.mean(r_demo)), 3), r_absorbing=round(model.absorbing_reward(), 3),
                     greedy_left=round((q_agent.argmax(1) == 0).float().mean().item(), 2),
                     agent_x=round(float(obs[:, 0].mean()), 2), episode_length=round(len(obs) / episodes, 1))  # fmt: skip
        self.points.append(point)
        print(json.dumps(self.points[-1]), flush=True)
        return True


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--demos", default="CartPole-v1", help="a CartPole-v1 demo file of expert_data/")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--steps", type=int, default=50_000)
    parser.add_argument("--every", type=int, default=5000, help="env steps between two probes")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="an IQ-Learn argument")
    parser.add_argument("--results", type=Path, default=RESULTS)
    args = parser.parse_args()
    th.set_num_threads(1)
    overrides: dict[str, Any] = parse_overrides(args.set)
    demos = ExpertData.load(expert_data_path(args.demos), n_trajectories=1, seed=args.seed)
    model = IQLearn("MlpPolicy", ENV_ID, expert_data=demos, seed=args.seed, **overrides)
    probe = Probe(demos, args.seed, every=args.every)
    model.learn(args.steps, callback=probe)
    row = dict(demos=args.demos, seed=args.seed, steps=args.steps, overrides=overrides, points=probe.points, **provenance())
    args.results.parent.mkdir(parents=True, exist_ok=True)
    with args.results.open("a") as out:
        out.write(json.dumps(row) + "\n")


if __name__ == "__main__":
    main()
