"""Regenerate the expert demonstrations shipped in ``expert_data/``.

Each expert is trained here with RL Zoo's own hyperparameters (the model hub RL Zoo normally downloads
pretrained agents from is unreachable from these machines), then rolled out with
``python -m sb3_iq.zoo record-expert`` into the native ``ExpertData`` format.

Usage::

    python scripts/make_expert_data.py CartPole-v1            # train (if needed) and record
    python scripts/make_expert_data.py Hopper-v5 --stage train
    python scripts/make_expert_data.py Hopper-v5 --stage record --checkpoint 300000
    python scripts/make_expert_data.py Ant-v5 --stage keep     # a checkpoint into expert_data/training/
    python scripts/make_expert_data.py --list

A finished run (its final model in ``logs/experts``) is not trained again. MuJoCo runs save a checkpoint every 50k
steps, so that demos can be recorded from the newest checkpoint when CPU time runs out (the manifest then says how
many steps the expert had). Off-policy experts train through ``python -m sb3_iq.zoo train --resumable-checkpoints``:
each checkpoint holds the replay buffer, counters and random generators too, and ``--stage train`` on a killed run
goes on from its newest complete checkpoint to the full budget, buffer and all (``--resume`` is for the plain model
zips kept in ``expert_data/training/``, which hold the networks only).
"""

from __future__ import annotations

import argparse
import itertools
import json
import subprocess
import sys
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
LOG_FOLDER = REPO / "logs" / "experts"
MANIFEST = REPO / "expert_data" / "manifest.json"


@dataclass(frozen=True)
class ExpertSpec:
    """How one expert is trained and recorded.

    :param algo: RL Zoo algorithm name.
    :param n_episodes: episodes recorded into the shipped file.
    :param seed: seed of both the training run and the recording.
    :param conf_file: RL Zoo hyperparameter file, relative to the repo (None: the Zoo's own file).
    :param n_timesteps: training budget (None: the Zoo's ``n_timesteps``).
    :param save_freq: checkpoint period in env steps (-1: none).
    :param env_id: the env, when the demo's name (its key in ``EXPERTS`` and its file stem) is not the env id.
    :param deterministic: record the expert's deterministic actions (False: sample its stochastic policy).
    :param run_name: a folder of its own under ``logs/experts`` for the training run (None: ``logs/experts`` itself),
        so that a second expert of the same algorithm and env is not mistaken for the first.
    """

    algo: str
    n_episodes: int
    seed: int = 0
    conf_file: str | None = None
    n_timesteps: int | None = None
    save_freq: int = -1
    env_id: str | None = None
    deterministic: bool = True
    run_name: str | None = None


MUJOCO = dict(algo="sac", n_episodes=25, conf_file="hyperparams/experts/sac.yml", save_freq=50_000)

