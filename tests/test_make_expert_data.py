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
