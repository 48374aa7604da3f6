"""IQ-Learn as inverse RL, checked against the paper's appendix: the experiments of ``docs/irl.md``.

Each subcommand appends JSON lines to ``benchmarks/results/irl.jsonl`` (skipping what is already there) and
``report`` writes the tables into ``docs/irl.md`` and the plots into ``docs/images/``:

- ``loop``: the Loop MDP (Appendix E.1, Table 9): BC, SQIL and online IQ-Learn from one expert trajectory that never
  visits s2 (recorded with p = 0), evaluated with p = 0.5;
- ``gridworld``: tabular IQ-Learn against Maximum-Entropy IRL on ``sb3_iq/GridWorld-v0`` (Appendix D.3): recovered
  rewards, their correlation with the true reward, wall time;
- ``transfer``: reward transfer: PPO (CartPole, LunarLander) and SAC (Pendulum) trained from scratch on a trained
  IQ-Learn model's recovered reward (``RecoveredRewardWrapper``), scored on the true reward, beside the same algorithm
  on the true reward;
- ``correlation``: Pearson correlation of per-episode sums of recovered and true reward over episodes of a spread of
  policies (checkpoints of an RL run, from random to expert; Table 7);
- ``pointmaze``: state-only IQ-Learn on ``sb3_iq/PointMaze-v0`` and its state reward over the maze (Fig. 5);
- ``shifted``: LunarLander with the start moved to the top-left (Appendix F.1.1), offline and online, 10 demos.

Usage::

    python benchmarks/irl.py loop --seeds 0 1 2 3 4
    python benchmarks/irl.py gridworld
    python benchmarks/irl.py transfer --seeds 0 1 2
    python benchmarks/irl.py correlation --env CartPole-v1 --seeds 0
    python benchmarks/irl.py transfer --env CartPole-v1 --iq-set terminal_value=learned   # LS-IQ's absorbing value
    python benchmarks/irl.py report
"""

from __future__ import annotations

import argparse
import glob
import json
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch as th
from baselines import BC
from grid import append_result, parse_overrides
from irl_report import WARM_TIMING
from provenance import provenance
from stable_baselines3 import PPO, SAC
from stable_baselines3.common.callbacks import CheckpointCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.evaluation import evaluate_policy

import sb3_iq  # noqa: F401  (registers the sb3_iq/ envs)
from sb3_iq import SQIL, ExpertData, IQLearn, RecoveredRewardWrapper, expert_data_path
from sb3_iq.envs.grid_world import GridWorld
from sb3_iq.envs.loop_mdp import LoopMDP, state_of
from sb3_iq.envs.loop_mdp import expert_action as loop_expert
from sb3_iq.envs.point_maze import PointMaze
from sb3_iq.envs.point_maze import expert_action as maze_expert
from sb3_iq.irl import episode_sums
from sb3_iq.tabular import TabularMDP, empirical_occupancy, iq_learn, maxent_irl, occupancy, soft_value_iteration

RESULTS = Path(__file__).resolve().parent / "results" / "irl.jsonl"
MODELS = Path(__file__).resolve().parents[1] / "logs" / "irl"
IMAGES = Path(__file__).resolve().parents[1] / "docs" / "images"


def done(experiment: str, **key: Any) -> bool:
    if not RESULTS.exists():
        return False
    for line in RESULTS.read_text().splitlines():
        row = json.loads(line)
        if row["experiment"] == experiment and all(row.get(k) == v for k, v in key.items()):
            return True
    return False


def record(row: dict[str, Any]) -> None:
    row = {**row, **provenance()}
    print(json.dumps({k: v for k, v in row.items() if k not in ("reward_map", "sums", "rewards")}), flush=True)
    # under a lock: two experiments run side by side append to the same file, and a row is longer than one write
    append_result(RESULTS, row)


class ScriptedPolicy:
    """SB3's ``predict`` protocol around a function of one observation."""

    def __init__(self, act: Any) -> None:
        self.act = act

    def predict(self, observation: np.ndarray, state: Any = None, episode_start: Any = None, deterministic: bool = True):
        return np.stack([self.act(obs) for obs in np.asarray(observation)]), state


# ------------------------------------------------------------------ the Loop MDP