EXPERTS: dict[str, ExpertSpec] = {
    # DQN, as the paper's offline experts (Appendix D.1.1). It parks the cart at x = -0.41, away from the states
    # every episode starts in, and offline imitation of it fails from the reset states on some seeds.
    "CartPole-v1": ExpertSpec(algo="dqn", n_episodes=100),
    # The PPO expert of RL Zoo's ppo.yml, recorded with its stochastic policy (the Boltzmann-like expert that the
    # max-entropy model of IQ-Learn assumes; PPO is trained as that policy). It keeps the cart at the track centre where every
    # episode starts; the DQN expert above parks it at x = -0.41, far from the reset states (docs/benchmarks.md).
    "CartPole-v1_ppo": ExpertSpec(algo="ppo", n_episodes=100, env_id="CartPole-v1", deterministic=False),
    # The same PPO expert recorded with its deterministic actions: a benchmark control for the stochastic recording.
    "CartPole-v1_ppo-deterministic": ExpertSpec(algo="ppo", n_episodes=100, env_id="CartPole-v1"),
    "Acrobot-v1": ExpertSpec(algo="dqn", n_episodes=100),
    "LunarLander-v3": ExpertSpec(algo="ppo", n_episodes=100),
    "MountainCar-v0": ExpertSpec(algo="dqn", n_episodes=50),
    "Pendulum-v1": ExpertSpec(algo="sac", n_episodes=50),
    "Hopper-v5": ExpertSpec(**MUJOCO),  # type: ignore[arg-type]
    "HalfCheetah-v5": ExpertSpec(**MUJOCO),  # type: ignore[arg-type]
    "Walker2d-v5": ExpertSpec(**MUJOCO),  # type: ignore[arg-type]
    "Ant-v5": ExpertSpec(**MUJOCO),  # type: ignore[arg-type]
    "Humanoid-v5": ExpertSpec(**MUJOCO),  # type: ignore[arg-type]
    # A second, independently trained expert per env (another algorithm or seed), recorded deterministically as
    # RL Zoo's enjoy and record-expert do by default. benchmarks/grid.py reports on these and tunes on the ones above.
    # (An A2C expert, rl_zoo3 a2c.yml seed 1, was tried first and rejected on its own return, 272.5 +- 19.9 of 500,
    # before any imitation run.)
    "CartPole-v1_ppo-s1": ExpertSpec(algo="ppo", n_episodes=100, seed=1, env_id="CartPole-v1", run_name="CartPole-v1_ppo-s1"),
    "Acrobot-v1_ppo": ExpertSpec(algo="ppo", n_episodes=100, seed=1, env_id="Acrobot-v1", run_name="Acrobot-v1_ppo"),
    "LunarLander-v3_ppo-s1": ExpertSpec(
        algo="ppo", n_episodes=100, seed=1, env_id="LunarLander-v3", run_name="LunarLander-v3_ppo-s1"
    ),
    "Pendulum-v1_td3": ExpertSpec(algo="td3", n_episodes=50, seed=1, env_id="Pendulum-v1", run_name="Pendulum-v1_td3"),
    "Hopper-v5_sac-s1": ExpertSpec(
        **{**MUJOCO, "seed": 1, "env_id": "Hopper-v5", "run_name": "Hopper-v5_sac-s1", "n_timesteps": 500_000}  # type: ignore[arg-type]
    ),
    "HalfCheetah-v5_sac-s1": ExpertSpec(
        **{**MUJOCO, "seed": 1, "env_id": "HalfCheetah-v5", "run_name": "HalfCheetah-v5_sac-s1", "n_timesteps": 300_000}  # type: ignore[arg-type]
    ),
    "Walker2d-v5_sac-s1": ExpertSpec(
        **{**MUJOCO, "seed": 1, "env_id": "Walker2d-v5", "run_name": "Walker2d-v5_sac-s1", "n_timesteps": 500_000}  # type: ignore[arg-type]
    ),
    "Ant-v5_sac-s1": ExpertSpec(
        **{**MUJOCO, "seed": 1, "env_id": "Ant-v5", "run_name": "Ant-v5_sac-s1"}  # type: ignore[arg-type]
    ),
    # Continuous-control envs that hyperparams/iq.yml does not list: the library defaults are checked on them.
    "InvertedDoublePendulum-v5": ExpertSpec(**{**MUJOCO, "save_freq": 25_000}),  # type: ignore[arg-type]
    # PPO (rl_zoo3 ppo.yml: 1M steps over 16 envs) rather than SAC (5e5 steps with 400 x 300 networks): a fraction of
    # the CPU time on this machine.
    "LunarLanderContinuous-v3": ExpertSpec(algo="ppo", n_episodes=50),
    "MountainCarContinuous-v0": ExpertSpec(algo="sac", n_episodes=50),
    "Reacher-v5": ExpertSpec(algo="sac", n_episodes=50, conf_file="hyperparams/experts/sac.yml"),
    "Pusher-v5": ExpertSpec(algo="sac", n_episodes=50, conf_file="hyperparams/experts/sac.yml", save_freq=50_000),
    # A continuous env with terminations (the pole falls) for choosing the SAC-style variant's defaults: the library
    # defaults are tuned on it, so it is not one of the envs they are checked on.
    "InvertedPendulum-v5": ExpertSpec(algo="sac", n_episodes=25, conf_file="hyperparams/experts/sac.yml"),
}


