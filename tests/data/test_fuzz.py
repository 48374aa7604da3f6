"""Property-based tests of demo files: whatever is built or read, it is valid ``ExpertData`` or a ``ValueError``.

Random shapes, dtypes, non-finite values and boundaries for the constructor and the npz reader, and files cut short,
overwritten with noise or with single bytes changed for the loaders. Nothing else may escape (no ``KeyError``,
``TypeError``, ``zipfile.BadZipFile``, ...), and nothing may hang: every example has a deadline.
"""

from __future__ import annotations

import contextlib
import io
import pickle
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from sb3_iq.data import ExpertData
from sb3_iq.data.io import from_npz_dict
from tests.data.expert_data_helpers import reference_arrays

FUZZ = settings(
    max_examples=150, deadline=2000, suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture]
)

DTYPES = st.sampled_from(
    [np.bool_, np.int8, np.int64, np.uint8, np.uint32, np.float16, np.float32, np.float64, np.complex64, np.str_, np.object_]
)


@st.composite
def arrays(draw: Any, rows: int | None = None) -> np.ndarray:
    """An array of a random dtype and shape (``rows`` rows when given), with NaN, inf and extreme values allowed."""
    dtype = np.dtype(draw(DTYPES))
    n = draw(st.integers(0, 6)) if rows is None else rows
    tail = draw(hnp.array_shapes(min_dims=0, max_dims=2, min_side=0, max_side=3))
    shape = (n, *tail) if draw(st.booleans()) or rows is not None else tail
    if dtype.kind == "O":
        return np.array(
            [draw(st.one_of(st.none(), st.integers(), st.text(max_size=2)))] * int(np.prod(shape)), dtype=object
        ).reshape(shape)
    if dtype.kind == "U":
        return np.full(shape, draw(st.text(max_size=3)), dtype=dtype)
    return draw(hnp.arrays(dtype, shape))


@st.composite
def valid_fields(draw: Any) -> dict[str, Any]:
    """The fields of valid data: whole trajectories, consistent flags, ids, lengths and returns."""
    lengths = draw(st.lists(st.integers(1, 4), min_size=1, max_size=4))
    n = sum(lengths)
    obs_shape = draw(hnp.array_shapes(min_dims=0, max_dims=2, min_side=1, max_side=3))
    obs_dtype = draw(st.sampled_from([np.float32, np.float64, np.int64, np.uint8]))
    values = st.floats(-1e6, 1e6, width=32) if np.dtype(obs_dtype).kind == "f" else st.integers(0, 255)
    obs = draw(hnp.arrays(obs_dtype, (n, *obs_shape), elements=values))
    next_obs = draw(hnp.arrays(obs_dtype, (n, *obs_shape), elements=values))
    ends = np.cumsum(lengths) - 1
    terminated = np.zeros(n, dtype=bool)
    truncated = np.zeros(n, dtype=bool)
    for last in ends:
        kind = draw(st.sampled_from(["terminated", "truncated", "both"]))
        terminated[last] = kind != "truncated"
        truncated[last] = kind != "terminated"
    rews = draw(hnp.arrays(np.float32, n, elements=st.floats(-10, 10, width=32)))
    ids = np.repeat(np.arange(len(lengths)), lengths)
    return dict(
        obs=obs,
        acts=draw(hnp.arrays(np.int64, n, elements=st.integers(0, 3))),
        next_obs=next_obs,
        terminated=terminated,
        truncated=truncated,
        rews=rews,
        trajectory_ids=ids,
        episode_returns=np.bincount(ids, weights=rews.astype(np.float64)),
        episode_lengths=np.array(lengths, dtype=np.int64),
        metadata={"env_id": "Toy-v0"},
    )


NAMES = ("obs", "acts", "next_obs", "terminated", "truncated", "rews", "trajectory_ids", "episode_returns", "episode_lengths")


@st.composite
def field_sets(draw: Any) -> dict[str, Any]:
    """Valid fields with up to two things changed: a dtype, a length, a value (NaN, inf, out of range), a field."""
    fields = draw(valid_fields())
    for _ in range(draw(st.integers(0, 2))):
        name = draw(st.sampled_from(NAMES))
        value = fields[name]
        change = draw(st.sampled_from(["dtype", "length", "value", "random", "none", "dict", "metadata"]))
        if change == "dtype" and value is not None:
            # (str or object values that have no numeric form leave the field as it is)
            with contextlib.suppress(TypeError, ValueError):
                fields[name] = np.asarray(value).astype(np.dtype(draw(DTYPES)))
        elif change == "length" and value is not None and np.ndim(value) >= 1:
            fields[name] = np.asarray(value)[:-1] if draw(st.booleans()) else np.concatenate([value, value[-1:]])
        elif change == "value" and value is not None and np.asarray(value).size:
            kind = np.asarray(value).dtype.kind
            arr = np.array(value, dtype=np.float64 if kind in "fbu" else np.asarray(value).dtype)
            flat = arr.reshape(-1)
            flat[draw(st.integers(0, flat.size - 1))] = draw(
                st.sampled_from([np.nan, np.inf, -np.inf, -1, 2, 10**6])
                if arr.dtype.kind == "f"
                else st.sampled_from([-1, 2, 99])
            )
            fields[name] = arr
        elif change == "random":
            fields[name] = draw(arrays())
        elif change == "none":
            fields[name] = None
        elif change == "dict" and name in ("obs", "next_obs"):
            fields[name] = {"a": value} if draw(st.booleans()) else {"a": value, "b": draw(arrays())}
        elif change == "metadata":
            fields["metadata"] = draw(st.dictionaries(st.text(max_size=4), st.one_of(st.text(max_size=3), st.integers())))
    return fields


