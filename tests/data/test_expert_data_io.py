"""File formats of ``ExpertData``: the native ``.npz``, imitation trajectories and the authors' dict."""

from __future__ import annotations

import dataclasses
import os
import pickle
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from gymnasium import spaces

from sb3_iq.data import ExpertData
from sb3_iq.data.types import Observations
from tests.data.expert_data_helpers import ENDS, LENGTHS, N_ROWS, STARTS, flat, reference_arrays, write_native


def assert_same(a: ExpertData, b: ExpertData) -> None:
    """Field-by-field equality, dtypes included."""

    def same(x: Any, y: Any, name: str) -> None:
        if x is None or y is None:
            assert x is None and y is None, name
        elif isinstance(x, dict):
            assert isinstance(y, dict) and set(x) == set(y), name
            for key in x:
                same(x[key], y[key], f"{name}.{key}")
        else:
            assert x.dtype == y.dtype, f"{name}: {x.dtype} != {y.dtype}"
            np.testing.assert_array_equal(x, y, err_msg=name)

    for field in dataclasses.fields(ExpertData):
        if field.name == "metadata":
            assert a.metadata == b.metadata
        else:
            same(getattr(a, field.name), getattr(b, field.name), field.name)


# ----------------------------------------------------------------------- native file


def test_native_file_loads(native_file: Path) -> None:
    data = ExpertData.load(native_file)
    ref = reference_arrays()
    assert len(data) == N_ROWS
    assert data.n_trajectories == 5
    np.testing.assert_array_equal(data.episode_lengths, LENGTHS)
    np.testing.assert_array_equal(data.trajectory_ids, np.repeat(np.arange(5), LENGTHS))
    expected_returns = [ref["rews"][s : s + n].astype(np.float64).sum() for s, n in zip(STARTS, LENGTHS, strict=True)]
    assert data.episode_returns is not None
    np.testing.assert_allclose(data.episode_returns, expected_returns)
    np.testing.assert_array_equal(np.flatnonzero(data.episode_starts), STARTS)
    np.testing.assert_array_equal(data.initial_obs, ref["obs"][list(STARTS)])
    np.testing.assert_array_equal(data.obs, ref["obs"])
    np.testing.assert_array_equal(data.next_obs, ref["next_obs"])
    np.testing.assert_array_equal(data.acts, ref["acts"])
    last_rows = np.array(STARTS) + np.array(LENGTHS) - 1
    np.testing.assert_array_equal(data.terminated[last_rows], [e in ("terminated", "both") for e in ENDS])
    np.testing.assert_array_equal(data.truncated[last_rows], [e in ("truncated", "both") for e in ENDS])
    assert data.terminated.sum() + data.truncated.sum() == 6  # "both" counts twice
    assert data.metadata == {"env_id": "Toy-v0"}
    assert data.obs_shape == (3,) and data.act_shape == ()
    assert "n_transitions=30" in repr(data)


def test_select_whole_trajectories(native_file: Path) -> None:
    picks = set()
    for seed in range(8):
        data = ExpertData.load(native_file, n_trajectories=2, seed=seed)
        again = ExpertData.load(native_file, n_trajectories=2, seed=seed)
        assert_same(data, again)  # deterministic per seed
        expected = np.sort(np.random.default_rng(seed).choice(5, size=2, replace=False))
        chosen = np.unique(flat(data.obs)[:, 1]).astype(int)  # obs[:, 1] is the original trajectory index
        np.testing.assert_array_equal(chosen, expected)
        rows = np.concatenate([np.arange(STARTS[k], STARTS[k] + LENGTHS[k]) for k in expected])
        np.testing.assert_array_equal(flat(data.obs)[:, 0], rows)  # whole trajectories, in file order
        np.testing.assert_array_equal(data.episode_lengths, np.array(LENGTHS)[expected])
        np.testing.assert_array_equal(np.unique(data.trajectory_ids), [0, 1])  # renumbered
        full = ExpertData.load(native_file)
        assert full.episode_returns is not None and data.episode_returns is not None
        np.testing.assert_array_equal(data.episode_returns, full.episode_returns[expected])
        picks.add(tuple(expected))
    assert len(picks) > 1  # differs across seeds
    assert_same(ExpertData.load(native_file, n_trajectories=5), ExpertData.load(native_file))