def log_folder(spec: ExpertSpec) -> Path:
    """RL Zoo's ``-f`` folder of this expert's training run."""
    return LOG_FOLDER / spec.run_name if spec.run_name else LOG_FOLDER


def run_folder(env_id: str, spec: ExpertSpec) -> Path:
    """The newest RL Zoo run of this expert (``<env_id>_<N>`` with the largest N; ``_1`` when there is none)."""
    folder = log_folder(spec) / spec.algo
    runs = sorted(folder.glob(f"{env_id}_*"), key=lambda path: int(path.name.rsplit("_", 1)[1]))
    return runs[-1] if runs else folder / f"{env_id}_1"


def train(name: str, spec: ExpertSpec, resume: Path | None = None, n_timesteps: int | None = None) -> None:
    """Train the expert with RL Zoo's ``train`` (``python -m sb3_iq.zoo train``) unless its final model exists.

    An unfinished run goes on from its newest resumable checkpoint (replay buffer, counters and random generators kept)
    to the spec's budget; ``-n`` is then the total, as a checkpoint counts its steps from the start of the run.

    :param resume: go on from this model zip (RL Zoo's ``-i``; the replay buffer is not kept, so the run starts
        with the Zoo's warm-up again): MuJoCo checkpoints are kept in ``expert_data/training/`` for that
    :param n_timesteps: steps of this run (default: the spec's, or the Zoo's ``n_timesteps``)
    """
    from rl_zoo3.utils import ALGOS
    from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm

    env_id = spec.env_id or name
    if (run_folder(env_id, spec) / f"{env_id}.zip").exists():
        print(f"{env_id}: trained expert found in {run_folder(env_id, spec)}")
        return
    go_on_from = None
    if run_folder(env_id, spec).exists() and resume is None:
        go_on_from = newest_checkpoint(env_id, spec)
        if go_on_from is None:
            raise SystemExit(
                f"{run_folder(env_id, spec)} holds an unfinished run without a resumable checkpoint: remove it, record "
                "from a checkpoint, or go on from a model zip with --resume"
            )
    cmd = [sys.executable, "-m", "sb3_iq.zoo", "train", "--algo", spec.algo, "--env", env_id, "-f", str(log_folder(spec))]
    if issubclass(ALGOS[spec.algo], OffPolicyAlgorithm):
        cmd.append("--resumable-checkpoints")
    if go_on_from is not None:
        # The checkpoint holds the buffer, counters and random generators: the run goes on to its budget
        print(f"{env_id}: going on from the checkpoint {shown_path(go_on_from)}", flush=True)
        cmd += ["-i", str(go_on_from)]
    if resume is not None:
        # RL Zoo's -i loads the networks but not the replay buffer, and SB3 then acts uniformly at random for
        # `learning_starts` steps to fill the empty buffer. For a trained policy that warm-up only fills the buffer
        # with a random policy's data; the first resumed try (Hopper, 10k random steps) had fallen from 1924 to
        # 494 after 50k steps. With learning_starts 0 the resumed policy collects its own data from the first step.
        cmd += ["-i", str(resume), "-params", "learning_starts:0"]
    if n_timesteps is not None:
        cmd += ["-n", str(n_timesteps)]
    cmd += ["--seed", str(spec.seed), "--num-threads", "1", "--eval-freq", "-1", "--save-freq", str(spec.save_freq)]
    if spec.conf_file is not None:
        cmd += ["--conf-file", str(REPO / spec.conf_file)]
    if spec.n_timesteps is not None and n_timesteps is None:
        cmd += ["-n", str(spec.n_timesteps)]
    print("+", " ".join(cmd), flush=True)
    subprocess.run(cmd, check=True, cwd=REPO)


def newest_checkpoint(env_id: str, spec: ExpertSpec) -> Path | None:
    """The newest complete resumable checkpoint of this expert's unfinished runs (newest run first), or None."""
    from sb3_iq.common.checkpoint import latest_checkpoint

    folder = log_folder(spec) / spec.algo
    runs = sorted(folder.glob(f"{env_id}_*"), key=lambda path: int(path.name.rsplit("_", 1)[1]), reverse=True)
    for run in runs:
        if (run / f"{env_id}.zip").exists():
            return None  # a finished run: what came before it is not to be gone on from
        found = latest_checkpoint(run)
        if found is not None:
            return found
    return None


