"""How steep Q is between the expert's and the agent's samples: E||grad Q||^2 at their interpolates, every 2000 steps.

Trains IQ-Learn with the cell's settings on a cell of ``grid.py`` (one seed) with the zero-centred gradient penalty at a
tiny weight (``--lambda-gp``, 1e-6), and prints the logged penalty divided by that weight beside the IQ loss, to choose
the weight of the penalty before runs that use it. The tiny weight acts once the penalty it gives reaches the IQ loss
(both printed), so later lines understate how steep Q gets without it::

    python benchmarks/gradient_scale.py --suite online-continuous-tune --steps 12000 --seed 0
    python benchmarks/gradient_scale.py --suite online-continuous-tune --steps 12000 --seed 0 --inputs standardized
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys

import torch as th
from grid import BC_ONLY, SUITES, load_demos, settings_of
from provenance import provenance
from stable_baselines3.common.callbacks import BaseCallback

from sb3_iq import IQLearn
from sb3_iq.iq.options import GRADIENT_PENALTY_INPUTS


class PrintScale(BaseCallback):
    def __init__(self, lambda_gp: float, every: int) -> None:
        super().__init__()
        self.lambda_gp, self.every = lambda_gp, every

    def _on_step(self) -> bool:
        if self.num_timesteps % self.every == 0:
            logged = self.model.logger.name_to_value
            if "train/gp_loss" in logged:
                print(
                    f"{self.num_timesteps:>7} steps: E||grad Q||^2 {logged['train/gp_loss'] / self.lambda_gp:12.1f}, "
                    f"IQ loss {logged['train/loss'] - logged['train/gp_loss']:+.3f}",
                    flush=True,
                )
        return True


def header() -> str:
    """The command, machine and versions, as comment lines above the output."""
    command = "python benchmarks/gradient_scale.py " + shlex.join(sys.argv[1:])
    return f"# {command}\n# {json.dumps(provenance())}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--suite", default="online-continuous-tune", choices=sorted(SUITES))
    parser.add_argument("--env", default=None, help="the suite's cell of this env (default: its first cell)")
    parser.add_argument("--steps", type=int, default=12_000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--lambda-gp", type=float, default=1e-6)
    parser.add_argument("--every", type=int, default=2000)
    parser.add_argument(
        "--inputs",
        default="raw",
        choices=GRADIENT_PENALTY_INPUTS,
        help="the gradient with respect to the raw inputs, or to the inputs divided by their spread in the batch",
    )
    args = parser.parse_args()
    th.set_num_threads(1)
    print(header(), flush=True)
    cells = [c for c in SUITES[args.suite][0] if args.env in (None, c.env_id)]
    if not cells:
        parser.error(f"--env {args.env}: no cell of suite {args.suite} has it")
    cell = cells[0]
    settings = {key: value for key, value in settings_of(cell, {}).items() if key not in BC_ONLY}
    model = IQLearn(
        "MlpPolicy",
        cell.env_id,
        expert_data=load_demos(cell, args.seed),
        seed=args.seed,
        online=cell.online,
        gradient_penalty="zero_centered",
        lambda_gp=args.lambda_gp,
        gradient_penalty_inputs=args.inputs,
        **settings,
    )
    model.learn(args.steps, callback=PrintScale(args.lambda_gp, args.every))


if __name__ == "__main__":
    main()
