"""Every shipped demo file loads, fits its env, and matches the manifest."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest

from sb3_iq import ExpertData
from sb3_iq.paths import REPO_ROOT

EXPERT_DATA = REPO_ROOT / "expert_data"
MANIFEST = json.loads((EXPERT_DATA / "manifest.json").read_text())


def test_every_file_is_in_the_manifest():
    assert sorted(path.stem for path in EXPERT_DATA.glob("*.npz")) == sorted(MANIFEST)


@pytest.mark.parametrize("name", sorted(MANIFEST))
def test_shipped_demo_loads_and_fits_its_env(name):
    data = ExpertData.load(EXPERT_DATA / f"{name}.npz")
    entry = MANIFEST[name]
    env_id = entry["env"]
    assert name == env_id or name.startswith(f"{env_id}_")  # <env_id>.npz, or <env_id>_<expert>.npz
    assert data.metadata["env_id"] == env_id
    assert data.metadata["deterministic"] == str(entry["actions"] == "deterministic")
    assert data.n_trajectories == entry["trajectories"] >= 25
    assert len(data) == entry["transitions"]
    assert data.episode_returns is not None
    assert np.mean(data.episode_returns) == pytest.approx(entry["mean_return"], abs=0.01)
    env = gym.make(env_id)
    try:
        data.check_spaces(env.observation_space, env.action_space)
    finally:
        env.close()