def test_subsample(native_file: Path) -> None:
    data = ExpertData.load(native_file, subsample=3)
    expected_rows = [0, 3, 6, 7, 10, 13, 16, 19, 20, 23, 24, 27]
    ref = reference_arrays()
    np.testing.assert_array_equal(flat(data.obs)[:, 0], expected_rows)
    np.testing.assert_array_equal(data.obs, ref["obs"][expected_rows])
    np.testing.assert_array_equal(data.next_obs, ref["next_obs"][expected_rows])
    np.testing.assert_array_equal(data.acts, ref["acts"][expected_rows])
    assert data.rews is not None
    np.testing.assert_array_equal(data.rews, ref["rews"][expected_rows])
    np.testing.assert_array_equal(data.terminated, ref["terminated"][expected_rows])
    np.testing.assert_array_equal(data.truncated, ref["truncated"][expected_rows])
    np.testing.assert_array_equal(data.trajectory_ids, [0, 0, 0, 1, 2, 2, 2, 2, 3, 3, 4, 4])
    np.testing.assert_array_equal(np.flatnonzero(data.episode_starts), [0, 3, 4, 8, 10])
    np.testing.assert_array_equal(data.initial_obs, ref["obs"][list(STARTS)])
    np.testing.assert_array_equal(data.episode_lengths, LENGTHS)  # whole lengths and returns are kept
    full = ExpertData.load(native_file)
    assert full.episode_returns is not None and data.episode_returns is not None
    np.testing.assert_array_equal(data.episode_returns, full.episode_returns)
    np.testing.assert_array_equal(data.rows_per_trajectory, [3, 1, 4, 2, 2])


def test_select_then_subsample(native_file: Path) -> None:
    data = ExpertData.load(native_file, n_trajectories=3, seed=1, subsample=2)
    chosen = np.sort(np.random.default_rng(1).choice(5, size=3, replace=False))
    rows = np.concatenate([np.arange(STARTS[k], STARTS[k] + LENGTHS[k], 2) for k in chosen])
    np.testing.assert_array_equal(flat(data.obs)[:, 0], rows)
    assert data.n_trajectories == 3


