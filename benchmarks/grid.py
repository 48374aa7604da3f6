"""The benchmark grid: env x method x demos x subsampling x expert file x seed, scored as users meet it.

Every run trains one method on one cell's demos and stores one JSON line in ``benchmarks/results/grid.jsonl``: the
final policy's return (deterministic, 50 episodes), an evaluation curve (10 episodes every 2k gradient steps offline;
online every 2k env steps in runs of up to 50k steps, every 10k in longer runs), the best point of that curve
(best-of-training, to set beside the paper's figures), their normalised scores ``(return - random) / (expert -
random)`` (expert: the demo file's mean return; random: the uniform random policy's), timings, machine, versions
and the source of ``sb3_iq`` (its folder and git commit: a run from a second checkout may import another one's).
Finished runs are skipped, so an interrupted ``run`` resumes where it stopped. A run that raises writes no row; its
traceback is printed when it fails, the other runs go on, and ``run`` then exits non-zero naming every failed run.

Cells come in two splits. **Tune** cells use the demo files that settings were chosen on (the files shipped first);
**report** cells use demos of a second, independently trained expert that no setting was chosen on. Cells of envs
that ``hyperparams/iq.yml`` does not list are run with the library defaults.

Usage::

    python benchmarks/grid.py list                                  # the suites, their cells and methods
    python benchmarks/grid.py run offline-tune --jobs 2             # all seeds and methods of a suite
    python benchmarks/grid.py run offline-tune --methods iq --seeds 0 1 2 --variant target --set use_target_network=True
    python benchmarks/grid.py run online-report --quick --results /tmp/grid.jsonl   # tiny budgets (the test's mode)
    python benchmarks/grid.py report                                # tables into docs/benchmarks.md, plots into docs/images/

``--set KEY=VALUE`` overrides an IQ-Learn argument and ``--variant NAME`` labels such runs in the tables.

``--checkpoints DIR`` makes the long IQ-Learn and SQIL runs resumable within a run: each checkpoints itself every
``--checkpoint-every`` steps into a folder of its own under ``DIR`` (with its evaluation curve and training time so
far), and the same command after a kill goes on from the newest checkpoint instead of starting over; the folder is
removed once the run's row is written (with ``--keep-checkpoints``, only its replay buffers and resume state are, and
the model of every checkpoint and the final model stay: policies from random to trained, for
``benchmarks/irl.py correlation --policies``). A resumed online run goes on from the checkpoint's networks, optimisers, replay
buffer and random generators in a new episode (the env's state is not saved), so it is not step for step the run that
was not stopped; its row lists the steps it resumed at (``resumed_at``).
"""

from __future__ import annotations

import argparse
import ast
import contextlib
import dataclasses
import fcntl
import hashlib
import inspect
import json
import os
import re
import shutil
import sys
import time
import traceback
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

import numpy as np
import torch as th
import yaml
from baselines import BC, imitation_available, random_return, train_gail
from provenance import provenance
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.utils import LinearSchedule
from tqdm.auto import tqdm

from sb3_iq import SQIL, ExpertData, IQLearn, expert_data_path
from sb3_iq.common.checkpoint import learn_with_checkpoints
from sb3_iq.common.selection import DemoLikelihoodCallback
from sb3_iq.iq.soft_q import IQLearnSoftQ
from sb3_iq.paths import hyperparams_path

RESULTS = Path(__file__).resolve().parent / "results" / "grid.jsonl"
RANDOM_RETURNS = Path(__file__).resolve().parent / "results" / "random_returns.json"
REPO = Path(__file__).resolve().parents[1]

#: IQ-Learn keys that SQIL does not take (read off the two signatures, so that a new IQ-Learn option cannot reach SQIL
#: through a YAML entry or ``--set``), and RL Zoo / demo keys of hyperparams/iq.yml that no algorithm takes here. SQIL
#: takes a ``terminal_value`` of its own, but the YAML's is IQ-Learn's: SQIL's comes from ``sqil_terminal_value``.
IQ_ONLY = (
    "online",
    "terminal_value",
    *sorted(set(inspect.signature(IQLearnSoftQ.__init__).parameters) - set(inspect.signature(SQIL.__init__).parameters)),
)
#: Settings of the SQIL baseline alone (``--set sqil_terminal_value=learned``: SQIL with an absorbing state).
SQIL_ONLY = ("sqil_terminal_value",)
#: Settings of the BC baseline alone (``--set bc_weight_decay=X``), kept apart from IQ-Learn's ``weight_decay`` so that
#: the plain baseline does not pick up the YAML's value for IQ-Learn.
BC_ONLY = ("bc_weight_decay",)
NOT_ALGORITHM = ("n_timesteps", "policy", "normalize", "n_envs", "env_wrapper", "frame_stack", "callback")
DEMO_KEYS = ("expert_data", "n_expert_trajectories", "expert_subsample", "expert_subsample_jitter")
FINAL_EPISODES, CURVE_EPISODES = 50, 10
#: With --holdout, this share of a run's demo transitions is kept out of training to choose a checkpoint on.
HOLDOUT_FRACTION = 0.2
#: With --checkpoints, steps between a run's checkpoints (env steps online, gradient steps offline).
CHECKPOINT_EVERY = 25_000


