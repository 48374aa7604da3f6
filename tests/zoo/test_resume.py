"""``train --algo iq --save-freq N`` killed with SIGKILL, then ``-i CHECKPOINT``: the run ends where it would have."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch as th

from sb3_iq import IQLearn
from sb3_iq.common.checkpoint import complete_checkpoints
from tests.zoo.helpers import CARTPOLE_OFFLINE, iq_cartpole_params, run_zoo

REPO = Path(__file__).resolve().parents[2]


def train(folder: Path, demo: Path, *extra: str) -> subprocess.Popen:
    args = ["--algo", "iq", "--env", "CartPole-v1", "-n", "3000", "--seed", "3", "--num-threads", "1", "-f", str(folder)]
    args += ["--eval-freq", "-1", "--save-freq", "500", *extra, *iq_cartpole_params(demo)]
    command = [sys.executable, "-m", "sb3_iq.zoo", "train", *args]
    return subprocess.Popen(command, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def finish(process: subprocess.Popen) -> str:
    out, err = process.communicate(timeout=600)
    assert process.returncode == 0, err[-3000:]
    return out


def parameters(run: Path) -> dict[str, th.Tensor]:
    return IQLearn.load(run / "CartPole-v1.zip").policy.state_dict()


@pytest.mark.slow
def test_zoo_run_killed_then_resumed_with_i_ends_with_the_same_parameters(cartpole_demo, tmp_path):
    finish(train(tmp_path / "reference", cartpole_demo))
    reference = tmp_path / "reference" / "iq" / "CartPole-v1_1"

    killed = train(tmp_path / "killed", cartpole_demo)
    run_folder = tmp_path / "killed" / "iq" / "CartPole-v1_1"
    deadline = time.time() + 300
    while not complete_checkpoints(run_folder):
        assert killed.poll() is None, killed.communicate()[1][-3000:]
        assert time.time() < deadline
        time.sleep(0.02)
    time.sleep(0.2)
    killed.send_signal(signal.SIGKILL)
    killed.wait()
    assert not (run_folder / "CartPole-v1.zip").exists(), "the run finished before the kill: nothing was tested"
    steps, checkpoint = complete_checkpoints(run_folder)[-1]
    assert 0 < steps < 3000

    out = finish(train(tmp_path / "resumed", cartpole_demo, "-i", str(checkpoint)))
    assert f"Resuming from the checkpoint {checkpoint}" in out
    resumed = tmp_path / "resumed" / "iq" / "CartPole-v1_1"
    assert IQLearn.load(resumed / "CartPole-v1.zip").num_timesteps == 3000
    expected, actual = parameters(reference), parameters(resumed)
    for name in expected:
        assert th.equal(expected[name], actual[name]), name


def test_resuming_with_another_seed_keeps_the_checkpoint_s_seed_and_demos(cartpole_demo, tmp_path):
    """RL Zoo's default --seed -1 draws a new seed per command: the resumed run must keep the demos its seed chose."""
    # jittered subsampling: which rows are kept depends on the seed
    params = iq_cartpole_params(cartpole_demo, "expert_subsample:2", "expert_subsample_jitter:True")
    common = ("--eval-freq", "-1", "--save-freq", "32", *params)
    run_zoo("train", *CARTPOLE_OFFLINE, "-f", str(tmp_path / "reference"), *common)
    reference = tmp_path / "reference" / "iq" / "CartPole-v1_1"
    checkpoint = reference / "rl_model_32_steps.zip"
    assert checkpoint.is_file()
    run_zoo("train", *CARTPOLE_OFFLINE, "--seed", "5", "-f", str(tmp_path / "resumed"), "-i", str(checkpoint), *common)
    resumed = IQLearn.load(tmp_path / "resumed" / "iq" / "CartPole-v1_1" / "CartPole-v1.zip")
    assert resumed.seed == 0 and resumed.num_timesteps == 64
    expected = parameters(reference)
    for name, value in resumed.policy.state_dict().items():
        assert th.equal(expected[name], value), name


def test_checkpoint_interval_is_save_freq_steps_with_several_envs(pendulum_demo, tmp_path):
    """RL Zoo rounds --save-freq down to a multiple of n_envs for SB3's callback; the run's checkpoints keep it."""
    run_zoo(
        "train",
        *("--algo", "iq", "--env", "Pendulum-v1", "-n", "60", "-f", str(tmp_path), "--seed", "0", "--eval-freq", "-1"),
        *("--save-freq", "25", "-params", f"expert_data:'{pendulum_demo}'", "n_expert_trajectories:2", "n_envs:2"),
        *("learning_starts:20", "batch_size:16", "policy_kwargs:dict(net_arch=[16, 16])"),
    )
    run = tmp_path / "iq" / "Pendulum-v1_1"
    # steps go 2, 4, ...: the first checkpoints after 25 and 50 steps (RL Zoo's rounding would give 24 and 48)
    assert [steps for steps, _ in complete_checkpoints(run)] == [26, 50]


SAC_PENDULUM = ("--algo", "sac", "--env", "Pendulum-v1", "-n", "300", "--seed", "0", "--eval-freq", "-1", "--save-freq", "100")
TINY_SAC = ("-params", "learning_starts:50", "buffer_size:1000", "batch_size:16", "policy_kwargs:dict(net_arch=[16, 16])")


def test_resumable_checkpoints_of_sac_go_on_with_their_replay_buffer(tmp_path, monkeypatch):
    """``train --resumable-checkpoints --algo sac``: every zip kept, and ``-i`` on one goes on with its buffer."""
    import pickle

    from stable_baselines3 import SAC

    from sb3_iq.zoo import resume

    monkeypatch.setattr(resume, "RESUMABLE", dict(resume.RESUMABLE))  # the flag's install ends with the test
    run_zoo("train", "--resumable-checkpoints", *SAC_PENDULUM, "-f", str(tmp_path), *TINY_SAC)
    first = tmp_path / "sac" / "Pendulum-v1_1"
    assert [steps for steps, _ in complete_checkpoints(first)] == [100, 200]

    run_zoo(
        "train",
        "--resumable-checkpoints",
        *SAC_PENDULUM,
        "-f",
        str(tmp_path),
        "-i",
        str(first / "rl_model_100_steps.zip"),
        *TINY_SAC,
    )
    second = tmp_path / "sac" / "Pendulum-v1_2"
    assert SAC.load(second / "Pendulum-v1.zip").num_timesteps == 300  # counted on from the checkpoint's 100
    with open(second / "rl_model_replay_buffer_200_steps.pkl", "rb") as file:
        assert pickle.load(file).pos == 200  # the checkpoint's 100 transitions and the 100 since


def test_resumable_checkpoints_refuse_an_on_policy_algorithm(tmp_path, monkeypatch):
    from sb3_iq.zoo import resume

    monkeypatch.setattr(resume, "RESUMABLE", dict(resume.RESUMABLE))
    with pytest.raises(SystemExit, match=r"needs an off-policy --algo .*got --algo ppo"):
        run_zoo("train", "--resumable-checkpoints", "--algo", "ppo", "--env", "CartPole-v1", "-n", "64", "-f", str(tmp_path))


def test_without_the_flag_sac_keeps_rl_zoo_s_own_checkpoints(tmp_path):
    run_zoo("train", *SAC_PENDULUM, "-f", str(tmp_path), *TINY_SAC)
    run = tmp_path / "sac" / "Pendulum-v1_1"
    assert (run / "rl_model_100_steps.zip").is_file() and not complete_checkpoints(run)
