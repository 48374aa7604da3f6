"""The launcher: ``python -m sb3_iq.zoo train / enjoy / record_video`` with ``--algo iq``."""

from __future__ import annotations

import importlib.util
import inspect
import json
import os
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import yaml
from stable_baselines3.common.running_mean_std import RunningMeanStd
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

from sb3_iq import ExpertData, IQLearn, IQLearnSAC, IQLearnSoftQ
from sb3_iq.zoo import ALGO_NAME, DEFAULT_CONFIG, REPO_ROOT, register
from sb3_iq.zoo.__main__ import main, train_args
from sb3_iq.zoo.hyperparams_opt import convert_iq_params, sample_iq_params
from tests.zoo.helpers import CARTPOLE_OFFLINE, iq_cartpole_params, run_zoo

#: expert_data/manifest.json: how each shipped demo file was made, keyed by file stem
MANIFEST = json.loads((REPO_ROOT / "expert_data" / "manifest.json").read_text())

ENV_IDS = [
    "CartPole-v1",
    "Acrobot-v1",
    "LunarLander-v3",
    "MountainCar-v0",
    "Pendulum-v1",
    "Hopper-v5",
    "HalfCheetah-v5",
    "Walker2d-v5",
    "Ant-v5",
    "Humanoid-v5",
]
#: RL Zoo's own keys of a hyperparameter entry (consumed by its ExperimentManager, not passed to the model).
ZOO_KEYS = {"n_timesteps", "policy", "normalize", "n_envs", "env_wrapper", "frame_stack", "callback", "env_kwargs"}


def load_config(path: Path = DEFAULT_CONFIG) -> dict:
    with open(path) as file:
        return yaml.safe_load(file)


def saved_config(run: Path, env_id: str) -> dict:
    with open(run / env_id / "config.yml") as file:
        return dict(yaml.load(file, Loader=yaml.UnsafeLoader))


def test_register_adds_iq_to_rl_zoo_registries() -> None:
    from rl_zoo3.hyperparams_opt import HYPERPARAMS_CONVERTER, HYPERPARAMS_SAMPLER
    from rl_zoo3.utils import ALGOS

    register()
    register()  # idempotent
    assert ALGOS[ALGO_NAME] is IQLearn
    assert HYPERPARAMS_SAMPLER[ALGO_NAME] is sample_iq_params
    assert HYPERPARAMS_CONVERTER[ALGO_NAME] is convert_iq_params


def test_usage_and_unknown_subcommand(capsys: pytest.CaptureFixture[str]) -> None:
    main(["--help"])
    assert "record-expert" in capsys.readouterr().out
    with pytest.raises(SystemExit):
        main([])
    with pytest.raises(SystemExit, match="unknown subcommand 'fly'"):
        main(["fly"])


def test_train_args_add_the_project_config_for_iq_only() -> None:
    conf = ["--conf-file", str(DEFAULT_CONFIG)]
    assert train_args(["--algo", "iq", "-n", "10"]) == ["--algo", "iq", "-n", "10", *conf]
    assert train_args(["--algo=iq", "-params", "batch_size:64"]) == ["--algo=iq", "-params", "batch_size:64", *conf]
    for args in (["--algo", "iq", "-conf", "my.yml"], ["--algo", "iq", "--conf-file=my.yml"], ["--algo", "ppo"], []):
        assert train_args(args) == args