@dataclasses.dataclass(frozen=True)
class Cell:
    """What a run trains on, apart from the method and the seed.

    :param env_id: the env
    :param demos: the shipped demo file (its stem in ``expert_data/``)
    :param n_demos: how many whole trajectories, chosen by the run's seed
    :param subsample: keep every k-th transition (the paper's plain stride), 1 for whole demos
    :param online: interact with the env, or learn from the demos alone
    :param budget: gradient steps offline, env steps online
    :param split: ``"tune"`` (settings were chosen on these demos) or ``"report"`` (an independent expert's)
    :param config: ``"yaml"`` (the env's entry of ``hyperparams/iq.yml``, less its demo keys) or ``"defaults"``
    :param jitter: one random transition per window of ``subsample`` instead of the first
    :param state_only: the demos' actions are dropped (state-only imitation, Eq. 16; online only)
    """

    env_id: str
    demos: str
    n_demos: int
    subsample: int
    online: bool
    budget: int
    split: str
    config: str = "yaml"
    jitter: bool = False
    state_only: bool = False

    @property
    def eval_every(self) -> int:
        if not self.online:
            return 2000
        return 2000 if self.budget <= 50_000 else 10_000


def _offline(env_id: str, tune: str, report: str, subsample: int, budget: int) -> list[Cell]:
    return [
        Cell(env_id, demos, n, subsample, False, budget, split)
        for split, demos in (("tune", tune), ("report", report))
        for n in (1, 3, 10)
    ]


OFFLINE = [
    *_offline("CartPole-v1", "CartPole-v1_ppo", "CartPole-v1_ppo-s1", 20, 20_000),
    *_offline("Acrobot-v1", "Acrobot-v1", "Acrobot-v1_ppo", 5, 50_000),
    *_offline("LunarLander-v3", "LunarLander-v3", "LunarLander-v3_ppo-s1", 5, 100_000),
]
PENDULUM = [
    Cell("Pendulum-v1", "Pendulum-v1", 3, 1, True, 20_000, "tune"),
    Cell("Pendulum-v1", "Pendulum-v1_td3", 3, 1, True, 20_000, "report"),
]
#: Hopper's report expert is a second one (the shipped first is weak, 1924); HalfCheetah, Walker2d and Ant report on
#: their first expert, on which no setting was chosen (Ant's paper settings, ent_coef 1e-3 and the "mixture" value
#: term, as its hyperparams/iq.yml entry).
MUJOCO = [
    Cell("Hopper-v5", "Hopper-v5_sac-s1", 1, 1, True, 300_000, "report"),
    Cell("HalfCheetah-v5", "HalfCheetah-v5", 1, 1, True, 300_000, "report"),
    Cell("Walker2d-v5", "Walker2d-v5", 1, 1, True, 300_000, "report"),
    Cell("Ant-v5", "Ant-v5", 1, 1, True, 300_000, "report"),
]
#: Hopper's first expert, on whose demos the MuJoCo entries of hyperparams/iq.yml were chosen: options that might change
#: those entries (an averaged acting policy, ...) are tried here before any report cell. HalfCheetah's second expert
#: came after its report rows on the first, so it is the one its settings may be tried on.
MUJOCO_TUNE = [
    Cell("Hopper-v5", "Hopper-v5", 1, 1, True, 300_000, "tune"),
    Cell("HalfCheetah-v5", "HalfCheetah-v5_sac-s1", 1, 1, True, 300_000, "tune"),
]
#: Table 8 of the paper: imitation from the expert's states alone (online, whole demos; library defaults but on Hopper)
STATE_ONLY = (
    [
        Cell("CartPole-v1", "CartPole-v1_ppo-s1", n, 1, True, 50_000, "report", config="defaults", state_only=True)
        for n in (1, 10)
    ]
    + [
        Cell("LunarLander-v3", "LunarLander-v3_ppo-s1", n, 1, True, 300_000, "report", config="defaults", state_only=True)
        for n in (1, 10)
    ]
    + [
        # Hopper with its hyperparams/iq.yml entry (the library defaults are not meant for MuJoCo), the report expert
        Cell("Hopper-v5", "Hopper-v5_sac-s1", n, 1, True, 300_000, "report", state_only=True)
        for n in (1, 10)
    ]
)
#: Table 8's settings on the tuning experts' demos, where the state-only default is chosen (``inverse_dynamics`` against
#: ``sample``) by a rule fixed before any of these runs: ``irl_report.state_only_rule``.
STATE_ONLY_TUNE = [
    Cell("CartPole-v1", "CartPole-v1_ppo", 1, 1, True, 50_000, "tune", config="defaults", state_only=True),
    Cell("LunarLander-v3", "LunarLander-v3", 10, 1, True, 300_000, "tune", config="defaults", state_only=True),
]
UNLISTED = [
    Cell(env, env, n, 1, True, budget, "report", config="defaults")
    for env, budget in (
        ("InvertedDoublePendulum-v5", 50_000),
        ("MountainCarContinuous-v0", 50_000),
        ("Reacher-v5", 50_000),
        # episodes of up to 1000 steps (the expert lands in about 350): twice the others' budget, set before any run
        ("LunarLanderContinuous-v3", 100_000),
        # 100-step episodes, a fixed goal; added later, its cells, seeds and budget set before its expert was trained
        ("Pusher-v5", 50_000),
    )
    for n in (1, 3)
]
#: Online soft-Q with the library defaults on an env whose episodes end on failure: CartPole-v1 online is not an entry of
#: hyperparams/iq.yml (its entry is offline), so these runs show what a user of a discrete env meets. Two tuning
#: experts: the PPO one balances at the track centre, where episodes start, the DQN one (like the report expert) away
#: from it.
ONLINE_DISCRETE = [
    Cell("CartPole-v1", demos, 1, 1, True, 50_000, split, config="defaults")
    for split, demos in (("tune", "CartPole-v1_ppo"), ("tune", "CartPole-v1"), ("report", "CartPole-v1_ppo-s1"))
] + [
    # the online soft-Q entry of hyperparams/iq.yml, whose episodes end at the goal (one expert: a tuning cell)
    Cell("MountainCar-v0", "MountainCar-v0", 1, 1, True, 100_000, "tune"),
    # the state-only LunarLander cell of Table 8 with the demos' actions kept: what the online defaults do on this env
    # when the expert term has the expert's actions
    Cell("LunarLander-v3", "LunarLander-v3_ppo-s1", 10, 1, True, 300_000, "report", config="defaults"),
]
#: The SAC-style variant's library defaults are chosen here: a continuous env whose episodes end when the pole falls, not
#: an entry of hyperparams/iq.yml, and for that reason not one of the envs the defaults are checked on (UNLISTED).
ONLINE_CONTINUOUS_TUNE = [
    Cell("InvertedPendulum-v5", "InvertedPendulum-v5", 1, 1, True, 30_000, "tune", config="defaults"),
]