def is_resumable_checkpoint(path: Path) -> bool:
    """Whether ``path`` is a checkpoint with its state file beside it (a run resumed from it counts on from it)."""
    from sb3_iq.common.checkpoint import checkpoint_files

    try:
        return checkpoint_files(path)["state"].is_file()
    except ValueError:  # not named <prefix>_<N>_steps.zip
        return False


def record(name: str, spec: ExpertSpec, checkpoint: int | None = None) -> None:
    """Roll the expert out into ``expert_data/<name>.npz`` with ``sb3_iq.zoo record-expert``."""
    env_id = spec.env_id or name
    cmd = [sys.executable, "-m", "sb3_iq.zoo", "record-expert", "--algo", spec.algo, "--env", env_id]
    cmd += [
        "-f",
        str(log_folder(spec)),
        "--exp-id",
        run_folder(env_id, spec).name.rsplit("_", 1)[1],
        "--n-episodes",
        str(spec.n_episodes),
        "--seed",
        str(spec.seed),
    ]
    cmd += ["--deterministic" if spec.deterministic else "--stochastic", "-o", str(REPO / "expert_data" / f"{name}.npz")]
    if checkpoint is not None:
        cmd += ["--load-checkpoint", str(checkpoint)]
    print("+", " ".join(cmd), flush=True)
    subprocess.run(cmd, check=True, cwd=REPO)
    update_manifest(name, spec, checkpoint)


def keep(name: str, spec: ExpertSpec, checkpoint: int | None = None) -> Path:
    """Copy a checkpoint of the newest run into ``expert_data/training/``, to go on from with ``--resume`` later.

    A resumed run counts its steps from 0, so the copy's ``num_timesteps`` is made the total over every run it went
    on from (:func:`resume_chain`), and its name says that total: a run resumed from the copy then counts on from it.

    :param checkpoint: the checkpoint's own step count in the newest run (default: its latest checkpoint)
    """
    from rl_zoo3 import ALGOS

    env_id = spec.env_id or name
    folder = run_folder(env_id, spec)
    if checkpoint is None:
        saved = sorted(int(path.stem.split("_")[2]) for path in folder.glob("rl_model_*_steps.zip"))
        if not saved:
            raise SystemExit(f"{folder} holds no checkpoint (rl_model_<steps>_steps.zip) to keep")
        checkpoint = saved[-1]
    model_path = folder / f"rl_model_{checkpoint}_steps.zip"
    if not model_path.exists():
        raise SystemExit(f"{model_path} does not exist")
    total = sum(trained_steps(model) for model in resume_chain(model_path, env_id))
    model = ALGOS[spec.algo].load(model_path, device="cpu")
    model.num_timesteps = total
    stem = name if name != env_id else f"{env_id}_{spec.algo}"
    out = REPO / "expert_data" / "training" / f"{stem}_{total}_steps.zip"
    out.parent.mkdir(parents=True, exist_ok=True)
    partial = out.with_name(f"{out.stem}.partial.zip")
    model.save(partial)
    partial.replace(out)  # never a half-written file under the final name
    print(f"{shown_path(model_path)} -> {shown_path(out)} ({total} steps in all)")
    return out


def trained_steps(model_path: Path) -> int:
    """``num_timesteps`` stored in an SB3 model zip (read from its JSON, without loading the model)."""
    with zipfile.ZipFile(model_path) as archive:
        return int(json.loads(archive.read("data"))["num_timesteps"])


def shown_path(path: Path) -> Path:
    """``path`` relative to the repository where it lies inside it, as commands here are run from its root."""
    return path.relative_to(REPO) if path.is_relative_to(REPO) else path