def loop(seeds: list[int]) -> None:
    # One expert trajectory that never visits s2: recorded where a1 in s0 always leads to s1 (p = 0)
    expert = ScriptedPolicy(lambda obs: loop_expert(state_of(obs)))
    demo = ExpertData.collect(expert, LoopMDP(p=0.0), n_episodes=1, seed=0)
    assert not np.any(np.asarray(demo.obs)[:, 2]), "the demo must not visit s2"
    for seed in seeds:
        for method in ("bc", "sqil", "iq"):
            # --iq-set changes IQ-Learn's runs only, and the baselines run once. An IQ-Learn row's key holds its
            # overrides (None: the defaults, as rows written before the field existed read)
            if method != "iq" and IQ_OVERRIDES:
                continue
            overrides = dict(IQ_OVERRIDES) if method == "iq" else {}
            key = {"iq_overrides": overrides or None} if method == "iq" else {}
            if done("loop", method=method, seed=seed, **key):
                continue
            th.manual_seed(seed)
            env = gym.wrappers.TimeLimit(LoopMDP(p=0.5), 100)
            if method == "bc":
                model: Any = BC(env.observation_space, env.action_space, [64, 64], th.nn.ELU, 1e-3, seed).learn(demo, 2000, 32)
            else:
                algo = SQIL if method == "sqil" else IQLearn
                model = algo("MlpPolicy", env, expert_data=demo, learning_starts=200, seed=seed, **overrides)
                model.learn(10_000)
            eval_env = make_vec_env(lambda: LoopMDP(p=0.5), n_envs=5, seed=1000 + seed)
            mean, std = evaluate_policy(model, eval_env, n_eval_episodes=20, deterministic=True)
            probe = LoopMDP.OBSERVATIONS
            actions, _ = model.predict(probe, deterministic=True)
            record(dict(experiment="loop", method=method, seed=seed, mean_return=float(mean), std_return=float(std),
                        action_in_s2=int(actions[2]), demo_steps=len(demo), **key))  # fmt: skip


# ------------------------------------------------------------------ tabular IQ-Learn against MaxEnt IRL


def gridworld(seeds: list[int]) -> None:
    grid = GridWorld(size=6, slip=0.1)
    P, R, p0 = grid.transition_model()
    mdp = TabularMDP(P, p0, 0.9)
    # A soft-optimal expert at temperature 1 (it visits most cells, so that a reward can be told everywhere)
    _, _, expert_policy = soft_value_iteration(mdp, R, alpha=1.0)
    cell_reward = grid.rewards.reshape(-1)  # the reward of being in each cell (what entering it earns)
    expected_reward = (expert_policy * R).sum(axis=1)  # the expert's expected reward in each state
    # The expert's exact occupancy (the limit of infinitely many demos), then 20 sampled demos per seed
    # One untimed call of each solver first: the first torch call in a process pays its start-up (about 4 s here),
    # which would otherwise count against whichever solver is timed first.
    iq_learn(mdp, occupancy(mdp, expert_policy), iterations=10)
    maxent_irl(mdp, occupancy(mdp, expert_policy), iterations=1, tol=np.inf)
    for seed in [-1, *seeds]:
        if done("gridworld", seed=seed, iq_state_reward="own policy", timing=WARM_TIMING):
            continue
        if seed == -1:
            rho_e = occupancy(mdp, expert_policy)
        else:
            # 20 expert episodes of 30 steps, sampled from the env
            env = GridWorld(size=6, slip=0.1)
            rng = np.random.default_rng(seed)
            states, actions, steps = [], [], []
            for episode in range(20):
                env.reset(seed=seed * 100 + episode)
                for t in range(30):
                    a = int(rng.choice(5, p=expert_policy[env.cell]))
                    states.append(env.cell), actions.append(a), steps.append(t)
                    env.step(a)
            rho_e = empirical_occupancy(mdp, np.array(states), np.array(actions), np.array(steps))
        start = time.perf_counter()
        iq_q, iq_reward = iq_learn(mdp, rho_e, alpha=1.0, alpha_chi=0.5, learning_rate=0.1, iterations=1000)
        iq_seconds = time.perf_counter() - start
        start = time.perf_counter()
        maxent_reward = maxent_irl(mdp, rho_e, alpha=1.0, learning_rate=0.5, iterations=200)
        maxent_seconds = time.perf_counter() - start
        # IQ-Learn's r(s, a) as a reward of states: averaged over its own policy softmax(Q / alpha), what it learned
        # (earlier rows, without iq_state_reward, averaged over the true expert's policy, which no learner has)
        iq_policy = np.exp(iq_q - iq_q.max(axis=1, keepdims=True))
        iq_policy /= iq_policy.sum(axis=1, keepdims=True)
        iq_state = (iq_policy * iq_reward).sum(axis=1)
        _, _, maxent_policy = soft_value_iteration(mdp, maxent_reward, alpha=1.0)
        maxent_gap = float(np.abs(occupancy(mdp, maxent_policy).sum(axis=1) - rho_e.sum(axis=1)).sum())

        def corr(a: np.ndarray, b: np.ndarray) -> float:
            return float(np.corrcoef(a, b)[0, 1])

        record(dict(
            experiment="gridworld", seed=seed, demos="exact occupancy" if seed == -1 else "20 episodes",
            iq_correlation=corr(iq_state, cell_reward), maxent_correlation=corr(maxent_reward, cell_reward),
            iq_correlation_expected=corr(iq_state, expected_reward),
            maxent_correlation_expected=corr(maxent_reward, expected_reward),
            iq_maxent_correlation=corr(iq_state, maxent_reward),
            iq_seconds=round(iq_seconds, 3), maxent_seconds=round(maxent_seconds, 3), iq_state_reward="own policy",
            timing=WARM_TIMING,
            maxent_occupancy_gap=maxent_gap,
            rewards=dict(true=cell_reward.tolist(), iq=iq_state.tolist(), maxent=maxent_reward.tolist()),
        ))  # fmt: skip