#: suite -> (cells, methods, seeds of a cell)
SUITES: dict[str, tuple[list[Cell], tuple[str, ...]]] = {
    "offline-tune": ([c for c in OFFLINE if c.split == "tune"], ("iq", "bc")),
    "offline-report": ([c for c in OFFLINE if c.split == "report"], ("iq", "bc")),
    "online-tune": ([c for c in PENDULUM if c.split == "tune"], ("iq", "sqil", "bc", "gail")),
    "online-report": ([c for c in PENDULUM if c.split == "report"], ("iq", "sqil", "bc", "gail")),
    "mujoco-report": (MUJOCO, ("iq", "sqil", "bc")),
    "mujoco-tune": (MUJOCO_TUNE, ("iq", "bc")),
    "unlisted-report": (UNLISTED, ("iq", "bc", "sqil")),
    "state-only": (STATE_ONLY, ("iq",)),
    "state-only-tune": (STATE_ONLY_TUNE, ("iq",)),
    "online-discrete-tune": ([c for c in ONLINE_DISCRETE if c.split == "tune"], ("iq", "bc", "sqil")),
    "online-discrete-report": ([c for c in ONLINE_DISCRETE if c.split == "report"], ("iq", "bc", "sqil")),
    "online-continuous-tune": (ONLINE_CONTINUOUS_TUNE, ("iq", "bc", "sqil")),
}

#: The paper's figures for a cell (IQ chi^2, BC), by (env, demos, online): Fig. 2 offline (read off the plot),
#: Table 3 online.
PAPER: dict[tuple[str, int, bool], tuple[float | None, float | None]] = {
    ("CartPole-v1", 1, False): (459, 173), ("CartPole-v1", 3, False): (485, 302), ("CartPole-v1", 10, False): (500, 450),
    ("Acrobot-v1", 1, False): (-82, -160), ("Acrobot-v1", 3, False): (-75, -90), ("Acrobot-v1", 10, False): (-75, -75),
    ("LunarLander-v3", 1, False): (127, -50), ("LunarLander-v3", 3, False): (239, 69),
    ("LunarLander-v3", 10, False): (285, 252),
    ("Hopper-v5", 1, True): (3546, None), ("HalfCheetah-v5", 1, True): (5077, None), ("Walker2d-v5", 1, True): (5134, None),
    ("Ant-v5", 1, True): (4363, None),
}  # fmt: skip

#: Table 8 (Appendix D.4): online imitation from the demos' states alone, by (env, demos); IQ-Learn only.
PAPER_STATE_ONLY: dict[tuple[str, int], float] = {
    ("CartPole-v1", 1): 452, ("CartPole-v1", 10): 485, ("LunarLander-v3", 1): 20, ("LunarLander-v3", 10): 220,
    ("Hopper-v5", 1): 2507, ("Hopper-v5", 10): 3465,
}  # fmt: skip
#: Table 8's standard deviations where it gives them (none for Hopper)
PAPER_STATE_ONLY_STD: dict[tuple[str, int], float] = {
    ("CartPole-v1", 1): 50, ("CartPole-v1", 10): 25, ("LunarLander-v3", 1): 102, ("LunarLander-v3", 10): 69,
}  # fmt: skip