def resume_chain(model_path: Path, env_id: str) -> list[Path]:
    """The models that ``model_path`` was trained on from, oldest first, ending with ``model_path`` itself.

    A run started with ``--resume`` (RL Zoo's ``-i``) names the model it went on from in its ``args.yml``; that model
    may itself come from a resumed run. A run that went on from a resumable checkpoint counts its steps on from it, so
    it is the same run as the one it went on from: the checkpoint is not in the chain, the models before it are.
    """
    import yaml

    chain = [model_path]
    folder = model_path.parent
    while (args_file := folder / env_id / "args.yml").exists():
        trained_agent = dict(yaml.load(args_file.read_text(), Loader=yaml.UnsafeLoader)).get("trained_agent")
        if not trained_agent:
            break
        earlier = REPO / trained_agent
        if not is_resumable_checkpoint(earlier):
            chain.insert(0, earlier)
        folder = earlier.parent
    return chain


def update_manifest(name: str, spec: ExpertSpec, checkpoint: int | None) -> None:
    """Record how ``expert_data/<name>.npz`` was made in ``manifest.json`` and rewrite the README table."""
    from sb3_iq import ExpertData

    env_id = spec.env_id or name
    path = REPO / "expert_data" / f"{name}.npz"
    data = ExpertData.load(path)
    folder = run_folder(env_id, spec)
    model_path = folder / (f"rl_model_{checkpoint}_steps.zip" if checkpoint is not None else f"{env_id}.zip")
    returns = np.asarray(data.episode_returns)
    manifest = json.loads(MANIFEST.read_text()) if MANIFEST.exists() else {}
    command = f"python scripts/make_expert_data.py {name}"
    if checkpoint is not None:
        # Trained with the full budget and recorded from an earlier checkpoint (CPU time ran out)
        command = f"{command} --stage record --checkpoint {checkpoint}"
    chain = resume_chain(model_path, env_id)
    # A resumed run (RL Zoo's -i) counts its steps from 0: add those of every model it went on from.
    steps = sum(trained_steps(model) for model in chain)
    train_command = f"python scripts/make_expert_data.py {name} --stage train"
    resumes = [
        f"{train_command} --resume {shown_path(earlier)} -n {trained_steps(later)}"
        for earlier, later in itertools.pairwise(chain)
    ]
    command = " && ".join([*resumes, command])
    manifest[name] = dict(
        env=env_id,
        algo=spec.algo,
        actions="deterministic" if spec.deterministic else "stochastic",
        training_steps=steps,
        seed=spec.seed,
        hyperparameters=spec.conf_file or f"rl_zoo3 {spec.algo}.yml",
        mean_return=round(float(returns.mean()), 2),
        std_return=round(float(returns.std()), 2),
        trajectories=data.n_trajectories,
        transitions=len(data),
        truncated_episodes=int(np.asarray(data.truncated).sum()),
        file_bytes=path.stat().st_size,
        command=command,
    )
    MANIFEST.write_text(json.dumps(dict(sorted(manifest.items())), indent=2) + "\n")
    write_readme(manifest)