# ------------------------------------------------------------------ reward transfer and correlation

TRANSFER = {
    # env -> (demos, n demos, IQ-Learn kwargs, budget of IQ-Learn, RL algorithm, its kwargs, its budget)
    "CartPole-v1": ("CartPole-v1_ppo-s1", 10, dict(learning_starts=1000), 50_000, PPO, dict(), 100_000),
    "Pendulum-v1": ("Pendulum-v1_td3", 3, dict(gradient_steps=2, actor_learning_rate=3e-4), 20_000, SAC, dict(), 20_000),
    # offline (the library's offline defaults, whole demos): online soft-Q on LunarLander takes hours here; PPO with
    # RL Zoo's LunarLander settings on one env, whose checkpoints span random to landing
    "LunarLander-v3": (
        "LunarLander-v3_ppo-s1",
        10,
        dict(online=False),
        100_000,
        PPO,
        dict(n_steps=1024, batch_size=64, gae_lambda=0.98, gamma=0.999, n_epochs=4, ent_coef=0.01),
        500_000,
    ),
}


#: ``--env``: the envs of the transfer and correlation experiments to run (all when empty)
ENVS: list[str] = []
#: ``--iq-set KEY=VALUE``: IQ-Learn arguments of the transfer and correlation experiments on top of ``TRANSFER``'s,
#: and of the Loop MDP's IQ-Learn runs (its baselines are then not run again)
IQ_OVERRIDES: dict[str, Any] = {}


def selected(experiments: dict[str, Any]) -> list[tuple[str, Any]]:
    unknown = sorted(set(ENVS) - set(experiments))
    if unknown:
        raise SystemExit(f"--env {' '.join(unknown)}: not one of {', '.join(experiments)}")
    return [(env_id, spec) for env_id, spec in experiments.items() if not ENVS or env_id in ENVS]


def trained_iq(env_id: str, seed: int) -> IQLearn:
    """An online IQ-Learn model of ``env_id`` (trained once, kept in logs/irl/)."""
    demos, n_demos, kwargs, budget, *_ = TRANSFER[env_id]
    suffix = "".join(f"_{key}={value}" for key, value in sorted(IQ_OVERRIDES.items()))
    path = MODELS / f"iq_{env_id}{suffix}_seed{seed}.zip"
    if path.exists():
        return IQLearn.load(path)
    data = ExpertData.load(expert_data_path(demos), n_trajectories=n_demos, seed=seed)
    model = IQLearn("MlpPolicy", env_id, expert_data=data, seed=seed, **{**kwargs, **IQ_OVERRIDES})
    model.learn(budget)
    model.save(path)
    return model