def seeds_of(cell: Cell) -> list[int]:
    """>= 10 seeds offline (5 for 10 demos), 5 for Pendulum, 3 for the long online cells."""
    if not cell.online:
        return list(range(5 if cell.n_demos >= 10 else 10))
    return list(range(5 if cell.budget <= 50_000 else 3))


# ------------------------------------------------------------------ settings of a run


def yaml_settings(env_id: str) -> dict[str, Any]:
    """The env's entry of ``hyperparams/iq.yml`` as IQLearn arguments, less the demo and RL Zoo keys."""
    entries = yaml.safe_load(hyperparams_path("iq").read_text())
    if env_id not in entries:
        raise KeyError(f"hyperparams/iq.yml has no entry for {env_id}: give the cell config='defaults'")
    entry = {key: value for key, value in entries[env_id].items() if key not in NOT_ALGORITHM + DEMO_KEYS}
    if isinstance(entry.get("policy_kwargs"), str):
        entry["policy_kwargs"] = eval(entry["policy_kwargs"], {"nn": th.nn, "dict": dict})  # as RL Zoo reads it
    return entry


def settings_of(cell: Cell, overrides: dict[str, Any]) -> dict[str, Any]:
    base = yaml_settings(cell.env_id) if cell.config == "yaml" else {}
    return {**base, **overrides}


def budget_of(cell: Cell, quick: bool) -> int:
    return (300 if cell.online else 200) if quick else cell.budget


def load_demos(cell: Cell, seed: int) -> ExpertData:
    """The cell's demos as a run with this seed sees them: its trajectories, subsampled (and jittered) by seed, and
    without their actions in a state-only cell."""
    demos = ExpertData.load(
        expert_data_path(cell.demos),
        n_trajectories=cell.n_demos,
        subsample=cell.subsample,
        subsample_jitter=cell.jitter,
        seed=seed,
    )
    return demos.without_actions() if cell.state_only else demos


def expert_return(cell: Cell) -> float:
    data = ExpertData.load(expert_data_path(cell.demos))
    assert data.episode_returns is not None
    return float(np.mean(data.episode_returns))


def random_returns(env_id: str) -> float:
    """The uniform random policy's mean return over 50 episodes, measured once per env and kept in a file."""
    with _locked(RANDOM_RETURNS.with_suffix(".lock")):
        known = json.loads(RANDOM_RETURNS.read_text()) if RANDOM_RETURNS.exists() else {}
        if env_id not in known:
            known[env_id] = random_return(env_id, 50, seed=20_000)
            tmp = RANDOM_RETURNS.with_suffix(".tmp")
            tmp.write_text(json.dumps(dict(sorted(known.items())), indent=2) + "\n")
            os.replace(tmp, RANDOM_RETURNS)
        return float(known[env_id])


@contextlib.contextmanager
def _locked(path: Path) -> Iterator[None]:
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)


# ------------------------------------------------------------------ one run


class Curve:
    """Evaluations of the acting policy during training: ``points`` of ``(step, mean return)``.

    Every point starts its episodes from the same states: the env is seeded afresh before each evaluation. Drawing new
    initial states for each point lets the curve move with the draw as well as with the policy, where the return depends
    on where an episode starts (on Pendulum, from hanging down costs several hundred more than from upright), and makes
    the best point partly the luckiest draw.
    """

    #: rows from before the evaluation states were fixed lack this key (their points drew new initial states)
    STATES = "fixed"

    def __init__(self, env_id: str, seed: int, episodes: int) -> None:
        self.env_seed = 10_000 + seed
        self.env = make_vec_env(env_id, n_envs=min(episodes, 10), seed=self.env_seed)
        self.episodes = episodes
        self.points: list[tuple[int, float]] = []

    def __call__(self, model: Any, step: int) -> None:
        self.env.seed(self.env_seed)  # taken up by the reset evaluate_policy starts with
        mean, _ = evaluate_policy(model, self.env, n_eval_episodes=self.episodes, deterministic=True)
        self.points.append((int(step), float(mean)))


class CurveCallback(BaseCallback):
    """SB3 callback evaluating ``curve`` every ``every`` steps (gradient steps offline, env steps online)."""

    def __init__(self, curve: Curve, every: int) -> None:
        super().__init__()
        self.curve, self.every = curve, every

    def _on_step(self) -> bool:
        if self.num_timesteps % self.every == 0:
            self.curve(self.model, self.num_timesteps)
        return True


@dataclasses.dataclass
class Checkpointing:
    """A run that checkpoints itself into ``folder`` every ``every`` steps and goes on from there when run again."""

    folder: Path
    every: int
    #: the steps the run went on from, one per resume
    resumed_at: list[int] = dataclasses.field(default_factory=list)
    #: training seconds of the run's earlier, interrupted processes
    seconds_before: float = 0.0
    #: keep every checkpoint's model zip and the final model in ``folder`` (a spread of policies for the reward reports)
    keep_models: bool = False