def write_readme(manifest: dict) -> None:
    lines = [
        "# Shipped expert demonstrations",
        "",
        "Native `ExpertData` files (`.npz`, schema in [`docs/data_format.md`](../docs/data_format.md)), recorded with",
        "`python -m sb3_iq.zoo record-expert` from experts trained on these machines with RL Zoo's",
        "hyperparameters (the model hub RL Zoo downloads pretrained agents from is unreachable here). Returns are the",
        "undiscounted returns of the recorded episodes. This table is written by `scripts/make_expert_data.py` from",
        "`manifest.json`; each row's command regenerates its file (training the expert first when it is not in",
        "`logs/experts`; a `--checkpoint` row records from that checkpoint of the full-budget run).",
        "",
        "| file | env | expert, actions | training steps | seed | return (mean +- std) | trajectories | transitions"
        " | time-limit ends | size | command |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, m in sorted(manifest.items()):
        lines.append(
            # entries written before a demo could be named apart from its env: recorded deterministically
            f"| {name}.npz | {m.get('env', name)} | {m['algo'].upper()} ({m['hyperparameters']}), "
            f"{m.get('actions', 'deterministic')} "
            f"| {m['training_steps']:,} | {m['seed']} "
            f"| {m['mean_return']:.1f} +- {m['std_return']:.1f} | {m['trajectories']} | {m['transitions']:,} "
            f"| {m['truncated_episodes']} | {m['file_bytes'] / 1e6:.2f} MB | `{m['command']}` |"
        )
    (REPO / "expert_data" / "README.md").write_text("\n".join(lines) + "\n" + NOTES)


NOTES = """
Notes:
- CartPole has two experts. `CartPole-v1.npz` is DQN, as the paper's offline experts were (Appendix D.1.1); it
  parks the cart at x = -0.41 +- 0.13, away from the reset states (|x| < 0.05), and offline imitation of it fails
  from the reset states on some seeds. `CartPole-v1_ppo.npz` is RL Zoo's PPO expert sampled from its stochastic
  policy; it keeps the cart at x = 0.03 +- 0.02, where every episode starts. `hyperparams/iq.yml` uses the PPO file;
  `docs/benchmarks.md` compares the two.
- MuJoCo experts are SAC with RL Zoo's `-v4` settings copied to the `-v5` ids (`hyperparams/experts/sac.yml`); where
  the training steps are below RL Zoo's 1M, CPU time ran out (SAC ran at 40-120 steps/s on the two shared cores) and
  the demos come from the newest checkpoint. The Hopper expert (1924 +- 732, 19 of 25 episodes end by falling) is far
  below the paper's 3533; HalfCheetah (5912 at 150k steps) is above its 5098; Walker2d (4102 +- 623 at 400k steps,
  9 of 25 episodes end by falling) is below its 5275.
- Those checkpoints are kept in `training/` (3-4 MB each) so that training can go on later instead of starting over
  (`CKPT=expert_data/training/Hopper-v5_sac_200000_steps.zip`):
  `python scripts/make_expert_data.py Hopper-v5 --stage train --resume $CKPT -n 800000`, then
  `python scripts/make_expert_data.py Hopper-v5 --stage record` (RL Zoo's `-i` keeps the networks, not the buffer).
  A first try (50k more steps from the Hopper checkpoint) recorded 494 +- 9: the resumed run restarted with RL Zoo's
  10k random warm-up steps into an empty buffer and had not recovered by then, so that file was not shipped. A
  resume now passes `-params learning_starts:0`, so that the trained policy collects the new buffer's data itself.
- Ant-v5 (seed 0) is SAC after RL Zoo's 1M steps, trained over several resumed runs: 400k, then to 750k (3103 +-
  1057 over 10 deterministic episodes, still falling in most: recorded there, 18 of 25 episodes fell and the file
  averaged 1619 +- 1307, so it was not shipped), then to 1M (`--resume expert_data/training/Ant-v5_sac_750000_steps.zip
  -n 250000`). Along the last run, 5 deterministic episodes each: 800k 974 +- 1267, 850k 2498 +- 1841, 900k 4244 +-
  1390, 950k 3347 +- 1816; at 1M, 4857 +- 934 over 10 (8 full-length). `Ant-v5.npz` is recorded from the 1M model:
  4879 +- 1186 over 25 episodes, 21 of them full-length (the paper's expert: 4700). The 750k and 1M checkpoints are
  kept in `training/`. Humanoid-v5 has no demos yet: `hyperparams/iq.yml` already has its entry, and a run on it stops
  with a `FileNotFoundError` that names the missing file. The second Ant-v5 expert (`Ant-v5_sac-s1`, seed 1) is
  part-way through RL Zoo's 1M steps: 1804 +- 714 over 5 at 400k, and 1557 +- 836 at 550k, where every one of the 5
  episodes fell (82-748 steps). The 550k checkpoint is kept (`training/Ant-v5_sac-s1_550000_steps.zip`), to go on with
  `python scripts/make_expert_data.py Ant-v5_sac-s1 --stage train --resume
  expert_data/training/Ant-v5_sac-s1_550000_steps.zip -n 450000`. The returns are SB3's
  `evaluate_policy` with deterministic actions: `python -c "import gymnasium as gym; from stable_baselines3 import SAC;
  from stable_baselines3.common.evaluation import evaluate_policy; env = gym.make('Ant-v5'); env.reset(seed=123);
  print(evaluate_policy(SAC.load('expert_data/training/Ant-v5_sac_1000000_steps.zip', device='cpu'), env,
  n_eval_episodes=10))"` (the seed 1 file with `n_eval_episodes=5`).
- Second experts, trained independently of the first (another algorithm or seed) and recorded deterministically as
  `record-expert` does by default: `CartPole-v1_ppo-s1`, `Acrobot-v1_ppo`, `LunarLander-v3_ppo-s1`, `Pendulum-v1_td3`,
  `Hopper-v5_sac-s1` and `HalfCheetah-v5_sac-s1`. `docs/benchmarks.md` reports on them, and the settings of
  `hyperparams/iq.yml` were chosen on the first experts' files; HalfCheetah the other way round: its report rows
  were made on the first expert's file before the second was trained, so the second is the one to tune on.
  An A2C CartPole expert (rl_zoo3 a2c.yml, seed 1) was tried first and set aside for its own
  return, 272.5 +- 19.9 of 500, before any imitation run on it. `Hopper-v5_sac-s1` is recorded from its 200k-step
  checkpoint (3361 over 10 deterministic evaluation episodes there; its run was stopped then to free the CPU), kept in
  `training/Hopper-v5_sac-s1_200000_steps.zip`. `HalfCheetah-v5_sac-s1` (SAC, seed 1, 300k steps in one run of
  about 95 minutes here) scored, over 5 deterministic episodes: 3076 at 50k steps, 5638 at 100k, 6285 at 150k, 7315
  at 200k, 7561 at 250k; its file, recorded from the 300k model, averages 8218 +- 92. The spec of a second Walker2d
  expert is in the script, but it was not trained: the CPU went to the benchmarks.
- `InvertedDoublePendulum-v5`, `MountainCarContinuous-v0`, `Reacher-v5`, `LunarLanderContinuous-v3` and `Pusher-v5`
  are envs that `hyperparams/iq.yml` does not list, for checking the library's defaults where no setting was chosen.
  Reacher's episodes are 50 steps long, so one demo is 50 transitions; Pusher's are 100. The LunarLanderContinuous
  expert is PPO (1M steps over 16 envs in about 8 minutes here) rather than SAC (5e5 steps with 400 x 300 networks,
  hours on this CPU); its deterministic episodes land in 356 steps on average.
- `InvertedPendulum-v5` (SAC, 20k steps, 1000 on every recorded episode) is where the continuous variant's library
  defaults are chosen: an env whose episodes end when the pole falls. Being tuned on, it is not one of the envs the
  defaults are checked on.
"""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("names", nargs="*", help="demos to regenerate, by file stem (default: all)")
    parser.add_argument(
        "--stage",
        choices=["train", "record", "all", "keep"],
        default="all",
        help="keep: copy the newest run's latest (or --checkpoint) checkpoint into expert_data/training/ to resume from",
    )
    parser.add_argument("--checkpoint", type=int, default=None, help="record from (or keep) the checkpoint of this many steps")
    parser.add_argument("--list", action="store_true", help="list the experts and exit")
    parser.add_argument("--resume", type=Path, default=None, help="train on from this model zip (RL Zoo's -i)")
    parser.add_argument("-n", "--n-timesteps", type=int, default=None, help="training steps of this run")
    args = parser.parse_args()
    if args.list:
        for name, spec in EXPERTS.items():
            print(f"{name:16s} {spec}")
        return
    for name in args.names or list(EXPERTS):
        if name not in EXPERTS:
            raise SystemExit(f"unknown demo {name!r}; known: {', '.join(EXPERTS)}")
        spec = EXPERTS[name]
        if args.stage == "keep":
            keep(name, spec, args.checkpoint)
            continue
        if args.stage in ("train", "all"):
            train(name, spec, args.resume, args.n_timesteps)
        if args.stage in ("record", "all"):
            record(name, spec, args.checkpoint)


if __name__ == "__main__":
    main()
