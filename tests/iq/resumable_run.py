"""A small run that checkpoints as it goes, for the SIGKILL tests: ``python -m tests.iq.resumable_run KIND FOLDER``.

Run again after a kill, it resumes from its newest checkpoint. When it finishes it writes the policy's parameters to
``FOLDER/final.pt`` and prints ``finished``.
"""

from __future__ import annotations

import sys
from pathlib import Path

import torch as th
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import VecNormalize

from sb3_iq import IQLearn
from sb3_iq.common.checkpoint import latest_checkpoint, learn_with_checkpoints
from tests.iq.demos import make_env, random_demos

th.set_num_threads(1)

#: kind -> (budget, checkpoint period)
RUNS = {"offline": (3000, 500), "online-sac": (1500, 300), "online-soft-q": (2000, 400)}


def make_model(kind: str) -> IQLearn:
    common = dict(batch_size=16, policy_kwargs=dict(net_arch=[32, 32]), seed=7)
    if kind == "offline":
        return IQLearn("MlpPolicy", "CartPole-v1", expert_data=random_demos(make_env("mlp", True)), online=False, **common)
    if kind == "online-sac":
        # VecNormalize too: its statistics must come back with the env
        env = VecNormalize(make_vec_env("Pendulum-v1", n_envs=2, seed=7), norm_reward=False)
        demos = random_demos(make_env("mlp", False))
        return IQLearn("MlpPolicy", env, expert_data=demos, learning_starts=100, buffer_size=2000, **common)
    env = make_vec_env("CartPole-v1", n_envs=1, seed=7)
    return IQLearn("MlpPolicy", env, expert_data=random_demos(make_env("mlp", True)), learning_starts=100, **common)


def main() -> None:
    kind, folder = sys.argv[1], Path(sys.argv[2])
    budget, save_freq = RUNS[kind]
    latest = latest_checkpoint(folder / "checkpoints")
    if latest is not None:
        print("resuming from", latest.name, flush=True)
    model = learn_with_checkpoints(lambda: make_model(kind), budget, folder / "checkpoints", save_freq)
    th.save({name: value.clone() for name, value in model.policy.state_dict().items()}, folder / "final.pt")
    print("finished", model.num_timesteps, flush=True)


if __name__ == "__main__":
    main()
