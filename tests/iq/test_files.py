"""Model files: saves that a kill cannot corrupt, and loads that say what a wrong or broken file is."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
import zipfile
from pathlib import Path

import pytest
from stable_baselines3 import DQN, PPO, SAC

from sb3_iq import IQLearn, IQLearnSAC, IQLearnSoftQ

TINY = dict(net_arch=[8])  # copied where used: SB3 writes into the policy_kwargs it is given
REPO = Path(__file__).resolve().parents[2]

SAVE_FOREVER = textwrap.dedent("""
    import sys, torch
    torch.set_num_threads(1)
    from sb3_iq import IQLearn
    from tests.iq.demos import make_env, random_demos
    model = IQLearn("MlpPolicy", "CartPole-v1", expert_data=random_demos(make_env("mlp", True)), online=False,
                    policy_kwargs=dict(net_arch=[256, 256]))
    model.save(sys.argv[1])
    print("saved", flush=True)
    while True:
        model.save(sys.argv[1])
    """)


def test_a_kill_during_save_leaves_a_loadable_file(tmp_path):
    path = tmp_path / "model.zip"
    for delay in (0.05, 0.13, 0.31):
        child = subprocess.Popen([sys.executable, "-c", SAVE_FOREVER, str(path)], cwd=REPO, stdout=subprocess.PIPE, text=True)
        assert child.stdout is not None
        assert child.stdout.readline().strip() == "saved"
        time.sleep(delay)  # somewhere inside one of the saves that follow
        child.send_signal(signal.SIGKILL)
        child.wait()
        model = IQLearn.load(path)
        assert isinstance(model, IQLearnSoftQ)
    # no temporary file is left behind for the reader to trip on, apart from the one the last kill interrupted
    leftovers = [name for name in os.listdir(tmp_path) if name != "model.zip"]
    assert len(leftovers) <= 3 and all(name.startswith(".model.zip.") for name in leftovers)


def test_save_adds_zip_and_keeps_the_old_file_when_the_save_fails(cartpole_demos, tmp_path, monkeypatch):
    model = IQLearn("MlpPolicy", "CartPole-v1", expert_data=cartpole_demos, online=False, policy_kwargs=dict(TINY))
    model.save(tmp_path / "m")
    assert (tmp_path / "m.zip").is_file()
    before = (tmp_path / "m.zip").read_bytes()

    def broken(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr("stable_baselines3.common.save_util.data_to_json", broken)
    with pytest.raises(OSError, match="disk full"):
        model.save(tmp_path / "m.zip")
    assert (tmp_path / "m.zip").read_bytes() == before
    assert os.listdir(tmp_path) == ["m.zip"]


def test_loading_other_algorithms_says_what_the_file_is(tmp_path):
    SAC("MlpPolicy", "Pendulum-v1", policy_kwargs=dict(n_critics=1, net_arch=[8])).save(tmp_path / "sac1")
    SAC("MlpPolicy", "Pendulum-v1", policy_kwargs=dict(TINY)).save(tmp_path / "sac2")
    DQN("MlpPolicy", "CartPole-v1", policy_kwargs=dict(TINY)).save(tmp_path / "dqn")
    for name, algo in (("sac1", "SAC"), ("sac2", "SAC"), ("dqn", "DQN")):
        with pytest.raises(ValueError, match=rf"{name}\.zip: is a model of another algorithm .*{algo}\?"):
            IQLearn.load(tmp_path / f"{name}.zip")
        with pytest.raises(ValueError, match="cannot load"):
            IQLearnSAC.load(tmp_path / f"{name}.zip")
    # PPO's and A2C's policies live in stable_baselines3.common: the file is named without a guess
    PPO("MlpPolicy", "CartPole-v1", policy_kwargs=dict(net_arch=[8])).save(tmp_path / "ppo")
    with pytest.raises(
        ValueError, match=r"another algorithm \(its policy is stable_baselines3\.common\.policies\.ActorCriticPolicy\)"
    ):
        IQLearn.load(tmp_path / "ppo.zip")


def test_loading_the_other_variant_says_so(cartpole_demos, tmp_path):
    IQLearn("MlpPolicy", "CartPole-v1", expert_data=cartpole_demos, online=False, policy_kwargs=dict(TINY)).save(
        tmp_path / "m"
    )
    with pytest.raises(ValueError, match=r"m\.zip: is a IQLearnSoftQ model, not a IQLearnSAC one"):
        IQLearnSAC.load(tmp_path / "m.zip")


def test_loading_broken_files_raises_value_error(cartpole_demos, tmp_path):
    IQLearn("MlpPolicy", "CartPole-v1", expert_data=cartpole_demos, online=False, policy_kwargs=dict(TINY)).save(
        tmp_path / "m"
    )
    whole = (tmp_path / "m.zip").read_bytes()
    for cut in (0, 10, len(whole) // 3, len(whole) // 2, len(whole) - 30):
        (tmp_path / "cut.zip").write_bytes(whole[:cut])
        with pytest.raises(ValueError, match=r"cut\.zip: is not a complete"):
            IQLearn.load(tmp_path / "cut.zip")
    # bytes changed inside the stored weights (not in a header field no reader checks, such as a timestamp)
    with zipfile.ZipFile(tmp_path / "m.zip") as archive:
        info = archive.getinfo("policy.pth")
    start = info.header_offset + 30 + len(info.filename.encode()) + len(info.extra) + info.compress_size // 2
    flipped = bytearray(whole)
    flipped[start : start + 8] = bytes(b ^ 0xFF for b in flipped[start : start + 8])
    (tmp_path / "flipped.zip").write_bytes(bytes(flipped))
    with pytest.raises(ValueError, match=r"flipped\.zip: is (a corrupt|not a complete)"):
        IQLearn.load(tmp_path / "flipped.zip")
    (tmp_path / "text.zip").write_text("not a zip")
    with pytest.raises(ValueError, match="not a complete model zip"):
        IQLearn.load(tmp_path / "text.zip")
    with pytest.raises(FileNotFoundError, match="no such model file"):
        IQLearn.load(tmp_path / "absent.zip")


def test_replay_buffer_save_is_atomic_and_round_trips(pendulum_demos, tmp_path):
    model = IQLearn(
        "MlpPolicy", "Pendulum-v1", expert_data=pendulum_demos, learning_starts=10, buffer_size=200, policy_kwargs=dict(TINY)
    )
    model.learn(30)
    model.save_replay_buffer(tmp_path / "buffer")
    assert os.listdir(tmp_path) == ["buffer.pkl"]
    other = IQLearn("MlpPolicy", "Pendulum-v1", expert_data=pendulum_demos, policy_kwargs=dict(TINY))
    other.load_replay_buffer(tmp_path / "buffer.pkl")
    assert other.replay_buffer is not None and other.replay_buffer.pos == 30


def test_a_model_without_a_replay_buffer_warns_and_writes_nothing(cartpole_demos, tmp_path):
    # RL Zoo's --save-replay-buffer on an offline run: SB3 would raise after the model zip is written
    kwargs = dict(expert_data=cartpole_demos, online=False, batch_size=8, policy_kwargs=dict(TINY))
    model = IQLearn("MlpPolicy", "CartPole-v1", **kwargs)
    model.learn(5)
    with pytest.warns(UserWarning, match="no replay buffer written: this model has none"):
        model.save_replay_buffer(tmp_path / "buffer.pkl")
    assert os.listdir(tmp_path) == []
