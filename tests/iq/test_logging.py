"""What a run logs, read back from the CSV file SB3's logger writes (not from the logger's internals)."""

from __future__ import annotations

import csv

import numpy as np
import pytest
from stable_baselines3.common.logger import configure

from sb3_iq import IQLearn

TINY = dict(net_arch=[16, 16])
TERMS = ("loss", "expert_loss", "chi2_loss", "value_loss", "q_expert", "reward_expert", "value_expert", "ent_coef")


def read_csv(folder) -> list[dict[str, str]]:
    with open(folder / "progress.csv", newline="") as file:
        return list(csv.DictReader(file))


@pytest.mark.parametrize("env_id, demos_name", [("CartPole-v1", "cartpole_demos"), ("Pendulum-v1", "pendulum_demos")])
def test_offline_runs_log_every_loss_term(env_id, demos_name, request, tmp_path):
    model = IQLearn(
        "MlpPolicy", env_id, expert_data=request.getfixturevalue(demos_name), online=False, batch_size=8, policy_kwargs=TINY
    )
    model.set_logger(configure(str(tmp_path), ["csv"]))
    model.learn(250, log_interval=100)
    rows = read_csv(tmp_path)
    # a row every 100 gradient steps, and one for the last 50
    assert [int(row["time/total_timesteps"]) for row in rows] == [100, 200, 250]
    for row in rows:
        for term in TERMS:
            assert np.isfinite(float(row[f"train/{term}"])), term
    assert int(rows[-1]["train/n_updates"]) == 250
    # the values are means over each interval, not the last step's: they change from row to row
    assert len({row["train/loss"] for row in rows}) == 3


def test_offline_log_interval_defaults_to_1000_gradient_steps(cartpole_demos, tmp_path):
    model = IQLearn("MlpPolicy", "CartPole-v1", expert_data=cartpole_demos, online=False, batch_size=8, policy_kwargs=TINY)
    model.set_logger(configure(str(tmp_path), ["csv"]))
    model.learn(2000)
    assert [int(row["time/total_timesteps"]) for row in read_csv(tmp_path)] == [1000, 2000]


@pytest.mark.parametrize("env_id, demos_name", [("CartPole-v1", "cartpole_demos"), ("Pendulum-v1", "pendulum_demos")])
def test_online_runs_log_every_loss_term_on_both_sources(env_id, demos_name, request, tmp_path):
    model = IQLearn(
        "MlpPolicy",
        env_id,
        expert_data=request.getfixturevalue(demos_name),
        batch_size=8,
        learning_starts=20,
        buffer_size=500,
        policy_kwargs=TINY,
    )
    model.set_logger(configure(str(tmp_path), ["csv"]))
    model.learn(400, log_interval=1)
    rows = [row for row in read_csv(tmp_path) if row.get("train/loss")]
    assert rows, "no row with training metrics"
    for term in (*TERMS, "q_agent", "reward_agent", "value_agent"):
        assert np.isfinite(float(rows[-1][f"train/{term}"])), term
    if env_id == "Pendulum-v1":
        assert np.isfinite(float(rows[-1]["train/actor_loss"]))


def test_tensorboard_gets_the_training_metrics(cartpole_demos, tmp_path):
    pytest.importorskip("tensorboard", reason="tensorboard is an optional extra: pip install 'sb3-iq[extra]'")
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    model = IQLearn(
        "MlpPolicy",
        "CartPole-v1",
        expert_data=cartpole_demos,
        online=False,
        batch_size=8,
        policy_kwargs=TINY,
        tensorboard_log=str(tmp_path),
    )
    model.learn(200, log_interval=100)
    (run,) = list(tmp_path.iterdir())
    events = EventAccumulator(str(run))
    events.Reload()
    tags = set(events.Tags()["scalars"])
    assert {f"train/{term}" for term in TERMS} <= tags
    assert [event.step for event in events.Scalars("train/loss")] == [100, 200]
