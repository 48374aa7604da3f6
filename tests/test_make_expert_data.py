"""scripts/make_expert_data.py: the steps of an expert trained over several resumed RL Zoo runs."""

from __future__ import annotations

import importlib
import json
import zipfile
from pathlib import Path

import pytest
import yaml

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture
def make_expert_data(monkeypatch: pytest.MonkeyPatch, tmp_path: Path):
    monkeypatch.syspath_prepend(str(REPO / "scripts"))
    module = importlib.import_module("make_expert_data")
    monkeypatch.setattr(module, "REPO", tmp_path)
    return module


def fake_model(path: Path, num_timesteps: int, resumed_from: str | None = None, env_id: str = "Ant-v5") -> Path:
    """A model zip holding only SB3's ``data`` JSON, and RL Zoo's ``args.yml`` beside it for a resumed run."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(path, "w") as archive:
        archive.writestr("data", json.dumps({"num_timesteps": num_timesteps}))
    if resumed_from is not None:
        args = path.parent / env_id / "args.yml"
        args.parent.mkdir(parents=True, exist_ok=True)
        args.write_text(yaml.dump({"algo": "sac", "env": env_id, "trained_agent": resumed_from}))
    return path


def test_resume_chain_follows_every_resumed_run(make_expert_data, tmp_path: Path) -> None:
    first = fake_model(tmp_path / "expert_data/training/Ant-v5_sac_200000_steps.zip", 200_000)
    second = fake_model(
        tmp_path / "logs/sac/Ant-v5_2/rl_model_50000_steps.zip", 50_000, "expert_data/training/Ant-v5_sac_200000_steps.zip"
    )
    third = fake_model(
        tmp_path / "logs/sac/Ant-v5_3/rl_model_100000_steps.zip", 100_000, "logs/sac/Ant-v5_2/rl_model_50000_steps.zip"
    )

    chain = make_expert_data.resume_chain(third, "Ant-v5")

    assert chain == [first, second, third]
    assert sum(make_expert_data.trained_steps(model) for model in chain) == 350_000


def test_resume_chain_of_a_run_that_was_not_resumed(make_expert_data, tmp_path: Path) -> None:
    model = fake_model(tmp_path / "logs/sac/Ant-v5_1/rl_model_400000_steps.zip", 400_000)
    (model.parent / "Ant-v5").mkdir()
    (model.parent / "Ant-v5" / "args.yml").write_text(yaml.dump({"algo": "sac", "trained_agent": ""}))

    assert make_expert_data.resume_chain(model, "Ant-v5") == [model]


def test_keep_copies_the_latest_checkpoint_with_the_steps_of_every_run(make_expert_data, tmp_path: Path, monkeypatch) -> None:
    from stable_baselines3 import SAC

    spec = make_expert_data.ExpertSpec(algo="sac", n_episodes=1, env_id="Pendulum-v1", run_name="Pendulum-v1_sac-s1")
    monkeypatch.setattr(make_expert_data, "LOG_FOLDER", tmp_path / "logs")
    folder = tmp_path / "logs/Pendulum-v1_sac-s1/sac/Pendulum-v1_2"
    fake_model(tmp_path / "expert_data/training/Pendulum-v1_sac-s1_300_steps.zip", 300)
    model = SAC("MlpPolicy", "Pendulum-v1", policy_kwargs=dict(net_arch=[8]), seed=0)
    model.num_timesteps = 100  # as RL Zoo's -i run counts: from 0
    for steps in (50, 100):
        model.save(folder / f"rl_model_{steps}_steps.zip")
    (folder / "Pendulum-v1").mkdir()
    (folder / "Pendulum-v1" / "args.yml").write_text(
        yaml.dump({"algo": "sac", "trained_agent": "expert_data/training/Pendulum-v1_sac-s1_300_steps.zip"})
    )

    kept = make_expert_data.keep("Pendulum-v1_sac-s1", spec)

    assert kept == tmp_path / "expert_data/training/Pendulum-v1_sac-s1_400_steps.zip"
    assert make_expert_data.trained_steps(kept) == 400
    assert make_expert_data.resume_chain(kept, "Pendulum-v1") == [kept]
    restored = SAC.load(kept, device="cpu")
    for name, value in model.policy.state_dict().items():
        assert (restored.policy.state_dict()[name] == value).all(), name
    assert not list(kept.parent.glob("*.partial.zip"))


def resumable_checkpoint(path: Path, num_timesteps: int, resumed_from: str | None = None) -> Path:
    """A fake checkpoint with the state file beside it that makes a run resumed from it count on from it."""
    fake_model(path, num_timesteps, resumed_from)
    path.with_name(path.name.replace("rl_model_", "rl_model_state_").replace(".zip", ".pkl")).write_bytes(b"")
    return path


def test_resume_chain_counts_a_run_gone_on_from_a_resumable_checkpoint_once(make_expert_data, tmp_path: Path) -> None:
    copy = fake_model(tmp_path / "expert_data/training/Ant-v5_sac_200000_steps.zip", 200_000)
    # resumed from the plain copy: counts from 0, its checkpoints resumable
    resumable_checkpoint(
        tmp_path / "logs/sac/Ant-v5_2/rl_model_50000_steps.zip", 50_000, "expert_data/training/Ant-v5_sac_200000_steps.zip"
    )
    # gone on from that checkpoint: counts on from its 50k
    last = fake_model(tmp_path / "logs/sac/Ant-v5_3/Ant-v5.zip", 120_000, "logs/sac/Ant-v5_2/rl_model_50000_steps.zip")

    chain = make_expert_data.resume_chain(last, "Ant-v5")

    assert chain == [copy, last]
    assert sum(make_expert_data.trained_steps(model) for model in chain) == 320_000


@pytest.fixture
def walker_spec(make_expert_data, tmp_path: Path, monkeypatch):
    monkeypatch.setattr(make_expert_data, "LOG_FOLDER", tmp_path / "logs")
    return make_expert_data.ExpertSpec(algo="sac", n_episodes=1, env_id="Walker2d-v5", run_name="Walker2d-v5_sac-s1")


def test_newest_checkpoint_looks_past_a_run_killed_before_its_first_checkpoint(make_expert_data, walker_spec, tmp_path):
    runs = tmp_path / "logs/Walker2d-v5_sac-s1/sac"
    for steps in (50_000, 100_000):
        resumable_checkpoint(runs / f"Walker2d-v5_1/rl_model_{steps}_steps.zip", steps)
    fake_model(runs / "Walker2d-v5_1/rl_model_150000_steps.zip", 150_000)  # no state file: not resumable
    (runs / "Walker2d-v5_2").mkdir()  # went on from 100k, killed before its first checkpoint

    assert make_expert_data.newest_checkpoint("Walker2d-v5", walker_spec) == runs / "Walker2d-v5_1/rl_model_100000_steps.zip"

    fake_model(runs / "Walker2d-v5_2/Walker2d-v5.zip", 500_000)  # finished
    assert make_expert_data.newest_checkpoint("Walker2d-v5", walker_spec) is None


def test_train_goes_on_from_the_newest_checkpoint_with_its_buffer(make_expert_data, walker_spec, tmp_path, monkeypatch):
    calls = []
    monkeypatch.setattr(make_expert_data.subprocess, "run", lambda cmd, **kwargs: calls.append(cmd))
    run = tmp_path / "logs/Walker2d-v5_sac-s1/sac/Walker2d-v5_1"

    make_expert_data.train("Walker2d-v5_sac-s1", walker_spec)  # a fresh run
    assert calls[-1][1:4] == ["-m", "sb3_iq.zoo", "train"] and "--resumable-checkpoints" in calls[-1]
    assert "-i" not in calls[-1]

    run.mkdir(parents=True)
    with pytest.raises(SystemExit, match="without a resumable checkpoint"):
        make_expert_data.train("Walker2d-v5_sac-s1", walker_spec)

    checkpoint = resumable_checkpoint(run / "rl_model_50000_steps.zip", 50_000)
    make_expert_data.train("Walker2d-v5_sac-s1", walker_spec)
    cmd = calls[-1]
    assert cmd[cmd.index("-i") + 1] == str(checkpoint)
    assert "learning_starts:0" not in cmd  # the buffer is kept: no warm-up to skip


def test_on_policy_experts_train_without_resumable_checkpoints(make_expert_data, tmp_path, monkeypatch):
    calls = []
    monkeypatch.setattr(make_expert_data.subprocess, "run", lambda cmd, **kwargs: calls.append(cmd))
    monkeypatch.setattr(make_expert_data, "LOG_FOLDER", tmp_path / "logs")
    spec = make_expert_data.ExpertSpec(algo="ppo", n_episodes=1, env_id="CartPole-v1", run_name="CartPole-v1_ppo-s9")
    make_expert_data.train("CartPole-v1_ppo-s9", spec)
    assert "--resumable-checkpoints" not in calls[-1]