def iq_key(reward: str) -> dict[str, Any]:
    """A row's IQ-Learn overrides (None: the settings of ``TRANSFER``) and whether its rewards are relative to the
    absorbing state's (rows recorded before that existed have no such field, and their models were trained by older
    code: a source row carries it too, to go with the learners on that model's reward); rows on the true reward involve
    no IQ-Learn."""
    return dict(iq_overrides=dict(IQ_OVERRIDES) or None, relative_to_absorbing=True) if reward == "recovered" else {}


def transfer(seeds: list[int]) -> None:
    for env_id, (_, _, _, _, algo, kwargs, budget) in selected(TRANSFER):
        for seed in seeds:
            # the imitation policy whose reward is transferred, scored as the learners are
            if not done("transfer", env=env_id, reward="source", seed=seed, **iq_key("recovered")):
                eval_env = make_vec_env(env_id, n_envs=10, seed=5000 + seed)
                mean, std = evaluate_policy(trained_iq(env_id, seed), eval_env, n_eval_episodes=50, deterministic=True)
                record(dict(experiment="transfer", env=env_id, reward="source", seed=seed, algo="IQLearn",
                            budget=TRANSFER[env_id][3], mean_return=float(mean), std_return=float(std),
                            **iq_key("recovered")))  # fmt: skip
            for reward in ("recovered", "true"):
                if done("transfer", env=env_id, reward=reward, seed=seed, **iq_key(reward)):
                    continue
                env: gym.Env = gym.make(env_id)
                if reward == "recovered":
                    env = RecoveredRewardWrapper(env, trained_iq(env_id, seed))
                learner = algo("MlpPolicy", env, seed=seed, **kwargs)
                start = time.perf_counter()
                learner.learn(budget)
                eval_env = make_vec_env(env_id, n_envs=10, seed=5000 + seed)  # the true reward
                mean, std = evaluate_policy(learner, eval_env, n_eval_episodes=50, deterministic=True)
                seconds = round(time.perf_counter() - start, 1)
                record(dict(experiment="transfer", env=env_id, reward=reward, seed=seed, algo=algo.__name__, budget=budget,
                            mean_return=float(mean), std_return=float(std), seconds=seconds, **iq_key(reward)))  # fmt: skip