def check(data: ExpertData) -> None:
    """What any ExpertData that was built must satisfy."""
    n = len(data)
    assert n >= 1 and data.trajectory_ids.shape == (n,) and data.episode_lengths.shape == (data.n_trajectories,)
    assert np.all(data.rows_per_trajectory <= data.episode_lengths)
    for name in ("terminated", "truncated", "trajectory_ids", "episode_lengths"):
        assert not getattr(data, name).flags.writeable, name
    assert data.has_actions == (data.acts is not None)  # demos of states alone have no actions
    if data.acts is not None:
        assert not data.acts.flags.writeable and len(data.acts) == n
        if data.acts.dtype.kind == "f":
            assert np.isfinite(data.acts).all()


@FUZZ
@given(fields=field_sets())
def test_the_constructor_builds_valid_data_or_raises_value_error(fields):
    try:
        data = ExpertData(**fields)
    except ValueError:
        return
    check(data)


@FUZZ
@given(fields=field_sets())
def test_from_transitions_builds_valid_data_or_raises_value_error(fields):
    try:
        data = ExpertData.from_transitions(
            fields["obs"], fields["acts"], fields["next_obs"], fields["terminated"], fields["truncated"], fields["rews"]
        )
    except ValueError:
        return
    check(data)


def as_npz_arrays(fields: dict[str, Any]) -> dict[str, Any]:
    """The keys and arrays a native file of these fields holds (dict observations as ``obs.<key>``)."""
    out: dict[str, Any] = {}
    for name, value in fields.items():
        if name == "metadata":
            out.update({key: np.array(text) for key, text in value.items() if isinstance(key, str)})
        elif isinstance(value, dict):
            out.update({f"{name}.{key}": sub for key, sub in value.items()})
        elif value is not None:
            out[name] = np.asarray(value)
    return out


@FUZZ
@given(
    fields=field_sets(),
    drop=st.lists(st.sampled_from(NAMES), max_size=2),
    extra=st.dictionaries(st.text(max_size=5), arrays(), max_size=2),
)
def test_reading_npz_arrays_gives_valid_data_or_value_error(fields, drop, extra):
    arrays = as_npz_arrays(fields)
    for name in drop:
        arrays.pop(name, None)
    arrays.update(extra)
    try:
        data = from_npz_dict(arrays)
    except ValueError:
        return
    check(data)


def _valid_file_bytes() -> bytes:
    buffer = io.BytesIO()
    np.savez_compressed(buffer, **reference_arrays())
    return buffer.getvalue()


VALID = _valid_file_bytes()


@FUZZ
@given(
    cut=st.integers(0, len(VALID)), flips=st.lists(st.tuples(st.integers(0, len(VALID) - 1), st.integers(0, 255)), max_size=4)
)
def test_damaged_npz_files_load_or_raise_value_error(cut, flips, tmp_path_factory):
    damaged = bytearray(VALID[:cut])
    for position, value in flips:
        if position < len(damaged):
            damaged[position] = value
    path = tmp_path_factory.mktemp("fuzz") / "demo.npz"
    path.write_bytes(bytes(damaged))
    try:
        data = ExpertData.load(path)
    except ValueError:
        return
    check(data)


@FUZZ
@given(noise=st.binary(max_size=2000), suffix=st.sampled_from([".npz", ".pkl", ".npy"]))
def test_noise_files_raise_value_error(noise, suffix, tmp_path_factory):
    path = tmp_path_factory.mktemp("fuzz") / f"noise{suffix}"
    path.write_bytes(noise)
    with pytest.raises(ValueError):
        ExpertData.load(path, allow_pickle=True, unknown_ends="terminated")


@FUZZ
@given(
    lengths=st.lists(st.integers(-1, 4), min_size=0, max_size=4),
    done_values=st.lists(st.sampled_from([0, 1, 0.5, True, False, 2]), min_size=1, max_size=4),
    time_limit=st.one_of(st.none(), st.integers(0, 5)),
)
def test_authors_dicts_convert_or_raise_value_error(lengths, done_values, time_limit):
    d = {
        "states": [[np.zeros(2)] * max(n, 0) for n in lengths],
        "next_states": [np.zeros((max(n, 0), 2)) for n in lengths],
        "actions": [[0] * max(n, 0) for n in lengths],
        "dones": [[done_values[i % len(done_values)]] * max(n, 0) for i, n in enumerate(lengths)],
        "lengths": lengths,
    }
    try:
        data = ExpertData.from_authors_dict(d, max_episode_steps=time_limit, unknown_ends="raise")
    except ValueError:
        return
    check(data)


def test_a_pickle_of_something_else_is_a_value_error(tmp_path: Path):
    (tmp_path / "list.pkl").write_bytes(pickle.dumps([1, 2, 3]))
    with pytest.raises(ValueError, match="the authors' format is a dict"):
        ExpertData.load(tmp_path / "list.pkl", allow_pickle=True)
    with zipfile.ZipFile(tmp_path / "other.npz", "w") as archive:
        archive.writestr("readme.txt", "not an array")
    with pytest.raises(ValueError):
        ExpertData.load(tmp_path / "other.npz")