def run_folder(root: Path, cell: Cell, method: str, variant: str, seed: int, quick: bool) -> Path:
    """The folder of one run's checkpoints under ``root``: a readable name and a digest of the run's key."""
    key = run_key({**dataclasses.asdict(cell), "method": method, "variant": variant, "seed": seed, "quick": quick})
    digest = hashlib.sha1(json.dumps(key, default=str).encode()).hexdigest()[:12]
    name = re.sub(r"[^\w.=+-]", "_", f"{cell.demos}_{cell.n_demos}_{method}_{variant}_seed{seed}")
    return root / f"{name}_{digest}"


def finish_run_folder(folder: Path, keep_models: bool) -> None:
    """Remove a finished run's checkpoints; with ``keep_models``, keep the model zips (a spread of policies from the
    run's start to its end, for ``benchmarks/irl.py correlation``) and remove only the replay buffers and resume state."""
    if not keep_models:
        shutil.rmtree(folder, ignore_errors=True)
        return
    for path in folder.glob("*.pkl"):
        path.unlink()


def resumed_env_seed(seed: int, resumes: int) -> int:
    """The seed of the env a run goes on in after its ``resumes``-th resume (apart from its training and evaluation envs)."""
    return 30_000 + seed + 1_000 * (resumes - 1)


def learn_resumably(
    make_model: Callable[[], IQLearn],
    algo: type[IQLearn],
    cell: Cell,
    seed: int,
    budget: int,
    curve: Curve,
    callbacks: list[BaseCallback],
    checkpointing: Checkpointing,
) -> IQLearn:
    """Train to ``budget`` with checkpoints, going on from the newest one in ``checkpointing.folder`` if there is one."""
    start = time.perf_counter()

    def extra_state() -> dict[str, Any]:
        elapsed = checkpointing.seconds_before + time.perf_counter() - start
        return dict(curve=list(curve.points), resumed_at=list(checkpointing.resumed_at), seconds=elapsed)

    def on_resume(model: Any) -> None:
        nonlocal start
        extra = model.checkpoint_extra_state
        curve.points = [(int(step), float(value)) for step, value in extra["curve"]]
        checkpointing.resumed_at = [*extra["resumed_at"], model.num_timesteps]
        checkpointing.seconds_before = float(extra["seconds"])
        start = time.perf_counter()
        if env is not None:
            # a run resumed twice must not replay its first resume's episodes
            env.seed(resumed_env_seed(seed, len(checkpointing.resumed_at)))

    # The env's state is not saved (MuJoCo and Box2D envs do not pickle theirs): online, go on in a new episode.
    env = make_vec_env(cell.env_id, n_envs=1, seed=resumed_env_seed(seed, 1)) if cell.online else None
    model = learn_with_checkpoints(
        make_model,
        budget,
        checkpointing.folder,
        checkpointing.every,
        callback=callbacks,
        keep=1,
        env=env,
        algo_class=algo,
        extra_state=extra_state,
        on_resume=on_resume,
        keep_models=checkpointing.keep_models,
    )
    assert isinstance(model, IQLearn)
    return model


def algorithm_kwargs(method: str, settings: dict[str, Any], online: bool) -> dict[str, Any]:
    """The arguments of IQ-Learn (``method="iq"``) or SQIL from a cell's settings: each without the other's keys and
    the BC baseline's."""
    kwargs = {key: value for key, value in settings.items() if key not in BC_ONLY + SQIL_ONLY}
    if method == "iq":
        return {**kwargs, "online": online}
    kwargs = {key: value for key, value in kwargs.items() if key not in IQ_ONLY}
    if "sqil_terminal_value" in settings:
        kwargs["terminal_value"] = settings["sqil_terminal_value"]
    return kwargs


def final_score(cell: Cell, model: Any, seed: int, episodes: int = FINAL_EPISODES) -> tuple[float, float]:
    """Mean and standard deviation of the final policy's return, on the episodes every method's run of a seed meets."""
    final_env = make_vec_env(cell.env_id, n_envs=10, seed=20_000 + seed)
    mean, std = evaluate_policy(model, final_env, n_eval_episodes=episodes, deterministic=True)
    return float(mean), float(std)


def make_model(cell: Cell, method: str, settings: dict[str, Any], seed: int, demos: ExpertData) -> IQLearn:
    """The IQ-Learn (``method="iq"``) or SQIL model of a run, untrained."""
    algo = IQLearn if method == "iq" else SQIL
    return algo("MlpPolicy", cell.env_id, expert_data=demos, seed=seed, **algorithm_kwargs(method, settings, cell.online))


