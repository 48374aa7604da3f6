"""A run killed with SIGKILL resumes from its last checkpoint and ends where the uninterrupted run ends."""

from __future__ import annotations

import os
import pickle
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch as th
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import VecNormalize

from sb3_iq import IQLearn
from sb3_iq.common.checkpoint import (
    ResumableCheckpointCallback,
    checkpoint_files,
    complete_checkpoints,
    latest_checkpoint,
    load_checkpoint,
)
from sb3_iq.iq import NonFiniteLossError
from tests.iq.resumable_run import RUNS

REPO = Path(__file__).resolve().parents[2]
TINY = dict(net_arch=[16, 16])


def run(kind: str, folder: Path) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "tests.iq.resumable_run", kind, str(folder)],
        cwd=REPO,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def finish(process: subprocess.Popen) -> str:
    out, err = process.communicate(timeout=600)
    assert process.returncode == 0, err[-3000:]
    assert "finished" in out
    return out


def kill_after_first_checkpoint(kind: str, folder: Path, delay: float) -> int:
    """Start the run, SIGKILL it ``delay`` seconds after its first checkpoint; return the newest checkpoint's step."""
    process = run(kind, folder)
    deadline = time.time() + 300
    while not complete_checkpoints(folder / "checkpoints"):
        assert process.poll() is None, process.communicate()[1][-3000:]
        assert time.time() < deadline
        time.sleep(0.02)
    time.sleep(delay)
    process.send_signal(signal.SIGKILL)
    process.wait()
    assert not (folder / "final.pt").exists(), "the run finished before the kill: nothing was tested"
    return complete_checkpoints(folder / "checkpoints")[-1][0]


@pytest.mark.slow
@pytest.mark.parametrize("kind", sorted(RUNS))
def test_sigkill_then_resume_reaches_the_same_parameters(kind, tmp_path):
    reference, interrupted = tmp_path / "reference", tmp_path / "interrupted"
    finish(run(kind, reference))
    budget, _ = RUNS[kind]
    resumed_from = kill_after_first_checkpoint(kind, interrupted, delay=0.3)
    assert 0 < resumed_from < budget
    out = finish(run(kind, interrupted))  # the same command again: it goes on from the checkpoint
    assert f"resuming from rl_model_{resumed_from}_steps.zip" in out
    expected, actual = th.load(reference / "final.pt"), th.load(interrupted / "final.pt")
    assert expected.keys() == actual.keys()
    for name in expected:
        assert th.equal(expected[name], actual[name]), name


def test_checkpoints_are_complete_and_only_the_newest_are_kept(pendulum_demos, tmp_path):
    model = IQLearn(
        "MlpPolicy", "Pendulum-v1", expert_data=pendulum_demos, batch_size=8, learning_starts=20, policy_kwargs=TINY, seed=0
    )
    callback = ResumableCheckpointCallback(save_freq=40, save_path=tmp_path, keep=2)
    model.learn(200, callback=callback)
    steps = [step for step, _ in complete_checkpoints(tmp_path)]
    assert steps == [160, 200] or steps == [120, 160], steps  # taken at the start of the rollout after each 40 steps
    assert sorted(os.listdir(tmp_path)) == sorted(
        name
        for step in steps
        for name in (
            f"rl_model_{step}_steps.zip",
            f"rl_model_replay_buffer_{step}_steps.pkl",
            f"rl_model_state_{step}_steps.pkl",
        )
    )
    resumed = load_checkpoint(tmp_path)
    assert resumed.num_timesteps == steps[-1] and resumed.checkpoint_total_timesteps == 200
    assert resumed.replay_buffer is not None and resumed.replay_buffer.size() == steps[-1]
    assert resumed.expert_buffer is not None  # the demos came back from the checkpoint


def test_the_vec_normalize_statistics_of_a_checkpoint_go_into_an_env_that_has_its_own(pendulum_demos, tmp_path):
    """RL Zoo resumes a run in an env with a new VecNormalize: the checkpoint's statistics must replace its own."""
    model = IQLearn(
        "MlpPolicy",
        VecNormalize(make_vec_env("Pendulum-v1", seed=0)),
        expert_data=pendulum_demos,
        batch_size=8,
        learning_starts=20,
        policy_kwargs=TINY,
        seed=0,
    )
    model.learn(120, callback=ResumableCheckpointCallback(save_freq=40, save_path=tmp_path))
    step, path = complete_checkpoints(tmp_path)[-1]
    with open(checkpoint_files(path)["state"], "rb") as file:
        saved = pickle.loads(pickle.load(file)["vec_normalize"])
    fresh = VecNormalize(make_vec_env("Pendulum-v1", seed=1))
    assert not np.allclose(fresh.obs_rms.mean, saved.obs_rms.mean)
    resumed = load_checkpoint(tmp_path, env=fresh)
    in_use = resumed.get_vec_normalize_env()
    assert in_use is fresh  # the env given is kept, with the checkpoint's statistics
    np.testing.assert_array_equal(in_use.obs_rms.mean, saved.obs_rms.mean)
    np.testing.assert_array_equal(in_use.obs_rms.var, saved.obs_rms.var)
    np.testing.assert_array_equal(in_use.ret_rms.var, saved.ret_rms.var)
    assert resumed.num_timesteps == step


