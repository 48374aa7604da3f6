"""The ``atari`` entry: RL Zoo's Atari wrappers and frame stack, a CNN soft-Q model (built, barely trained)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from sb3_iq import ExpertData, IQLearn
from sb3_iq.iq import CnnSoftQPolicy
from tests.zoo.helpers import run_zoo

ENV_ID = "PongNoFrameskip-v4"


def pong_available() -> bool:
    try:
        import ale_py

        gym.register_envs(ale_py)
        gym.make(ENV_ID).close()
    except Exception:
        return False
    return True


pytestmark = [
    pytest.mark.skipif(not pong_available(), reason="needs ale-py and its Pong ROM"),
    # SB3's AtariWrapper resizes frames with OpenCV.
    pytest.mark.skipif(importlib.util.find_spec("cv2") is None, reason="needs OpenCV (opencv-python-headless)"),
]


def fake_demo(path: Path, n: int = 32, n_actions: int = 6) -> Path:
    """Random frames in the layout of the Zoo's Atari training env: 4 stacked 84 x 84 frames, channel first."""
    rng = np.random.default_rng(0)
    obs = rng.integers(0, 256, size=(n + 1, 4, 84, 84), dtype=np.uint8)
    ends = np.zeros(n, dtype=bool)
    ends[-1] = True
    ExpertData.from_transitions(obs[:-1], rng.integers(0, n_actions, size=n), obs[1:], ends, np.zeros(n, bool)).save(path)
    return path


def test_atari_entry_and_record_expert(tmp_path: Path) -> None:
    demo = fake_demo(tmp_path / "pong.npz")
    run_zoo(
        "train",
        *("--algo", "iq", "--env", ENV_ID, "-n", "24", "-f", str(tmp_path / "logs"), "--seed", "0", "--eval-freq", "-1"),
        *("-params", f"expert_data:'{demo}'", "buffer_size:64", "learning_starts:16", "batch_size:4"),
    )
    model = IQLearn.load(tmp_path / "logs" / "iq" / f"{ENV_ID}_1" / f"{ENV_ID}.zip")
    assert isinstance(model.policy, CnnSoftQPolicy)
    assert model.observation_space.shape == (4, 84, 84)
    # Demos recorded from that run have the layout the run was trained on.
    out = tmp_path / "recorded.npz"
    run_zoo(
        "record-expert",
        *("--algo", "iq", "--env", ENV_ID, "-f", str(tmp_path / "logs"), "-o", str(out), "--n-episodes", "1"),
        *("--env-kwargs", "max_episode_steps:200"),  # frames: about 40 agent steps
    )
    data = ExpertData.load(out)
    assert np.asarray(data.obs).shape[1:] == (4, 84, 84)
    data.check_spaces(model.observation_space, model.action_space)