def train(
    cell: Cell,
    method: str,
    settings: dict[str, Any],
    seed: int,
    budget: int,
    curve: Curve,
    every: int,
    selection: DemoLikelihoodCallback | None = None,
    checkpointing: Checkpointing | None = None,
) -> Any:
    """Train ``method`` on the cell's demos; return something with SB3's ``predict``."""
    demos = load_demos(cell, seed)
    if selection is not None:
        demos = demos.split(HOLDOUT_FRACTION, seed=seed)[0]
    if method in ("iq", "sqil"):
        algo = IQLearn if method == "iq" else SQIL
        callbacks: list[BaseCallback] = [CurveCallback(curve, every)]
        if selection is not None:
            callbacks.append(selection)
        if checkpointing is not None:
            return learn_resumably(
                lambda: make_model(cell, method, settings, seed, demos),
                algo,
                cell,
                seed,
                budget,
                curve,
                callbacks,
                checkpointing,
            )
        model = make_model(cell, method, settings, seed, demos)
        model.learn(budget, callback=callbacks)
        return model
    env = make_vec_env(cell.env_id, n_envs=1)
    discrete = hasattr(env.action_space, "n")
    policy_kwargs = settings.get("policy_kwargs", {})
    net_arch = list(policy_kwargs.get("net_arch", [64, 64] if discrete else [256, 256]))
    batch_size = int(settings.get("batch_size", 32 if discrete else 256))
    if method == "bc":
        learning_rate = float(settings.get("learning_rate", 1e-4) if discrete else settings.get("actor_learning_rate", 3e-4))
        activation = policy_kwargs.get("activation_fn", th.nn.ELU)
        weight_decay = float(settings.get("bc_weight_decay", 0.0))
        bc = BC(env.observation_space, env.action_space, net_arch, activation, learning_rate, seed, weight_decay)
        # As many gradient steps as IQ-Learn takes; the curve counts them in the cell's units (env steps online)
        per_unit = int(settings.get("gradient_steps", 1)) if cell.online else 1
        every_step = every * per_unit
        return bc.learn(
            demos, budget * per_unit, batch_size, callback=lambda step: step % every_step == 0 and curve(bc, step // per_unit)
        )
    if method == "gail":
        if not cell.online:
            raise ValueError("GAIL is online only")
        next_mark = [every]

        def on_round(generator: Any, steps: int) -> None:
            while steps >= next_mark[0]:  # the curve's points fall between rounds: each is taken at the round after
                curve(generator, next_mark[0])
                next_mark[0] += every

        return train_gail(cell.env_id, demos, budget, net_arch, batch_size, seed, on_round)
    raise ValueError(f"unknown method {method!r}")


#: The IQ-Learn and SQIL attributes a row records as the model resolved them (library defaults filled in).
RESOLVED = (
    "learning_rate", "actor_learning_rate", "batch_size", "gamma", "ent_coef", "divergence", "alpha_chi", "value_term",
    "chi2_on_agent", "use_target_network", "tau", "target_update_interval", "terminal_value", "target_clip",
    "absorbing_chi2_weight", "averaged_policy_tau", "offline_warmup_steps", "gradient_penalty", "lambda_gp",
    "gradient_penalty_inputs", "expert_obs_noise",
)  # fmt: skip


def resolved_settings(model: Any) -> dict[str, Any] | None:
    """What an IQ-Learn or SQIL run trained with, defaults included (None for the baselines)."""
    if not isinstance(model, IQLearn):  # SQIL's classes are IQLearn variants
        return None
    values = {key: getattr(model, key, None) for key in RESOLVED}
    if model.state_only:  # the form of the expert term its demos without actions got, "auto" resolved
        values["state_only_expert_term"] = model._state_only_expert_term_in_use()
    plain = int | float | str | bool | type(None)
    return {key: value if isinstance(value, plain) else repr(value) for key, value in values.items()}


def run_one(
    cell: Cell,
    method: str,
    variant: str,
    overrides: dict[str, Any],
    seed: int,
    quick: bool,
    holdout: bool = False,
    save_models: str | None = None,
    checkpoints: str | None = None,
    checkpoint_every: int = CHECKPOINT_EVERY,
    keep_checkpoints: bool = False,
    num_threads: int = 1,
) -> dict[str, Any]:
    th.set_num_threads(num_threads)
    budget = budget_of(cell, quick)
    every = max(budget // 2, 1) if quick else cell.eval_every
    curve = Curve(cell.env_id, seed, 2 if quick else CURVE_EPISODES)
    settings = settings_of(cell, overrides)
    if quick and cell.online:
        settings = {**settings, "learning_starts": 50}
    selection = None
    if holdout:
        if method != "iq":
            raise ValueError("--holdout chooses IQ-Learn checkpoints: use it with --methods iq")
        selection = DemoLikelihoodCallback(load_demos(cell, seed).split(HOLDOUT_FRACTION, seed=seed)[1], every)
    checkpointing = None
    if checkpoints is not None and method in ("iq", "sqil"):
        if holdout:
            raise ValueError("--checkpoints does not resume --holdout's checkpoint choice: use one or the other")
        folder = run_folder(Path(checkpoints), cell, method, variant, seed, quick)
        checkpointing = Checkpointing(folder, checkpoint_every, keep_models=keep_checkpoints)
    start = time.perf_counter()
    model = train(cell, method, settings, seed, budget, curve, every, selection, checkpointing)
    if checkpointing is not None and checkpointing.keep_models:
        # named like a checkpoint but without its state file: kept beside them, never resumed from
        model.save(checkpointing.folder / f"rl_model_{model.num_timesteps}_steps.zip")
    train_seconds = time.perf_counter() - start + (checkpointing.seconds_before if checkpointing else 0.0)
    if save_models is not None and hasattr(model, "save"):
        model.save(Path(save_models) / f"{cell.demos}_{cell.n_demos}_{method}_{variant}_seed{seed}.zip")
    if not curve.points or curve.points[-1][0] != budget:
        curve(model, budget)
    episodes = 2 if quick else FINAL_EPISODES
    final_mean, final_std = final_score(cell, model, seed, episodes)
    expert, random = expert_return(cell), random_returns(cell.env_id)
    best_step, best = max(curve.points, key=lambda point: point[1])

    def normalised(value: float) -> float:
        return (value - random) / (expert - random)

    extra: dict[str, Any] = {}
    if selection is not None:
        # The checkpoint with the best held-out demo likelihood, scored like the final policy
        selection.load_best(model)
        selected_env = make_vec_env(cell.env_id, n_envs=10, seed=20_000 + seed)
        selected, _ = evaluate_policy(model, selected_env, n_eval_episodes=episodes, deterministic=True)
        extra = dict(
            selected_return=float(selected),
            selected_step=selection.best_step,
            normalised_selected=normalised(float(selected)),
            holdout_log_likelihood=selection.history,
        )

    return dict(
        **extra,
        **dataclasses.asdict(cell),
        resolved=resolved_settings(model),
        method=method,
        variant=variant,
        overrides={
            key: repr(value) if not isinstance(value, int | float | str | bool) else value for key, value in overrides.items()
        },
        seed=seed,
        quick=quick,
        # what the run was given: the cell's hyperparams/iq.yml entry (as it was then) with the overrides on top
        settings={
            key: value if isinstance(value, int | float | str | bool | type(None)) else repr(value)
            for key, value in settings.items()
        },
        budget_run=budget,
        final_return=float(final_mean),
        final_std=float(final_std),
        final_episodes=episodes,
        best_return=float(best),
        best_step=int(best_step),
        curve=curve.points,
        curve_states=Curve.STATES,
        expert_return=expert,
        random_return=random,
        normalised_final=normalised(float(final_mean)),
        normalised_best=normalised(float(best)),
        demo_transitions=len(load_demos(cell, seed)),
        train_seconds=round(train_seconds, 1),
        resumed_at=checkpointing.resumed_at if checkpointing else [],
        **provenance(),
    )


# ------------------------------------------------------------------ the results file


def run_key(row: dict[str, Any]) -> tuple[Any, ...]:
    cell = tuple(row.get(field.name, field.default) for field in dataclasses.fields(Cell))
    return (*cell, row["method"], row["variant"], row["seed"], row.get("quick", False))


def read_results(path: Path) -> list[dict[str, Any]]:
    if not path.exists():
        return []
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def append_result(path: Path, row: dict[str, Any]) -> None:
    with _locked(path.with_suffix(".lock")), path.open("a") as out:
        out.write(json.dumps(row) + "\n")


def parse_overrides(items: list[str]) -> dict[str, Any]:
    """``KEY=VALUE`` pairs as Python literals; ``lin_X`` is a schedule from X down to 0, as in RL Zoo's YAMLs."""
    overrides: dict[str, Any] = {}
    for item in items:
        key, _, value = item.partition("=")
        if value.startswith("lin_"):
            overrides[key] = LinearSchedule(float(value[len("lin_") :]), 0.0, 1.0)
            continue
        try:
            overrides[key] = ast.literal_eval(value)
        except (ValueError, SyntaxError):
            overrides[key] = value
    return overrides


def command_run(args: argparse.Namespace) -> None:
    cells, methods = SUITES[args.suite]
    methods = tuple(args.methods or methods)
    if "gail" in methods and not imitation_available():
        print("GAIL skipped: the imitation library does not import here (pip install --no-deps imitation)")
        methods = tuple(m for m in methods if m != "gail")
    overrides = parse_overrides(args.set)
    variant = args.variant or ("default" if not overrides else ",".join(f"{k}={v}" for k, v in sorted(overrides.items())))
    if args.holdout and not variant.endswith("holdout"):
        variant = "holdout" if variant == "default" else f"{variant}+holdout"
    results = Path(args.results)
    done = {run_key(row) for row in read_results(results)}
    todo = []
    for cell in cells:
        if args.env and cell.env_id not in args.env:
            continue
        if args.demos and cell.n_demos not in args.demos:
            continue
        for method in methods:
            if method in ("sqil", "gail") and not cell.online:
                continue
            for seed in args.seeds if args.seeds is not None else seeds_of(cell):
                if method != "iq" and cell.state_only:
                    continue  # the baselines need the expert's actions
                probe = {**dataclasses.asdict(cell), "method": method, "variant": variant, "seed": seed, "quick": args.quick}
                if run_key(probe) not in done:
                    todo.append((cell, method, seed))
    print(f"{args.suite}: {len(todo)} runs to do ({len(done)} rows already in {results.name})")
    with ProcessPoolExecutor(max_workers=args.jobs) as pool, tqdm(total=len(todo), desc=args.suite, unit="run") as bar:
        futures = {
            pool.submit(
                run_one,
                cell,
                method,
                variant,
                overrides,
                seed,
                args.quick,
                args.holdout,
                args.save_models,
                args.checkpoints,
                args.checkpoint_every,
                args.keep_checkpoints,
                args.num_threads,
            ): (cell, method, seed)
            for cell, method, seed in todo
        }
        failed = []
        for future in as_completed(futures):
            cell, method, seed = futures[future]
            name = f"{cell.env_id} {cell.split} {cell.n_demos} demos {method}/{variant} seed {seed}"
            bar.update(1)
            try:
                row = future.result()
            except Exception as error:  # one failed run must not discard the rows of the runs still queued behind it
                failed.append(f"{name}: {type(error).__name__}: {error}")
                tqdm.write(f"{name}: FAILED\n" + "".join(traceback.format_exception(error)), file=sys.stderr)
                continue
            append_result(results, row)
            if args.checkpoints is not None:  # the row is written: the run's checkpoints are not needed any more
                finish_run_folder(
                    run_folder(Path(args.checkpoints), cell, method, variant, seed, args.quick), args.keep_checkpoints
                )
            tqdm.write(
                f"{name}: final {row['final_return']:.1f} (normalised {row['normalised_final']:.2f}), "
                f"best {row['best_return']:.1f}, {row['train_seconds']:.0f} s"
            )
    if failed:
        # the failed runs wrote no row (and keep their checkpoints): the same command runs them again
        raise SystemExit(f"{len(failed)} of {len(todo)} runs failed, no row written for them:\n" + "\n".join(failed))


def command_list(_: argparse.Namespace) -> None:
    for name, (cells, methods) in SUITES.items():
        print(f"{name}: methods {', '.join(methods)}")
        for cell in cells:
            seeds = seeds_of(cell)
            mode = "online" if cell.online else "offline"
            print(
                f"  {cell.env_id:26s} {cell.demos:28s} {cell.n_demos:2d} demos, every {cell.subsample:2d}, {mode}, "
                f"{cell.budget:>7,} steps, {cell.config}, seeds {seeds[0]}-{seeds[-1]}"
            )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    commands = parser.add_subparsers(dest="command", required=True)
    commands.add_parser("list", help="the suites, their cells and methods")
    run = commands.add_parser("run", help="run a suite's missing runs")
    run.add_argument("suite", choices=sorted(SUITES))
    run.add_argument("--methods", nargs="+", choices=["iq", "sqil", "bc", "gail"])
    run.add_argument("--seeds", type=int, nargs="+", default=None, help="default: the cell's own seeds")
    run.add_argument("--env", nargs="+", help="only these envs")
    run.add_argument("--demos", type=int, nargs="+", help="only cells with these numbers of demos")
    run.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override an IQ-Learn argument (bc_weight_decay=X: the BC baseline's Adam weight decay;"
        " sqil_terminal_value=learned: SQIL with an absorbing state)",
    )
    run.add_argument("--variant", default=None, help="name of the overrides in the tables (default: the overrides)")
    run.add_argument("--jobs", type=int, default=1, help="runs in parallel, one core each")
    run.add_argument(
        "--num-threads",
        type=int,
        default=1,
        metavar="N",
        help="torch threads of each run (default 1, the fastest for small networks when every core has a run)",
    )
    run.add_argument(
        "--holdout",
        action="store_true",
        help=f"keep {HOLDOUT_FRACTION:.0%}% of the demo transitions out of training and score the checkpoint with the best "
        "held-out likelihood too (a separate variant: it trains on less data)",
    )
    run.add_argument("--quick", action="store_true", help="tiny budgets and evaluations (a smoke test of the grid)")
    run.add_argument("--results", default=str(RESULTS), help="the results file")
    run.add_argument("--save-models", default=None, metavar="DIR", help="also save each run's final model in DIR")
    run.add_argument(
        "--checkpoints",
        default=None,
        metavar="DIR",
        help="checkpoint IQ-Learn and SQIL runs in DIR and go on from there when run again (not with --holdout)",
    )
    run.add_argument(
        "--checkpoint-every", type=int, default=CHECKPOINT_EVERY, metavar="STEPS", help="steps between checkpoints"
    )
    run.add_argument(
        "--keep-checkpoints",
        action="store_true",
        help="with --checkpoints, keep a finished run's model checkpoints (not its replay buffers) in its folder",
    )
    report = commands.add_parser("report", help="tables and plots from the results file")
    report.add_argument("--results", default=str(RESULTS))
    report.add_argument("--images", default=str(REPO / "docs" / "images"))
    report.add_argument("--doc", default=str(REPO / "docs" / "benchmarks.md"), help="the page whose marked block is rewritten")
    report.add_argument("--include-quick", action="store_true", help="report --quick runs too (the test's smoke check)")
    args = parser.parse_args()
    if args.command == "run" and args.checkpoints is not None and args.holdout:
        parser.error("--checkpoints and --holdout cannot be combined: the held-out checkpoint choice is not resumed")
    if args.command == "run" and args.num_threads < 1:
        parser.error(f"--num-threads must be at least 1, got {args.num_threads}")
    if args.command == "run" and args.keep_checkpoints and args.checkpoints is None:
        parser.error("--keep-checkpoints keeps the files of --checkpoints DIR: give --checkpoints too")
    if args.command == "list":
        command_list(args)
    elif args.command == "run":
        command_run(args)
    else:
        from grid_report import command_report

        command_report(args)


if __name__ == "__main__":
    main()