def correlation(seeds: list[int]) -> None:
    if CORRELATION_SOURCE:
        correlation_of_given_model(seeds)
        return
    for env_id, (_, _, _, _, algo, kwargs, budget) in selected(TRANSFER):
        for seed in seeds:
            if done("correlation", env=env_id, seed=seed, **iq_key("recovered")):
                continue
            model = trained_iq(env_id, seed)
            # a spread of policies: checkpoints of an RL run on the true reward, and the random policy
            folder = MODELS / f"checkpoints_{env_id}_seed{seed}"
            if not any(folder.glob("*.zip")):
                learner = algo("MlpPolicy", env_id, seed=100 + seed, **kwargs)
                learner.learn(budget, callback=CheckpointCallback(budget // 10, str(folder), name_prefix="rl"))
            policies: list[Any] = [algo.load(path) for path in sorted(folder.glob("*.zip"))]
            demos = ExpertData.load(expert_data_path(TRANSFER[env_id][0]), n_trajectories=TRANSFER[env_id][1], seed=seed)
            record(dict(experiment="correlation", env=env_id, seed=seed,
                        **correlation_figures(model, env_id, policies, demos, seed), **iq_key("recovered")))  # fmt: skip


def correlation_figures(
    model: IQLearn, env_id: str, policies: list[Any], demos: ExpertData, seed: int, deterministic: bool = False
) -> dict[str, Any]:
    """Pearson correlation of recovered and true episode sums over 5 episodes of each policy and of the random one
    (the policies' actions sampled, or their modes with ``deterministic``; the random policy's are sampled either way)."""
    action_space = gym.make(env_id).action_space
    action_space.seed(seed)
    policies = [*policies, ScriptedPolicy(lambda _, space=action_space: space.sample())]
    recovered, from_states, true = [], [], []
    for i, policy in enumerate(policies):
        env = gym.make(env_id)
        episodes = ExpertData.collect(policy, env, n_episodes=5, deterministic=deterministic, seed=seed * 1000 + i)
        r, t = episode_sums(model, episodes)
        recovered += r.tolist()
        true += t.tolist()
        # r(s, s') = E_{a~pi}[Q(s, a)] - gamma V(s'): the same model's reward without the episodes' actions
        from_states += episode_sums(model, episodes, use_actions=False)[0].tolist()
    # the reward of the demos the model learned from, per step, beside the policies' (sums / episode length)
    demo_rewards = model.recover_reward(demos.obs, demos.acts, demos.next_obs, demos.terminated, relative_to_absorbing=True)
    return dict(n_policies=len(policies), pearson=float(np.corrcoef(recovered, true)[0, 1]),
                pearson_states=float(np.corrcoef(from_states, true)[0, 1]), demo_reward_per_step=float(demo_rewards.mean()),
                sums=dict(recovered=recovered, true=true, recovered_states=from_states))  # fmt: skip


#: ``--model``, ``--policies``, ``--demos``, ``--label``: the correlation of a model trained elsewhere (a checkpoint of
#: ``grid.py run --checkpoints``) over the checkpoints of another run, for envs where this script trains neither
CORRELATION_SOURCE: dict[str, Any] = {}


def correlation_of_given_model(seeds: list[int]) -> None:
    source = CORRELATION_SOURCE
    if len(ENVS) != 1 or len(seeds) != 1:
        raise SystemExit("correlation --model: give one --env (the model's) and one --seeds (the demo draw's)")
    env_id, seed = ENVS[0], seeds[0]
    policy_source = source["policies_label"] + (", deterministic actions" if source["deterministic"] else "")
    key = dict(model_source=source["label"], policy_source=policy_source, **iq_key("recovered"))
    if done("correlation", env=env_id, seed=seed, **key):
        return
    model = IQLearn.load(source["model"])
    paths = sorted(source["policies"], key=_steps_of)
    if not paths:
        raise SystemExit(f"--policies: no model file among {source['policies_pattern']!r}")
    policies: list[Any] = [POLICY_ALGOS[source["policy_algo"]].load(path) for path in paths]
    demos = ExpertData.load(expert_data_path(source["demos"]), n_trajectories=source["n_demos"], seed=seed)
    figures = correlation_figures(model, env_id, policies, demos, seed, deterministic=source["deterministic"])
    record(dict(experiment="correlation", env=env_id, seed=seed, policy_files=[p.name for p in paths],
                deterministic=source["deterministic"], **figures, **key))  # fmt: skip


def _steps_of(path: Path) -> tuple[int, str]:
    """Checkpoint files in training order (``rl_model_25000_steps.zip`` before ``rl_model_100000_steps.zip``)."""
    digits = [int(part) for part in path.stem.split("_") if part.isdigit()]
    return (digits[-1] if digits else -1, path.name)


#: ``--policy-algo``: the class that loads the ``--policies`` files
POLICY_ALGOS: dict[str, Any] = {"sqil": SQIL, "iq": IQLearn, "sac": SAC, "ppo": PPO}


# ------------------------------------------------------------------ state-only rewards in a maze


def pointmaze(seeds: list[int]) -> None:
    expert = ScriptedPolicy(maze_expert)
    demos = ExpertData.collect(expert, PointMaze(), n_episodes=10, seed=0).without_actions()
    for seed in seeds:
        model = IQLearn(
            "MlpPolicy", gym.wrappers.TimeLimit(PointMaze(), 60), expert_data=demos, learning_starts=1000, seed=seed
        )
        # The episode ends at the goal: a run is of the value after a termination that the defaults resolved to, and
        # of the form of the state-only expert term they resolved to
        expert_term = model._state_only_expert_term_in_use()
        if done("pointmaze", seed=seed, terminal_value=model.terminal_value, state_only_expert_term=expert_term):
            continue
        model.learn(30_000)
        mean, _ = evaluate_policy(model, make_vec_env(lambda: PointMaze(), n_envs=5, seed=seed), n_eval_episodes=20)
        expert_mean, _ = evaluate_policy(expert, make_vec_env(lambda: PointMaze(), n_envs=5, seed=seed), n_eval_episodes=20)
        # the state reward over the maze: r(s, s) (staying put), from the states alone
        xs = np.linspace(-0.95, 0.95, 39)
        grid = np.array([[x, y] for y in xs for x in xs], dtype=np.float32)
        rewards = model.recover_reward(grid, None, grid)
        record(dict(experiment="pointmaze", seed=seed, terminal_value=model.terminal_value,
                    state_only_expert_term=expert_term, mean_return=float(mean),
                    expert_return=float(expert_mean),
                    reward_map=rewards.reshape(len(xs), len(xs)).tolist(), axis=xs.tolist()))  # fmt: skip


# ------------------------------------------------------------------ initial-state shift


def shifted(seeds: list[int]) -> None:
    data = "LunarLander-v3_ppo-s1"
    for seed in seeds:
        demos = ExpertData.load(expert_data_path(data), n_trajectories=10, seed=seed)
        for mode in ("offline", "online"):
            if done("shifted", mode=mode, seed=seed):
                continue
            env = gym.make("sb3_iq/LunarLanderShifted-v0")
            if mode == "offline":
                model = IQLearn("MlpPolicy", env, expert_data=demos.subsample(5), online=False, seed=seed,
                                policy_kwargs=dict(net_arch=[64, 64]))  # fmt: skip
                model.learn(100_000)
            else:
                model = IQLearn("MlpPolicy", env, expert_data=demos, seed=seed)
                model.learn(300_000)
            eval_env = make_vec_env("sb3_iq/LunarLanderShifted-v0", n_envs=10, seed=7000 + seed)
            mean, std = evaluate_policy(model, eval_env, n_eval_episodes=50, deterministic=True)
            unshifted = make_vec_env("LunarLander-v3", n_envs=10, seed=7000 + seed)
            plain, _ = evaluate_policy(model, unshifted, n_eval_episodes=50, deterministic=True)
            record(dict(experiment="shifted", mode=mode, seed=seed, mean_return=float(mean), std_return=float(std),
                        unshifted_return=float(plain)))  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument(
        "experiment", choices=["loop", "gridworld", "transfer", "correlation", "pointmaze", "shifted", "report"]
    )
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--env", nargs="+", default=[], help="transfer, correlation: only these envs")
    parser.add_argument(
        "--iq-set", action="append", default=[], metavar="KEY=VALUE", help="transfer, correlation, loop: an IQ-Learn argument"
    )
    parser.add_argument("--model", type=Path, help="correlation: a trained IQ-Learn model zip (instead of training one)")
    parser.add_argument("--policies", help="correlation --model: a glob of the model zips whose episodes are scored")
    parser.add_argument("--policy-algo", choices=sorted(POLICY_ALGOS), default="sqil", help="correlation --model: their class")
    parser.add_argument("--demos", help="correlation --model: the demo file the model learned from (name or path)")
    parser.add_argument("--n-demos", type=int, default=1, help="correlation --model: how many whole demos it drew")
    parser.add_argument(
        "--deterministic",
        action="store_true",
        help="correlation --model: score episodes of the policies' deterministic actions (default: sampled)",
    )
    parser.add_argument(
        "--label", help="correlation --model: how the model was trained; where the policies come from (for the table)"
    )
    args = parser.parse_args()
    ENVS[:] = args.env
    if args.deterministic and args.model is None:
        raise SystemExit("--deterministic goes with correlation --model")
    if args.model is not None:
        if args.experiment != "correlation" or not (args.policies and args.demos and args.label):
            raise SystemExit("--model goes with correlation, --policies, --demos and --label")
        if args.iq_set:
            raise SystemExit("--iq-set trains a model: with --model, say how it was trained in --label")
        if not args.model.is_file():
            raise SystemExit(f"--model {args.model}: no such file")
        label, _, policies_label = args.label.partition(";")
        CORRELATION_SOURCE.update(
            model=args.model,
            policies=[Path(p) for p in glob.glob(args.policies)],
            policies_pattern=args.policies,
            policy_algo=args.policy_algo,
            demos=args.demos,
            n_demos=args.n_demos,
            label=label.strip(),
            policies_label=policies_label.strip() or args.policies,
            deterministic=args.deterministic,
        )
    bad = [item for item in args.iq_set if "=" not in item or item.startswith("=")]
    if bad:
        raise SystemExit(f"--iq-set {bad[0]!r}: expected KEY=VALUE")
    IQ_OVERRIDES.update(parse_overrides(args.iq_set))
    th.set_num_threads(1)
    MODELS.mkdir(parents=True, exist_ok=True)
    if args.experiment == "report":
        from irl_report import report

        report(RESULTS, IMAGES)
        return
    globals()[args.experiment](args.seeds)


if __name__ == "__main__":
    main()
