"""The evaluation recipe of docs/iq_learn.md ("Scoring during training") does what the page says."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
from stable_baselines3.common.callbacks import EvalCallback
from stable_baselines3.common.env_util import make_vec_env

from sb3_iq import IQLearn

PAGE = Path(__file__).resolve().parents[2] / "docs" / "iq_learn.md"


def recipe_namespace() -> dict:
    section = PAGE.read_text().split("## Scoring during training", 1)[1].split("\n## ", 1)[0]
    (code,) = re.findall(r"```python\n(.*?)```", section, flags=re.DOTALL)
    namespace: dict = {}
    exec(code, namespace)  # the page's own code, as a user would paste it
    return namespace


def evaluations(callback_class: type[EvalCallback], pendulum_demos) -> list[float]:
    # The policy never updates (learning never starts): evaluations differ only by the states they start from.
    model = IQLearn("MlpPolicy", "Pendulum-v1", expert_data=pendulum_demos, learning_starts=10**9, batch_size=64, seed=0)
    means: list[float] = []

    class Recording(callback_class):  # type: ignore[misc, valid-type]
        def _on_step(self) -> bool:
            result = super()._on_step()
            if self.eval_freq > 0 and self.n_calls % self.eval_freq == 0:
                means.append(self.last_mean_reward)
            return result

    callback = Recording(make_vec_env("Pendulum-v1", n_envs=5, seed=3), eval_freq=100, n_eval_episodes=5)
    model.learn(300, callback=callback)
    return means


def test_fixed_states_recipe_gives_a_fixed_policy_the_same_score_at_every_evaluation(pendulum_demos):
    fixed = evaluations(recipe_namespace()["FixedStatesEvalCallback"], pendulum_demos)
    assert len(fixed) == 3 and fixed[0] == fixed[1] == fixed[2], fixed
    drawn = evaluations(EvalCallback, pendulum_demos)  # SB3's: new initial states at every evaluation
    assert len(set(np.round(drawn, 6))) > 1, drawn