def test_a_checkpoint_without_its_state_file_is_not_used(cartpole_demos, tmp_path):
    model = IQLearn("MlpPolicy", "CartPole-v1", expert_data=cartpole_demos, online=False, batch_size=8, policy_kwargs=TINY)
    model.learn(100, callback=ResumableCheckpointCallback(save_freq=50, save_path=tmp_path))
    # a kill between the state file and the zip of a later checkpoint leaves a zip-less state: ignored
    (tmp_path / "rl_model_state_150_steps.pkl").write_bytes(b"partial")
    assert latest_checkpoint(tmp_path) == tmp_path / "rl_model_100_steps.zip"
    # and a state file cut short is reported as such
    (tmp_path / "rl_model_state_100_steps.pkl").write_bytes(b"cut")
    with pytest.raises(ValueError, match="cannot read the checkpoint's state"):
        load_checkpoint(tmp_path / "rl_model_100_steps.zip")


def test_divergence_stops_with_the_term_and_step_and_keeps_the_last_good_checkpoint(cartpole_demos, tmp_path):
    model = IQLearn("MlpPolicy", "CartPole-v1", expert_data=cartpole_demos, online=False, batch_size=8, policy_kwargs=TINY)
    callback = ResumableCheckpointCallback(save_freq=20, save_path=tmp_path, keep=1)
    model.learn(60, callback=callback)
    with th.no_grad():
        next(model.policy.q_net.parameters()).fill_(float("nan"))
    with pytest.warns(UserWarning, match="non-finite parameters: no checkpoint taken"):
        callback.save_checkpoint()  # a checkpoint due now would hold the NaN weights: refused
    with pytest.raises(NonFiniteLossError, match=r"non-finite .*loss.* at gradient step 60"):
        model.learn(60, callback=callback, reset_num_timesteps=False)
    good = load_checkpoint(tmp_path)
    assert good.num_timesteps == 60
    assert all(th.isfinite(p).all() for p in good.policy.parameters())
    obs = np.asarray(cartpole_demos.obs[:4])
    assert good.predict(obs, deterministic=True)[0].shape == (4,)


def test_the_extra_state_of_a_checkpoint_comes_back_on_load(cartpole_demos, tmp_path):
    model = IQLearn("MlpPolicy", "CartPole-v1", expert_data=cartpole_demos, online=False, batch_size=8, policy_kwargs=TINY)
    history: list[int] = []

    def note() -> dict[str, list[int]]:
        history.append(model.num_timesteps)
        return {"taken_at": list(history)}

    model.learn(100, callback=ResumableCheckpointCallback(save_freq=50, save_path=tmp_path, extra_state=note))
    assert history == [50, 100]
    assert load_checkpoint(tmp_path).checkpoint_extra_state == {"taken_at": [50, 100]}
    # a checkpoint taken without extra_state gives None
    plain = tmp_path / "plain"
    model.learn(50, callback=ResumableCheckpointCallback(save_freq=50, save_path=plain), reset_num_timesteps=False)
    assert load_checkpoint(plain).checkpoint_extra_state is None


def test_a_resumed_run_does_not_save_again_the_checkpoint_it_started_from(cartpole_demos, tmp_path):
    model = IQLearn("MlpPolicy", "CartPole-v1", expert_data=cartpole_demos, online=False, batch_size=8, policy_kwargs=TINY)
    model.learn(100, callback=ResumableCheckpointCallback(save_freq=50, save_path=tmp_path))
    resumed = load_checkpoint(tmp_path)
    saves: list[int] = []
    callback = ResumableCheckpointCallback(50, tmp_path, extra_state=lambda: saves.append(resumed.num_timesteps))
    resumed.learn(30, callback=callback, reset_num_timesteps=False)  # to step 130: no checkpoint is due
    assert saves == [] and [step for step, _ in complete_checkpoints(tmp_path)] == [50, 100]
    resumed.learn(20, callback=callback, reset_num_timesteps=False)
    assert saves == [150]


def test_keep_models_keeps_every_checkpoint_s_model_and_resumes_from_the_newest_whole_one(cartpole_demos, tmp_path):
    model = IQLearn("MlpPolicy", "CartPole-v1", expert_data=cartpole_demos, online=False, batch_size=8, policy_kwargs=TINY)
    model.learn(150, callback=ResumableCheckpointCallback(save_freq=50, save_path=tmp_path, keep=1, keep_models=True))
    assert sorted(os.listdir(tmp_path)) == [
        "rl_model_100_steps.zip",
        "rl_model_150_steps.zip",
        "rl_model_50_steps.zip",
        "rl_model_state_150_steps.pkl",
    ]
    # the older zips are policies to score, not checkpoints: only the newest one with its state is resumed from
    assert [step for step, _ in complete_checkpoints(tmp_path)] == [150]
    assert load_checkpoint(tmp_path).num_timesteps == 150
    kept = IQLearn.load(tmp_path / "rl_model_50_steps.zip")
    assert kept.num_timesteps == 50