def test_jittered_subsample_from_file(native_file: Path) -> None:
    data = ExpertData.load(native_file, n_trajectories=3, seed=4, subsample=2, subsample_jitter=True)
    chosen = ExpertData.load(native_file, n_trajectories=3, seed=4)
    np.testing.assert_array_equal(data.rows_per_trajectory, (chosen.rows_per_trajectory + 1) // 2)
    assert set(flat(data.obs)[:, 0]) <= set(flat(chosen.obs)[:, 0])
    with pytest.raises(ValueError, match=r"expert\.npz: .*'subsample_jitter' must be a bool"):
        ExpertData.load(native_file, subsample=2, subsample_jitter=1)  # type: ignore[arg-type]


def test_numpy_example_in_docs(tmp_path: Path) -> None:
    obs = np.random.default_rng(0).standard_normal((5, 4)).astype(np.float32)
    extra = np.zeros((1, 4), dtype=np.float32)
    next_obs = np.concatenate([obs[1:3], extra, obs[4:], extra])
    np.savez_compressed(
        tmp_path / "demo.npz",
        obs=obs,
        acts=np.array([0, 1, 1, 0, 1]),
        next_obs=next_obs,
        rews=np.ones(5, dtype=np.float32),
        terminated=np.array([False, False, True, False, False]),
        truncated=np.array([False, False, False, False, True]),
        env_id=np.array("CartPole-v1"),
    )
    import gymnasium as gym

    data = ExpertData.load(tmp_path / "demo.npz", env=gym.make("CartPole-v1"))
    np.testing.assert_array_equal(data.episode_lengths, [3, 2])
    assert data.metadata["env_id"] == "CartPole-v1"


def test_int_flags_and_bytes_metadata(tmp_path: Path) -> None:
    arrays = reference_arrays()
    arrays["terminated"] = arrays["terminated"].astype(np.int64)
    arrays["truncated"] = arrays["truncated"].astype(np.uint8)
    arrays["algo"] = np.array(b"PPO")
    data = ExpertData.load(write_native(tmp_path / "ints.npz", arrays))
    assert data.terminated.dtype == bool and data.n_trajectories == 5
    assert data.metadata == {"env_id": "Toy-v0", "algo": "PPO"}


# ------------------------------------------------------------------------ round trips


def test_round_trip(native_file: Path, tmp_path: Path) -> None:
    data = ExpertData.load(native_file)
    data.save(tmp_path / "copy.npz")
    assert_same(ExpertData.load(tmp_path / "copy.npz"), data)


def test_round_trip_subsampled(native_file: Path, tmp_path: Path) -> None:
    data = ExpertData.load(native_file, subsample=3, n_trajectories=4, seed=3)
    data.save(tmp_path / "sub" / "copy.npz")  # the folder is created
    with np.load(tmp_path / "sub" / "copy.npz", allow_pickle=False) as npz:
        assert {"trajectory_ids", "episode_lengths", "episode_returns"} <= set(npz.files)
    back = ExpertData.load(tmp_path / "sub" / "copy.npz")
    assert_same(back, data)
    assert back.n_trajectories == 4


def test_round_trip_dict_obs_without_rews(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    n = 9
    obs: dict[str, np.ndarray] = {
        "pos": rng.standard_normal((n, 2)).astype(np.float32),
        "img": rng.integers(0, 255, (n, 3, 4, 4), dtype=np.uint8),
    }
    next_obs = {key: arr[::-1].copy() for key, arr in obs.items()}
    terminated = np.zeros(n, dtype=bool)
    truncated = np.zeros(n, dtype=bool)
    terminated[3], truncated[8] = True, True
    data = ExpertData.from_transitions(
        obs, rng.standard_normal((n, 2)), next_obs, terminated, truncated, metadata={"env_id": "Dicty-v0", "algo": "SAC"}
    )
    assert data.rews is None and data.episode_returns is None
    assert data.is_dict_obs and data.obs_shape == {"pos": (2,), "img": (3, 4, 4)}
    data.save(tmp_path / "dict.npz")
    with np.load(tmp_path / "dict.npz", allow_pickle=False) as npz:
        assert {"obs.pos", "obs.img", "next_obs.pos", "next_obs.img", "env_id", "algo"} <= set(npz.files)
        assert "rews" not in npz.files and "obs" not in npz.files
    back = ExpertData.load(tmp_path / "dict.npz")
    assert_same(back, data)
    initial = back.initial_obs
    assert isinstance(initial, dict)
    np.testing.assert_array_equal(initial["img"], obs["img"][[0, 4]])
    sub = back.subsample(2)
    sub.save(tmp_path / "dict_sub.npz")
    assert_same(ExpertData.load(tmp_path / "dict_sub.npz"), sub)


def test_save_is_atomic(native_file: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    data = ExpertData.load(native_file)
    target = tmp_path / "target.npz"
    data.subsample(2).save(target)
    before = target.read_bytes()

    def broken(file: Any, **arrays: Any) -> None:
        file.write(b"PK\x03\x04 half an archive")
        raise OSError("disk full")

    monkeypatch.setattr(np, "savez_compressed", broken)
    with pytest.raises(OSError, match="disk full"):
        data.save(target)
    assert target.read_bytes() == before
    assert sorted(os.listdir(tmp_path)) == ["expert.npz", "target.npz"]  # no temporary file left
    with pytest.raises(ValueError, match="suffix"):
        data.save(tmp_path / "target.npy")


@dataclasses.dataclass
class Trajectory:
    """Stand-in for ``imitation.data.types.Trajectory(WithRew)``."""

    obs: Any
    acts: np.ndarray
    infos: Any
    terminal: bool
    rews: np.ndarray | None = None


@dataclasses.dataclass(frozen=True)
class DictObs:
    """Stand-in for ``imitation.data.types.DictObs``."""

    _d: dict[str, np.ndarray]


def test_from_trajectories() -> None:
    rng = np.random.default_rng(0)
    lengths, terminal = [4, 2, 5], [True, False, True]
    trajs = [
        Trajectory(rng.standard_normal((n + 1, 3)), rng.integers(0, 2, n), None, end, rng.standard_normal(n))
        for n, end in zip(lengths, terminal, strict=True)
    ]
    data = ExpertData.from_trajectories(trajs, metadata={"env_id": "X-v0"}, unknown_ends="terminated")
    assert len(data) == 11 and data.n_trajectories == 3 and data.metadata == {"env_id": "X-v0"}
    np.testing.assert_array_equal(data.episode_lengths, lengths)
    np.testing.assert_array_equal(data.obs, np.concatenate([t.obs[:-1] for t in trajs]))
    np.testing.assert_array_equal(data.next_obs, np.concatenate([t.obs[1:] for t in trajs]))
    np.testing.assert_array_equal(data.acts, np.concatenate([t.acts for t in trajs]))
    assert data.episode_returns is not None
    np.testing.assert_allclose(data.episode_returns, [t.rews.sum() for t in trajs if t.rews is not None])
    np.testing.assert_array_equal(np.flatnonzero(data.terminated), [3, 10])
    np.testing.assert_array_equal(np.flatnonzero(data.truncated), [5])


@pytest.mark.parametrize("wrap", [dict, DictObs], ids=["dict", "DictObs"])
def test_from_trajectories_dict_obs(wrap: Callable[[dict[str, np.ndarray]], Any]) -> None:
    trajs = [
        Trajectory(wrap({"a": np.arange(n + 1.0), "b": np.ones((n + 1, 2))}), np.zeros((n, 1)), None, False) for n in (2, 3)
    ]
    data = ExpertData.from_trajectories(trajs)
    assert isinstance(data.next_obs, dict) and data.rews is None
    np.testing.assert_array_equal(data.next_obs["a"], [1, 2, 1, 2, 3])
    np.testing.assert_array_equal(np.flatnonzero(data.truncated), [1, 4])


def authors_dict() -> dict[str, Any]:
    """The authors' format written by hand: 3 trajectories of lengths 3, 5, 5 (time limit 5)."""
    rng = np.random.default_rng(0)
    lengths = [3, 5, 5]
    return {
        "states": [[rng.standard_normal(2) for _ in range(n)] for n in lengths],
        "next_states": [list(rng.standard_normal((n, 2))) for n in lengths],
        "actions": [[int(a) for a in rng.integers(0, 3, n)] for n in lengths],
        "rewards": [list(rng.standard_normal(n)) for n in lengths],
        "dones": [[False, False, True], [False] * 4 + [True], [0.0] * 4 + [1.0]],
        "lengths": lengths,
    }


def test_from_authors_dict() -> None:
    d = authors_dict()
    data = ExpertData.from_authors_dict(d, max_episode_steps=5)
    np.testing.assert_array_equal(data.episode_lengths, [3, 5, 5])
    np.testing.assert_array_equal(np.flatnonzero(data.terminated), [2])
    np.testing.assert_array_equal(np.flatnonzero(data.truncated), [7, 12])
    np.testing.assert_array_equal(flat(data.obs)[3:8], np.stack(d["states"][1]))
    np.testing.assert_array_equal(data.acts, np.concatenate(d["actions"]))
    assert data.episode_returns is not None
    np.testing.assert_allclose(data.episode_returns, [np.sum(r) for r in d["rewards"]])
    # Without the time limit a done end cannot be told from a time-limit cut: say so, or be told what they are.
    with pytest.raises(ValueError, match=r"3 trajectories \(0, 1, 2\) end with a done flag and no time limit"):
        ExpertData.from_authors_dict(d)
    np.testing.assert_array_equal(
        np.flatnonzero(ExpertData.from_authors_dict(d, unknown_ends="terminated").terminated), [2, 7, 12]
    )
    np.testing.assert_array_equal(
        np.flatnonzero(ExpertData.from_authors_dict(d, unknown_ends="truncated").truncated), [2, 7, 12]
    )
    # A last row without done is a truncation.
    d["dones"][0][-1] = False
    assert ExpertData.from_authors_dict(d, max_episode_steps=5).truncated[2]


def test_authors_file_takes_the_time_limit_from_the_env(tmp_path: Path) -> None:
    d = authors_dict()
    path = tmp_path / "a.pkl"
    with open(path, "wb") as file:
        pickle.dump(d, file)
    # Lengths 3, 5, 5 with a time limit of 5: the first ends by termination, the other two by the time limit.
    data = ExpertData.load(path, allow_pickle=True, env=_SpecOnly(max_episode_steps=5))
    np.testing.assert_array_equal(np.flatnonzero(data.terminated), [2])
    np.testing.assert_array_equal(np.flatnonzero(data.truncated), [7, 12])
    with pytest.raises(ValueError, match=r"a\.pkl: 3 trajectories .* end with a done flag"):
        ExpertData.load(path, allow_pickle=True)


@dataclasses.dataclass
class _SpecOnly:
    """An env as ``load`` sees it: spaces to check against and a spec with the time limit."""

    max_episode_steps: int

    @property
    def spec(self) -> Any:
        return dataclasses.make_dataclass("Spec", ["max_episode_steps"])(self.max_episode_steps)

    @property
    def observation_space(self) -> spaces.Space:
        return spaces.Box(-np.inf, np.inf, (2,))

    @property
    def action_space(self) -> spaces.Space:
        return spaces.Discrete(3)


def test_from_trajectories_reads_time_limit_cuts_from_the_infos() -> None:
    # imitation marks every complete episode terminal; SB3's last info says whether the time limit cut it.
    rng = np.random.default_rng(0)
    infos = [[{}] * 3 + [{"TimeLimit.truncated": cut}] for cut in (True, False)]
    trajs = [Trajectory(rng.standard_normal((5, 3)), rng.integers(0, 2, 4), info, True) for info in infos]
    data = ExpertData.from_trajectories(trajs)
    np.testing.assert_array_equal(np.flatnonzero(data.truncated), [3])
    np.testing.assert_array_equal(np.flatnonzero(data.terminated), [7])
    # Without infos: the time limit decides (4 steps = the limit: a cut); without either, an error.
    bare = [dataclasses.replace(traj, infos=None) for traj in trajs]
    bare[1] = Trajectory(rng.standard_normal((3, 3)), rng.integers(0, 2, 2), None, True)
    data = ExpertData.from_trajectories(bare, max_episode_steps=4)
    np.testing.assert_array_equal(np.flatnonzero(data.truncated), [3])
    np.testing.assert_array_equal(np.flatnonzero(data.terminated), [5])
    with pytest.raises(ValueError, match=r"2 trajectories \(0, 1\) end with terminal=True and no 'TimeLimit.truncated'"):
        ExpertData.from_trajectories(bare)
    with pytest.raises(ValueError, match="unknown_ends"):
        ExpertData.from_trajectories(bare, unknown_ends="maybe")


@pytest.mark.parametrize("suffix", [".pkl", ".npy"])
def test_authors_round_trip(native_file: Path, tmp_path: Path, suffix: str) -> None:
    # Truncations in the reference file are not all at one time limit, so use a file where they are.
    data = ExpertData.load(
        write_native(tmp_path / "limit.npz", reference_arrays((7, 3, 9, 10), ("terminated",) * 3 + ("truncated",)))
    )
    d = data.to_authors_dict()
    assert d["lengths"] == [7, 3, 9, 10] and d["dones"][3][-1]
    path = tmp_path / f"authors{suffix}"
    if suffix == ".pkl":
        with open(path, "wb") as file:
            pickle.dump(d, file)
    else:
        np.save(path, np.array(d, dtype=object), allow_pickle=True)
    back = ExpertData.load(path, allow_pickle=True, max_episode_steps=10)
    upper = path.with_name(path.name.upper())  # "AUTHORS.NPY": read by the same reader as its lower-case name
    upper.write_bytes(path.read_bytes())
    assert len(ExpertData.load(upper, allow_pickle=True, max_episode_steps=10)) == len(back)
    # The authors' format has no metadata, and its rewards are stored as float64 here.
    assert back.rews is not None and data.rews is not None
    np.testing.assert_allclose(back.rews, data.rews)
    back = dataclasses.replace(back, rews=back.rews.astype(data.rews.dtype), metadata=data.metadata)
    assert_same(back, data)
    sub = ExpertData.load(path, allow_pickle=True, max_episode_steps=10, n_trajectories=2, subsample=2, seed=0)
    assert sub.n_trajectories == 2


# ----------------------------------------------------------------------------- errors


def _mutated(**changes: Any) -> Callable[[dict[str, Any]], None]:
    def mutate(arrays: dict[str, Any]) -> None:
        for key, value in changes.items():
            arrays[key] = value(arrays) if callable(value) else value

    return mutate


def _nan_at(key: str, row: int) -> Callable[[dict[str, Any]], np.ndarray]:
    def make(arrays: dict[str, Any]) -> np.ndarray:
        arr = np.array(arrays[key], dtype=np.float32)
        arr[row] = np.nan if key != "next_obs" else np.inf
        return arr

    return make


def _drop_last(arrays: dict[str, Any]) -> None:
    for key in ("obs", "acts", "next_obs", "rews", "terminated", "truncated"):
        arrays[key] = arrays[key][:-1]


def _empty(arrays: dict[str, Any]) -> None:
    for key in ("obs", "acts", "next_obs", "rews", "terminated", "truncated"):
        arrays[key] = arrays[key][:0]


IDS = np.repeat(np.arange(5), LENGTHS)

BAD_FILES = {
    "missing next_obs": (_mutated(next_obs=None), "field 'next_obs': missing key"),
    "missing truncated": (_mutated(truncated=None), "field 'truncated': missing key"),
    "acts too short": (_mutated(acts=lambda a: a["acts"][:-1]), "field 'acts': has 29 entries, expected 30"),
    "rews too long": (_mutated(rews=np.zeros(31)), "field 'rews': has 31 entries, expected 30"),
    "next_obs too short": (_mutated(next_obs=lambda a: a["next_obs"][:-2]), "field 'next_obs': has 28 entries"),
    "truncated too short": (_mutated(truncated=lambda a: a["truncated"][1:]), "field 'truncated'"),
    "terminated 2-D": (_mutated(terminated=lambda a: a["terminated"][:, None]), "field 'terminated': must be 1-D"),
    "rews 2-D": (_mutated(rews=np.zeros((30, 1))), "field 'rews': must be 1-D"),
    "next_obs rank": (_mutated(next_obs=lambda a: a["next_obs"][:, :, None]), "field 'next_obs': rows have shape"),
    "obs NaN": (_mutated(obs=_nan_at("obs", 4)), "field 'obs': holds non-finite values .* row 4"),
    "next_obs inf": (_mutated(next_obs=_nan_at("next_obs", 9)), "field 'next_obs': holds non-finite values .* row 9"),
    "rews NaN": (_mutated(rews=_nan_at("rews", 2)), "field 'rews': holds non-finite"),
    "acts NaN": (_mutated(acts=_nan_at("acts", 0)), "field 'acts': holds non-finite"),
    "empty": (_empty, "empty"),
    "incomplete last trajectory": (_drop_last, "incomplete last trajectory"),
    "terminated 2": (_mutated(terminated=lambda a: a["terminated"].astype(int) * 2), "field 'terminated': must be bool"),
    "truncated float": (_mutated(truncated=lambda a: a["truncated"].astype(float)), "field 'truncated': must be bool"),
    "string obs": (_mutated(obs=np.array(["a"] * 30)), "field 'obs': must hold numbers"),
    "ids decreasing": (_mutated(trajectory_ids=IDS[::-1].copy()), "field 'trajectory_ids': must start at 0"),
    "ids back": (_mutated(trajectory_ids=np.where(IDS == 4, 1, IDS)), "field 'trajectory_ids': must be non-decreasing"),
    "ids jump": (_mutated(trajectory_ids=np.where(IDS > 2, IDS + 1, IDS)), "field 'trajectory_ids': must be non-decreasing"),
    "ids float": (_mutated(trajectory_ids=IDS.astype(float)), "field 'trajectory_ids': must be integers"),
    "ids too short": (_mutated(trajectory_ids=IDS[:-1]), "field 'trajectory_ids': has 29 entries"),
    "ids merge trajectories": (
        _mutated(trajectory_ids=np.minimum(IDS, 3)),
        "field 'terminated': row 23 ends trajectory 3 but is not its last row",
    ),
    "lengths below rows": (
        _mutated(trajectory_ids=IDS, episode_lengths=np.array([7, 3, 9, 4, 6])),
        "field 'episode_lengths': trajectory 2 has 10 rows",
    ),
    "lengths count": (_mutated(trajectory_ids=IDS, episode_lengths=np.array(LENGTHS[:4])), "field 'episode_lengths'"),
    "lengths without ids": (_mutated(episode_lengths=np.array([7, 3, 10, 4, 7])), "field 'episode_lengths'"),
    "end flag mid-trajectory": (
        _mutated(trajectory_ids=IDS, episode_lengths=np.array(LENGTHS), terminated=lambda a: np.roll(a["terminated"], -1)),
        "field 'terminated'",
    ),
    "returns count": (_mutated(episode_returns=np.zeros(4)), "field 'episode_returns': has 4 entries, expected 5"),
    "returns NaN": (_mutated(episode_returns=np.array([0, 1, np.nan, 2, 3])), "field 'episode_returns': holds non-finite"),
    "unknown key": (_mutated(rewards=np.zeros(30)), "unknown key 'rewards'"),
    "numeric 0-d key": (_mutated(gamma=np.array(0.99)), "unknown key 'gamma'"),
    "obs and obs.x": (_mutated(**{"obs.x": np.zeros((30, 1))}), "field 'obs': the file has both"),
    "dict keys differ": (
        _mutated(obs=None, next_obs=None, **{"obs.a": np.zeros((30, 1)), "next_obs.b": np.zeros((30, 1))}),
        "field 'next_obs': has the keys",
    ),
    "metadata key invalid": (_mutated(**{"bad key": np.array("x")}), "field 'metadata': invalid key"),
    "object array": (_mutated(acts=np.array([None] * 30, dtype=object)), "cannot read"),
}


@pytest.mark.parametrize("mutate, message", list(BAD_FILES.values()), ids=list(BAD_FILES))
def test_bad_file(tmp_path: Path, mutate: Callable[[dict[str, Any]], None], message: str) -> None:
    arrays: dict[str, Any] = reference_arrays()
    mutate(arrays)
    if any(isinstance(v, np.ndarray) and v.dtype == object for v in arrays.values()):
        np.savez_compressed(tmp_path / "bad.npz", **{k: v for k, v in arrays.items() if v is not None})
    else:
        write_native(tmp_path / "bad.npz", arrays)
    with pytest.raises(ValueError, match=message) as info:
        ExpertData.load(tmp_path / "bad.npz")
    assert str(info.value).startswith(str(tmp_path / "bad.npz"))


def test_corrupt_files(native_file: Path, tmp_path: Path) -> None:
    content = native_file.read_bytes()
    for name, data in [
        ("half.npz", content[: len(content) // 2]),
        ("garbage.npz", b"not a zip file at all"),
        ("empty.npz", b""),
    ]:
        (tmp_path / name).write_bytes(data)
        with pytest.raises(ValueError, match="cannot read") as info:
            ExpertData.load(tmp_path / name)
        assert str(tmp_path / name) in str(info.value)
    # A zip whose member is damaged (bytes flipped in the middle) must not load either.
    damaged = bytearray(content)
    damaged[len(content) // 3 : len(content) // 3 + 16] = bytes(16)
    (tmp_path / "damaged.npz").write_bytes(bytes(damaged))
    with pytest.raises(ValueError, match=r"damaged\.npz"):
        ExpertData.load(tmp_path / "damaged.npz")
    np.save(tmp_path / "plain.npy", np.zeros(3))
    (tmp_path / "plain.npy").rename(tmp_path / "plain.npz")
    with pytest.raises(ValueError, match=r"plain\.npz"):
        ExpertData.load(tmp_path / "plain.npz")


def test_file_and_argument_errors(native_file: Path, tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match=r"missing\.npz"):
        ExpertData.load(tmp_path / "missing.npz")
    (tmp_path / "data.h5").write_bytes(b"")
    with pytest.raises(ValueError, match=r"data\.h5: unknown suffix '\.h5'"):
        ExpertData.load(tmp_path / "data.h5")
    with open(tmp_path / "authors.pkl", "wb") as file:
        pickle.dump(authors_dict(), file)
    with pytest.raises(ValueError, match=r"authors\.pkl: is a pickle, and unpickling executes code on load"):
        ExpertData.load(tmp_path / "authors.pkl")
    path = str(native_file)
    cases: list[tuple[dict[str, Any], str]] = [
        ({"n_trajectories": 6}, "asked for 6 trajectories but the data hold only 5"),
        ({"n_trajectories": 0}, "'n_trajectories' must be >= 1"),
        ({"n_trajectories": 1.5}, "'n_trajectories' must be an int"),
        ({"subsample": 0}, "'subsample' must be >= 1"),
        ({"subsample": -2}, "'subsample' must be >= 1"),
        ({"subsample": 1.5}, "'subsample' must be an int"),
        ({"subsample": True}, "'subsample' must be an int"),
    ]
    for kwargs, message in cases:
        with pytest.raises(ValueError, match=message) as info:
            ExpertData.load(native_file, **kwargs)
        assert str(info.value).startswith(path)


def test_authors_errors(tmp_path: Path) -> None:
    def load(d: Any) -> ExpertData:
        path = tmp_path / "a.pkl"
        with open(path, "wb") as file:
            pickle.dump(d, file)
        return ExpertData.load(path, allow_pickle=True, max_episode_steps=5)

    d = authors_dict()
    del d["next_states"]
    with pytest.raises(ValueError, match=r"a\.pkl: field 'next_states': missing key"):
        load(d)
    d = authors_dict()
    d["lengths"] = [3, 5, 4]
    with pytest.raises(ValueError, match="field 'states': trajectory 2 has 5 rows, but its length is 4"):
        load(d)
    d = authors_dict()
    d["actions"] = d["actions"][:2]
    with pytest.raises(ValueError, match="field 'actions': has 2 trajectories"):
        load(d)
    d = authors_dict()
    d["dones"][1][2] = True
    with pytest.raises(ValueError, match=r"field 'dones': trajectory 1 has a done flag before its last row .*one per life"):
        load(d)
    d = authors_dict()
    d["dones"][1][2] = 0.5
    with pytest.raises(ValueError, match="field 'dones': must be 0 or 1"):
        load(d)
    with pytest.raises(ValueError, match=r"a\.pkl: the authors' format is a dict"):
        load([1, 2])
    (tmp_path / "cut.pkl").write_bytes(pickle.dumps(authors_dict())[:50])
    with pytest.raises(ValueError, match=r"cut\.pkl: cannot unpickle"):
        ExpertData.load(tmp_path / "cut.pkl", allow_pickle=True)
    with pytest.raises(ValueError, match="subsampled"):
        ExpertData.from_authors_dict(authors_dict(), max_episode_steps=5).subsample(2).to_authors_dict()


def test_trajectory_errors() -> None:
    good = Trajectory(np.zeros((3, 2)), np.zeros(2), None, True, np.zeros(2))
    with pytest.raises(ValueError, match="mine: field 'obs': trajectory 1 has 3 observations, expected len"):
        ExpertData.from_trajectories([good, Trajectory(np.zeros((3, 2)), np.zeros(3), None, True, np.zeros(3))], source="mine")
    with pytest.raises(ValueError, match="field 'rews': trajectory 1 differs"):
        ExpertData.from_trajectories([good, dataclasses.replace(good, rews=None)])
    with pytest.raises(ValueError, match="field 'acts': trajectory 0 has no transitions"):
        ExpertData.from_trajectories([Trajectory(np.zeros((1, 2)), np.zeros(0), None, True)])
    with pytest.raises(ValueError, match="empty"):
        ExpertData.from_trajectories([])
    with pytest.raises(ValueError, match="field 'obs': trajectories with different shapes"):
        ExpertData.from_trajectories(
            [good, Trajectory(np.zeros((3, 5)), np.zeros(2), None, True, np.zeros(2))], unknown_ends="terminated"
        )


# ------------------------------------------------------------------------ env spaces

SPACE_CASES: dict[str, tuple[spaces.Space, spaces.Space, Callable[[dict[str, Any]], None], str | None]] = {
    "fits": (spaces.Box(-np.inf, np.inf, (3,)), spaces.Discrete(2), lambda a: None, None),
    "obs shape": (spaces.Box(-1, 1, (4,)), spaces.Discrete(2), lambda a: None, "field 'obs': rows have shape"),
    "discrete out of range": (
        spaces.Box(-np.inf, np.inf, (3,)),
        spaces.Discrete(2),
        _mutated(acts=lambda a: a["acts"] * 2),
        "field 'acts': .* out of the range",
    ),
    "discrete float acts": (
        spaces.Box(-np.inf, np.inf, (3,)),
        spaces.Discrete(2),
        _mutated(acts=lambda a: a["acts"].astype(np.float32)),
        "field 'acts': has dtype float32",
    ),
    "box action out of bounds": (
        spaces.Box(-np.inf, np.inf, (3,)),
        spaces.Box(-2, 2, (1,)),
        _mutated(acts=lambda a: np.where(a["acts"][:, None] > 0, 2.5, -1.0)),
        "field 'acts': 15 rows are outside the bounds",
    ),
    "box action within tolerance": (
        spaces.Box(-np.inf, np.inf, (3,)),
        spaces.Box(-2, 2, (1,)),
        _mutated(acts=lambda a: np.where(a["acts"][:, None] > 0, 2.00001, -2.00001).astype(np.float32)),
        None,
    ),
    "box action shape": (spaces.Box(-np.inf, np.inf, (3,)), spaces.Box(-2, 2, (2,)), lambda a: None, "field 'acts'"),
    "dict space": (
        spaces.Dict({"a": spaces.Box(-1, 1, (3,))}),
        spaces.Discrete(2),
        lambda a: None,
        "field 'obs': is a single array but the space is a Dict",
    ),
}


@pytest.mark.parametrize("obs_space, act_space, mutate, message", list(SPACE_CASES.values()), ids=list(SPACE_CASES))
def test_env_spaces(
    tmp_path: Path,
    obs_space: spaces.Space,
    act_space: spaces.Space,
    mutate: Callable[[dict[str, Any]], None],
    message: str | None,
) -> None:
    arrays: dict[str, Any] = reference_arrays()
    mutate(arrays)
    path = write_native(tmp_path / "e.npz", arrays)

    @dataclasses.dataclass
    class Env:  # load only reads the two spaces
        observation_space: spaces.Space
        action_space: spaces.Space

    env: Any = Env(obs_space, act_space)
    if message is None:
        ExpertData.load(path, env=env)
    else:
        with pytest.raises(ValueError, match=message) as info:
            ExpertData.load(path, env=env)
        assert str(info.value).startswith(f"{path}: does not fit the env")


def test_dict_space_keys() -> None:
    obs: Observations = {"a": np.zeros((2, 3)), "b": np.zeros((2,), dtype=np.int64)}
    data = ExpertData.from_transitions(obs, np.zeros(2, dtype=np.int64), obs, [0, 1], [0, 0])
    box = spaces.Box(-1, 1, (3,))
    data.check_spaces(spaces.Dict({"a": box, "b": spaces.Discrete(3)}), spaces.Discrete(2))
    with pytest.raises(ValueError, match=r"src: does not fit the env: field 'obs': has the keys \['a', 'b'\]"):
        data.check_spaces(spaces.Dict({"a": box, "c": spaces.Discrete(3)}), spaces.Discrete(2), source="src")
    with pytest.raises(ValueError, match="field 'obs': is a dict"):
        data.check_spaces(box, spaces.Discrete(2))
    with pytest.raises(ValueError, match=r"field 'obs\.b': rows have shape"):
        data.check_spaces(spaces.Dict({"a": box, "b": spaces.MultiDiscrete([2, 2])}), spaces.Discrete(2))