@pytest.mark.parametrize("storage", [None, "sqlite:///study.db"])
def test_optimisation_report_without_pandas_is_a_warning(
    storage: str | None, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    import rl_zoo3.train

    def train_without_pandas() -> None:
        raise ImportError("Missing optional dependency 'pandas'.")

    monkeypatch.setattr(rl_zoo3.train, "train", train_without_pandas)
    args = ["train", "--algo", "iq", "--env", "CartPole-v1", "-optimize"] + (["--storage", storage] if storage else [])
    main(args)
    err = capsys.readouterr().err
    assert "could not write its report" in err and "pip install pandas" in err
    assert (f"every trial is kept in {storage}" if storage else "pass --storage to keep them") in err
    with pytest.raises(ImportError, match="pandas"):  # without -optimize the same error is not RL Zoo's report
        main(["train", "--algo", "iq", "--env", "CartPole-v1"])


def test_iq_yml_has_an_entry_per_env() -> None:
    config = load_config()
    assert set(config) == {*ENV_IDS, "atari"}
    allowed = ZOO_KEYS | set(inspect.signature(IQLearn.__init__).parameters)
    for env_id, entry in config.items():
        assert set(entry) <= allowed, f"{env_id}: unknown keys {set(entry) - allowed}"
        assert {"expert_data", "n_expert_trajectories", "expert_subsample", "n_timesteps", "policy"} <= set(entry)
        if env_id != "atari":
            gym.spec(env_id)  # registered
            # the shipped demo of this env (<env_id>.npz, or <env_id>_<expert>.npz for a second expert), or the
            # file the manifest will list once its expert is trained
            stem = Path(entry["expert_data"]).stem
            assert entry["expert_data"] == f"expert_data/{stem}.npz"
            assert MANIFEST.get(stem, {"env": env_id})["env"] == env_id
    # The paper's offline discrete settings: its subsampling, and a demo count of its Fig. 2.
    # gamma and temperature are the paper's, changed where the tuning demos chose otherwise (docs/benchmarks.md)
    offline = (("CartPole-v1", 7, 20, 0.99, 0.01), ("Acrobot-v1", 1, 5, 0.0, 0.1), ("LunarLander-v3", 1, 5, 0.0, 0.01))
    for env_id, n_demos, subsample, gamma, ent_coef in offline:
        entry = config[env_id]
        assert (entry["online"], entry["n_expert_trajectories"], entry["expert_subsample"]) == (False, n_demos, subsample)
        assert (REPO_ROOT / entry["expert_data"]).is_file()
        assert (entry["learning_rate"], entry["batch_size"]) == (1e-4, 32)
        assert (entry.get("gamma", 0.99), entry["ent_coef"]) == (gamma, ent_coef), env_id
    assert config["Pendulum-v1"]["n_expert_trajectories"] == 3
    values = {env_id: config[env_id]["value_term"] for env_id in ENV_IDS[5:]}
    assert values == {
        "Hopper-v5": "v0",
        "Walker2d-v5": "v0",
        "Humanoid-v5": "v0",
        "HalfCheetah-v5": "mixture",
        "Ant-v5": "mixture",
    }
    assert (config["Ant-v5"]["ent_coef"], config["Humanoid-v5"]["ent_coef"]) == (1e-3, 0.3)
    atari = config["atari"]
    assert (atari["frame_stack"], atari["policy"], atari["online"]) == (4, "CnnPolicy", True)
    assert atari["env_wrapper"] == ["stable_baselines3.common.atari_wrappers.AtariWrapper"]


def test_train_offline_saves_a_model_that_loads(iq_cartpole_run: Path) -> None:
    run = iq_cartpole_run / "iq" / "CartPole-v1_1"
    assert saved_config(run, "CartPole-v1")["online"] is False
    assert (run / "evaluations.npz").is_file()  # EvalCallback fires on gradient steps offline
    model = IQLearn.load(run / "CartPole-v1.zip")
    assert isinstance(model, IQLearnSoftQ)
    assert model.num_timesteps == 64 and not model.online
    assert model.replay_buffer is None
    action, _ = model.predict(np.zeros(4, dtype=np.float32), deterministic=True)
    assert action in (0, 1)


def test_continue_training(iq_cartpole_run: Path, cartpole_demo: Path, tmp_path: Path) -> None:
    trained = iq_cartpole_run / "iq" / "CartPole-v1_1" / "CartPole-v1.zip"
    run_zoo(
        "train",
        *CARTPOLE_OFFLINE,
        "-f",
        str(tmp_path),
        "--eval-freq",
        "-1",
        "-i",
        str(trained),
        *iq_cartpole_params(cartpole_demo),
    )
    model = IQLearn.load(tmp_path / "iq" / "CartPole-v1_1" / "CartPole-v1.zip")
    assert model._n_updates == 2 * 64


def test_enjoy_does_not_allocate_a_replay_buffer(
    iq_cartpole_run: Path, replay_buffers_built: list[int], capsys: pytest.CaptureFixture[str]
) -> None:
    run_zoo("enjoy", "--algo", "iq", "--env", "CartPole-v1", "-f", str(iq_cartpole_run), "--no-render", "-n", "50")
    assert "CartPole-v1_1/CartPole-v1.zip" in capsys.readouterr().out
    assert replay_buffers_built == []


@pytest.mark.skipif(importlib.util.find_spec("imageio_ffmpeg") is None, reason="needs ffmpeg (imageio_ffmpeg)")
def test_record_video(iq_cartpole_run: Path, tmp_path: Path, replay_buffers_built: list[int]) -> None:
    run_zoo(
        "record_video", "--algo", "iq", "--env", "CartPole-v1", "-f", str(iq_cartpole_run), "-n", "20", "-o", str(tmp_path)
    )
    assert len(list(tmp_path.glob("*.mp4"))) == 1
    assert replay_buffers_built == []


def test_train_online_with_normalize(iq_pendulum_run: Path) -> None:
    run = iq_pendulum_run / "iq" / "Pendulum-v1_1"
    assert saved_config(run, "Pendulum-v1")["normalize"] is True
    model = IQLearn.load(run / "Pendulum-v1.zip")
    assert isinstance(model, IQLearnSAC) and model.online and model.num_timesteps == 300
    stats = VecNormalize.load(str(run / "Pendulum-v1" / "vecnormalize.pkl"), DummyVecEnv([lambda: gym.make("Pendulum-v1")]))
    assert isinstance(stats.obs_rms, RunningMeanStd) and stats.obs_rms.count > 300  # updated on every env step


def test_missing_demo_file_is_a_clear_error(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match=r"expert_data='no_such_demos\.npz': no such file: .*record-expert"):
        run_zoo("train", *CARTPOLE_OFFLINE, "-f", str(tmp_path), "-params", "expert_data:'no_such_demos.npz'")


def test_default_config_and_repo_relative_demo_from_another_cwd(
    cartpole_demo: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    cwd = tmp_path / "elsewhere" / "deeper"
    cwd.mkdir(parents=True)
    monkeypatch.chdir(cwd)
    relative = os.path.relpath(cartpole_demo, REPO_ROOT)
    assert not Path(relative).exists()  # only from the repository root
    selection = ("n_expert_trajectories:2", "expert_subsample:3")
    run_zoo("train", *CARTPOLE_OFFLINE, "-f", "logs", *iq_cartpole_params(Path(relative), *selection))
    run = cwd / "logs" / "iq" / "CartPole-v1_1"
    with open(run / "CartPole-v1" / "args.yml") as file:
        assert yaml.load(file, Loader=yaml.UnsafeLoader)["conf_file"] == str(DEFAULT_CONFIG)
    config = saved_config(run, "CartPole-v1")
    assert (config["expert_data"], config["n_expert_trajectories"], config["expert_subsample"]) == (relative, 2, 3)
    # The selection applies to the demonstrations (the run's seed 0 picks the trajectories).
    model = IQLearn.load(run / "CartPole-v1.zip", expert_data=relative)
    assert model.expert_buffer is not None
    assert model.expert_buffer.buffer_size == len(ExpertData.load(cartpole_demo, n_trajectories=2, subsample=3, seed=0))


def test_shipped_cartpole_demo_from_another_cwd(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    run_zoo("train", "--algo", "iq", "--env", "CartPole-v1", "-n", "8", "-f", "logs", "--eval-freq", "-1", "--seed", "0")
    assert (tmp_path / "logs" / "iq" / "CartPole-v1_1" / "CartPole-v1.zip").is_file()
