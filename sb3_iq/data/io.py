"""File formats of :class:`~sb3_iq.data.types.ExpertData`.

* the native ``.npz`` format (see ``docs/data_format.md``): :func:`save`, :func:`load_npz`;
* ``imitation``-style trajectories: :func:`from_trajectories`;
* the IQ-Learn authors' dict format (a pickle, ``.pkl``, or a ``.npy`` holding a pickled dict):
  :func:`from_authors_dict`, :func:`to_authors_dict`, :func:`load_authors_file`;
* :func:`load`, which dispatches on the file suffix, selects trajectories, subsamples and checks spaces.

Every reader validates the whole file before returning anything; problems raise ``ValueError`` with a
message that starts with the file (or source) and names the field.
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import os
import pickle
import pickletools
from collections.abc import Iterable, Iterator, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from sb3_iq.common.files import atomic_write
from sb3_iq.data.types import (
    DATA_FIELDS,
    ExpertData,
    Observations,
    as_bool_array,
    episode_returns_from_rews,
    map_obs,
    stack_obs,
    trajectory_ids_from_ends,
)

if TYPE_CHECKING:
    import gymnasium as gym
    from stable_baselines3.common.vec_env import VecEnv

#: Suffix of the native format.
NATIVE_SUFFIX = ".npz"
#: Suffixes read as the IQ-Learn authors' dict format (pickled: only with ``allow_pickle=True``).
PICKLE_SUFFIXES = (".pkl", ".pickle", ".npy")

_OBS_FIELDS = ("obs", "next_obs")
_WHY = "truncated, corrupt, or holding object arrays?"
_REQUIRED_KEYS = ("terminated", "truncated")
# A file without "acts" holds states alone (state-only imitation).
_OPTIONAL_KEYS = ("acts", "rews", "trajectory_ids", "episode_returns", "episode_lengths")


@contextlib.contextmanager
def _source(source: str) -> Iterator[None]:
    """Prefix the message of any ``ValueError`` raised inside with ``source``."""
    try:
        yield
    except ValueError as err:
        raise ValueError(f"{source}: {err}") from err


# ------------------------------------------------------------------ native .npz


def to_npz_dict(data: ExpertData) -> dict[str, np.ndarray]:
    """The arrays of the native format, keyed as in the file.

    :param data: the data to write.
    :return: key -> array, as passed to ``np.savez_compressed``.
    """
    arrays: dict[str, np.ndarray] = {}
    for field in _OBS_FIELDS:
        value = getattr(data, field)
        if isinstance(value, dict):
            for key, arr in value.items():
                arrays[f"{field}.{key}"] = arr
        else:
            arrays[field] = value
    if data.acts is not None:
        arrays["acts"] = data.acts
    arrays["terminated"] = data.terminated
    arrays["truncated"] = data.truncated
    if data.rews is not None:
        arrays["rews"] = data.rews
    arrays["trajectory_ids"] = data.trajectory_ids
    arrays["episode_lengths"] = data.episode_lengths
    if data.episode_returns is not None:
        arrays["episode_returns"] = data.episode_returns
    for key, value in data.metadata.items():
        arrays[key] = np.array(value)
    return arrays


def save(data: ExpertData, path: str | os.PathLike[str]) -> None:
    """Write ``data`` in the native format, atomically.

    The archive is written to a temporary file in the destination directory (created if needed), flushed to
    disk and moved over ``path`` with ``os.replace``: ``path`` is either the old file or the complete new one.
    ``trajectory_ids``, ``episode_lengths`` and (if known) ``episode_returns`` are always written, so that
    subsampled data load back unchanged.

    :param data: the data to write.
    :param path: destination, ending in ``.npz``.
    """
    path = Path(path)
    if path.suffix != NATIVE_SUFFIX:
        raise ValueError(f"{path}: the native format is written to a '{NATIVE_SUFFIX}' file, got suffix {path.suffix!r}")
    arrays = to_npz_dict(data)
    with atomic_write(path) as file:
        np.savez_compressed(file, **arrays)  # type: ignore[arg-type]  # (the stubs type **kwds like allow_pickle)


def _read_npz(path: Path) -> dict[str, np.ndarray]:
    """Read every array of an ``.npz`` archive (so that corruption shows up now), without pickle."""
    try:
        loaded = np.load(path, allow_pickle=False)
    except FileNotFoundError:
        raise
    except Exception as err:
        raise ValueError(f"{path}: cannot read the file as an .npz archive without pickle ({_WHY}): {err!r}") from err
    if not isinstance(loaded, np.lib.npyio.NpzFile):
        raise ValueError(f"{path}: is not an .npz archive (np.load gave a {type(loaded).__name__})")
    try:
        with loaded:
            return {key: loaded[key] for key in loaded.files}
    except Exception as err:
        raise ValueError(f"{path}: cannot read the file as an .npz archive without pickle ({_WHY}): {err!r}") from err


def _obs_from_arrays(arrays: dict[str, np.ndarray], field: str) -> Observations:
    """Take the field ``field`` (``obs`` or ``next_obs``) out of ``arrays``: one key, or ``<field>.<name>`` keys."""
    prefix = f"{field}."
    sub_keys = [key for key in arrays if key.startswith(prefix)]
    if field in arrays and sub_keys:
        raise ValueError(f"field '{field}': the file has both the key '{field}' and dict keys {sub_keys}")
    if field in arrays:
        return arrays.pop(field)
    if sub_keys:
        return {key[len(prefix) :]: arrays.pop(key) for key in sub_keys}
    raise ValueError(f"field '{field}': missing key '{field}' (or '{field}.<name>' keys for dict observations)")


def from_npz_dict(arrays: Mapping[str, np.ndarray]) -> ExpertData:
    """Build data from the arrays of a native file (the schema of ``docs/data_format.md``).

    :param arrays: key -> array, as read from the file.
    :return: the data.
    """
    arrays = dict(arrays)
    obs = _obs_from_arrays(arrays, "obs")
    next_obs = _obs_from_arrays(arrays, "next_obs")
    fields: dict[str, Any] = {}
    for key in _REQUIRED_KEYS:
        if key not in arrays:
            raise ValueError(f"field '{key}': missing key '{key}' (keys present: {sorted(arrays)})")
        fields[key] = arrays.pop(key)
    for key in _OPTIONAL_KEYS:
        fields[key] = arrays.pop(key, None)
    metadata: dict[str, str] = {}
    for key, value in arrays.items():
        if value.ndim == 0 and value.dtype.kind in "US":
            metadata[key] = value.item().decode("utf-8") if value.dtype.kind == "S" else str(value.item())
        else:
            raise ValueError(
                f"unknown key '{key}' (shape {value.shape}, dtype {value.dtype}): only 0-d strings (metadata) may be "
                f"added to the data keys {list(DATA_FIELDS)}"
            )

    if fields["trajectory_ids"] is None:
        ids, lengths = trajectory_ids_from_ends(fields["terminated"], fields["truncated"])
        if fields["episode_lengths"] is not None:
            given = np.asarray(fields["episode_lengths"])
            if given.shape != lengths.shape or not np.array_equal(given, lengths):
                raise ValueError(
                    "field 'episode_lengths': without 'trajectory_ids' the trajectories are whole, and their lengths "
                    f"from the end flags {lengths.tolist()[:10]}... differ from the stored {given.tolist()[:10]}..."
                )
        fields["trajectory_ids"] = ids
        fields["episode_lengths"] = lengths
    elif fields["episode_lengths"] is None:
        ids = np.asarray(fields["trajectory_ids"])
        if ids.ndim == 1 and ids.dtype.kind in "iu" and ids.size and ids.min() >= 0:
            fields["episode_lengths"] = np.bincount(ids)  # every trajectory whole
        else:
            fields["episode_lengths"] = np.zeros(0, dtype=np.int64)  # the constructor reports the bad ids
    data = ExpertData(obs=obs, next_obs=next_obs, metadata=metadata, **fields)
    if (
        data.episode_returns is None
        and data.rews is not None
        and np.array_equal(data.rows_per_trajectory, data.episode_lengths)
    ):
        # Whole trajectories: their returns are known.
        returns = episode_returns_from_rews(data.rews, data.trajectory_ids, data.n_trajectories)
        data = dataclasses.replace(data, episode_returns=returns)
    return data


def load_npz(path: str | os.PathLike[str]) -> ExpertData:
    """Read a native ``.npz`` file (``np.load(path, allow_pickle=False)``), validated as a whole.

    :param path: the file.
    :return: the data.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no such file: {path}")
    arrays = _read_npz(path)
    with _source(str(path)):
        return from_npz_dict(arrays)


# ------------------------------------------------------------ imitation trajectories

#: What a reader does with an episode end it cannot tell apart: a ``done`` with no sign of whether the env terminated
#: or a time limit cut the episode (imitation trajectories without infos, the authors' pickles without a time limit).
UNKNOWN_ENDS = ("raise", "terminated", "truncated")


def _check_unknown_ends(unknown_ends: str) -> None:
    if unknown_ends not in UNKNOWN_ENDS:
        raise ValueError(f"argument 'unknown_ends' must be one of {UNKNOWN_ENDS}, got {unknown_ends!r}")


def _unknown_ends_error(how: str, trajectories: list[int]) -> ValueError:
    shown = ", ".join(map(str, trajectories[:5])) + (", ..." if len(trajectories) > 5 else "")
    return ValueError(
        f"{len(trajectories)} trajectories ({shown}) end {how}, which a time-limit cut and a true termination both "
        "give, and treating a cut as terminal sets V(s') = 0 where the episode went on. Pass max_episode_steps=<the "
        "env's time limit> (or env=), keep the infos, or say what the ends are with unknown_ends='terminated' (an env "
        "without a time limit) or unknown_ends='truncated'"
    )


def _traj_obs(value: Any) -> Any:
    """The observations of an imitation trajectory: an array, a dict, or an ``imitation`` ``DictObs``."""
    if isinstance(value, Mapping):
        return value
    for attr in ("_d", "d"):
        inner = getattr(value, attr, None)
        if isinstance(inner, Mapping):
            return inner
    return value


def _truncated_by_infos(traj: Any) -> bool | None:
    """``TimeLimit.truncated`` of a trajectory's last info (SB3's VecEnvs set it at every episode end), if present."""
    infos = getattr(traj, "infos", None)
    if infos is None or len(infos) == 0:
        return None
    last = infos[-1]
    if isinstance(last, Mapping) and "TimeLimit.truncated" in last:
        return bool(last["TimeLimit.truncated"])
    return None


def from_trajectories(
    trajectories: Iterable[Any],
    source: str = "trajectories",
    metadata: Mapping[str, str] | None = None,
    max_episode_steps: int | None = None,
    unknown_ends: str = "raise",
) -> ExpertData:
    """Convert ``imitation``-style trajectories (duck-typed).

    Each trajectory has ``obs`` with ``T+1`` rows (an array, a dict of arrays, or an ``imitation`` ``DictObs``,
    that is, an object with a ``_d`` or ``d`` dict), ``acts`` with ``T >= 1`` rows, a bool ``terminal``, optionally
    ``rews`` (``T``,) (all trajectories or none) and ``infos``. Row ``t`` is ``(obs[t], acts[t], rews[t], obs[t+1])``.

    ``imitation`` sets ``terminal=True`` on every complete episode, time-limit cuts included, so the last row of a
    trajectory is:

    * ``truncated`` when ``terminal`` is False (an episode cut short);
    * when ``terminal`` is True: as its last info's ``TimeLimit.truncated`` says (imitation's rollouts keep SB3's
      infos); without it, ``truncated`` if the trajectory has ``max_episode_steps`` transitions and ``terminated``
      otherwise; without either, as ``unknown_ends`` says (``"raise"``: a ``ValueError``).

    :param trajectories: the trajectories, in order.
    :param source: name of the origin, to start error messages with.
    :param metadata: string-to-string information for the result.
    :param max_episode_steps: the env's time limit, if known.
    :param unknown_ends: what a terminal end without infos or time limit is: ``"raise"``, ``"terminated"`` (an env
        without a time limit) or ``"truncated"``.
    :return: the data.
    """
    _check_unknown_ends(unknown_ends)
    with _source(source):
        trajectories = list(trajectories)
        if not trajectories:
            raise ValueError("no trajectories: the data are empty (N = 0)")
        obs_parts: list[Observations] = []
        next_parts: list[Observations] = []
        acts_parts: list[np.ndarray] = []
        rews_parts: list[np.ndarray] = []
        ends: list[bool] = []  # per trajectory: its last row is a true termination
        unknown: list[int] = []  # trajectories whose end could not be told
        with_rews = [getattr(traj, "rews", None) is not None for traj in trajectories]
        if any(with_rews) and not all(with_rews):
            raise ValueError(
                f"field 'rews': trajectory {with_rews.index(not with_rews[0])} differs from trajectory 0 in having rews"
            )
        for i, traj in enumerate(trajectories):
            for attr in ("obs", "acts", "terminal"):
                if not hasattr(traj, attr):
                    raise ValueError(f"trajectory {i}: has no attribute '{attr}'")
            acts = np.asarray(traj.acts)
            n_steps = acts.shape[0] if acts.ndim else 0
            if n_steps < 1:
                raise ValueError(f"field 'acts': trajectory {i} has no transitions")
            obs = _traj_obs(traj.obs)
            obs_arr: Observations
            if isinstance(obs, Mapping):
                obs_arr = {str(key): np.asarray(arr) for key, arr in obs.items()}
                named = [(f"obs.{key}", arr) for key, arr in obs_arr.items()]
            else:
                obs_arr = np.asarray(obs)
                named = [("obs", obs_arr)]
            for name, arr in named:
                n_obs = arr.shape[0] if arr.ndim else 0
                if n_obs != n_steps + 1:
                    raise ValueError(
                        f"field '{name}': trajectory {i} has {n_obs} observations, expected len(acts) + 1 = {n_steps + 1}"
                    )
            obs_parts.append(map_obs(obs_arr, lambda arr: arr[:-1]))
            next_parts.append(map_obs(obs_arr, lambda arr: arr[1:]))
            acts_parts.append(acts)
            if with_rews[0]:
                rews = np.asarray(traj.rews)
                if rews.shape != (n_steps,):
                    raise ValueError(f"field 'rews': trajectory {i} has rews of shape {rews.shape}, expected ({n_steps},)")
                rews_parts.append(rews)
            if not bool(traj.terminal):
                ends.append(False)
                continue
            cut = _truncated_by_infos(traj)
            if cut is None and max_episode_steps is not None:
                cut = n_steps == max_episode_steps
            if cut is None:
                unknown.append(i)
                cut = unknown_ends == "truncated"
            ends.append(not cut)
        if unknown and unknown_ends == "raise":
            raise _unknown_ends_error("with terminal=True and no 'TimeLimit.truncated' in their last info", unknown)
        lengths = np.array([part.shape[0] for part in acts_parts], dtype=np.int64)
        terminated = np.zeros(int(lengths.sum()), dtype=bool)
        truncated = np.zeros_like(terminated)
        last_rows = np.cumsum(lengths) - 1
        terminated[last_rows] = ends
        truncated[last_rows] = ~np.array(ends)
        return ExpertData.from_transitions(
            obs=_concat_obs(obs_parts, "obs"),
            acts=_concat(acts_parts, "acts"),
            next_obs=_concat_obs(next_parts, "next_obs"),
            terminated=terminated,
            truncated=truncated,
            rews=_concat(rews_parts, "rews") if with_rews[0] else None,
            metadata=metadata,
        )


def _concat(parts: list[np.ndarray], name: str) -> np.ndarray:
    try:
        return np.concatenate(parts)
    except ValueError as err:
        raise ValueError(f"field '{name}': trajectories with different shapes or ranks ({err})") from err


def _concat_obs(parts: list[Observations], name: str) -> Observations:
    first = parts[0]
    if isinstance(first, dict):
        keys = set(first)
        for i, part in enumerate(parts):
            if not isinstance(part, dict) or set(part) != keys:
                raise ValueError(f"field '{name}': trajectory {i} does not have the dict keys {sorted(keys)} of trajectory 0")
        return {key: _concat([part[key] for part in parts], f"{name}.{key}") for key in first}  # type: ignore[index]
    if any(isinstance(part, dict) for part in parts):
        raise ValueError(f"field '{name}': some trajectories have dict observations and some do not")
    return _concat(parts, name)  # type: ignore[arg-type]


# ------------------------------------------------------------ the authors' dict format

_AUTHORS_REQUIRED = ("states", "next_states", "actions", "dones", "lengths")


def _authors_flags(value: Any, name: str) -> np.ndarray:
    """The authors' ``dones`` of one trajectory: bools, or numbers equal to 0 or 1."""
    arr = np.asarray(value)
    if arr.ndim == 2 and arr.shape[1] == 1:
        arr = arr[:, 0]
    if arr.dtype.kind == "f":
        if np.all((arr == 0) | (arr == 1)):
            arr = arr.astype(np.int64)
        else:
            raise ValueError(f"field '{name}': must be 0 or 1, got values {np.unique(arr)[:5]}")
    return as_bool_array(arr, name)


def from_authors_dict(
    d: Mapping[str, Any], source: str = "authors' dict", max_episode_steps: int | None = None, unknown_ends: str = "raise"
) -> ExpertData:
    """Convert the IQ-Learn authors' dict format.

    Keys (other keys are ignored): ``states``, ``next_states``, ``actions``, ``dones`` and optionally ``rewards``:
    one entry per trajectory (each a sequence of that trajectory's ``T_i`` per-step values), and ``lengths``:
    the ``T_i``. The format marks time-limit ends as done too and has no truncation information, so:

    * a ``done`` flag on the last row of a trajectory is ``truncated`` when the trajectory's length equals
      ``max_episode_steps``, ``terminated`` when it is shorter; without ``max_episode_steps``, it is as
      ``unknown_ends`` says (``"raise"``: a ``ValueError``);
    * a last row without ``done`` is ``truncated`` (the trajectory was cut);
    * a ``done`` flag before the last row of a trajectory is an error (Atari life losses: split such trajectories
      at them first, one per life).

    ``dones`` may be bools or the numbers 0/1.

    :param d: the dict.
    :param source: name of the origin (a file), to start error messages with.
    :param max_episode_steps: the env's time limit, if known.
    :param unknown_ends: what a ``done`` end is when ``max_episode_steps`` is not given: ``"raise"``,
        ``"terminated"`` (an env without a time limit) or ``"truncated"``.
    :return: the data.
    """
    _check_unknown_ends(unknown_ends)
    with _source(source):
        if not isinstance(d, Mapping):
            raise ValueError(f"the authors' format is a dict, got {type(d).__name__}")
        for key in _AUTHORS_REQUIRED:
            if key not in d:
                raise ValueError(f"field '{key}': missing key '{key}' (keys present: {sorted(map(str, d))})")
        lengths = np.asarray(d["lengths"])
        if lengths.ndim == 2 and lengths.shape[1] == 1:
            lengths = lengths[:, 0]
        if lengths.ndim != 1 or lengths.dtype.kind not in "iu":
            raise ValueError(f"field 'lengths': must be a 1-D list of ints, got shape {lengths.shape}, dtype {lengths.dtype}")
        if lengths.shape[0] == 0:
            raise ValueError("field 'lengths': no trajectories: the data are empty (N = 0)")
        if np.any(lengths < 1):
            raise ValueError(f"field 'lengths': trajectory {int(np.flatnonzero(lengths < 1)[0])} has length < 1")
        n_traj = lengths.shape[0]
        keys = [*_AUTHORS_REQUIRED[:-1], *(["rewards"] if d.get("rewards") is not None else [])]
        for key in keys:
            if len(d[key]) != n_traj:
                raise ValueError(f"field '{key}': has {len(d[key])} trajectories, but 'lengths' has {n_traj}")
        parts: dict[str, list[Any]] = {key: [] for key in keys}
        for i, length in enumerate(lengths.tolist()):
            for key in keys:
                if key in ("states", "next_states"):
                    value: Any = stack_obs(d[key][i], key)
                elif key == "dones":
                    value = _authors_flags(d[key][i], key)
                else:
                    value = np.asarray(d[key][i])
                rows = len(next(iter(value.values()))) if isinstance(value, dict) else len(value)
                if rows != length:
                    raise ValueError(f"field '{key}': trajectory {i} has {rows} rows, but its length is {length}")
                parts[key].append(value)
        dones = np.concatenate(parts["dones"])
        last_rows = np.cumsum(lengths) - 1
        early = dones.copy()
        early[last_rows] = False
        if np.any(early):
            row = int(np.flatnonzero(early)[0])
            traj = int(np.searchsorted(last_rows, row))
            raise ValueError(
                f"field 'dones': trajectory {traj} has a done flag before its last row (at row {row}). A trajectory is"
                " one episode here; if these flags mark lives lost (an Atari agent recorded with EpisodicLifeEnv), split"
                " each trajectory at them, one per life, with its 'lengths' to match, before loading"
            )
        if max_episode_steps is not None:
            at_limit = lengths == max_episode_steps
        else:
            done_ends = np.flatnonzero(dones[last_rows]).tolist()
            if done_ends and unknown_ends == "raise":
                raise _unknown_ends_error("with a done flag and no time limit is given", done_ends)
            at_limit = np.full(n_traj, unknown_ends == "truncated")
        terminated = np.zeros(dones.shape[0], dtype=bool)
        truncated = np.zeros_like(terminated)
        terminated[last_rows] = dones[last_rows] & ~at_limit
        truncated[last_rows] = ~terminated[last_rows]
        rews = None
        if "rewards" in parts:
            rews = _concat([np.asarray(r, dtype=np.float64).reshape(-1) for r in parts["rewards"]], "rewards")
        return ExpertData.from_transitions(
            obs=_concat_obs(parts["states"], "states"),
            acts=_concat(parts["actions"], "actions"),
            next_obs=_concat_obs(parts["next_states"], "next_states"),
            terminated=terminated,
            truncated=truncated,
            rews=rews,
        )


def to_authors_dict(data: ExpertData) -> dict[str, Any]:
    """Export to the IQ-Learn authors' dict format (see :func:`from_authors_dict`).

    Requires whole trajectories (no subsampling), array observations and rewards. ``dones`` are
    ``terminated | truncated``: truncation is lost (pass ``max_episode_steps`` when reading back).

    :param data: the data to export.
    :return: dict of per-trajectory lists of arrays; ``lengths`` a list of ints.
    """
    if isinstance(data.obs, dict):
        raise ValueError("field 'obs': dict observations cannot be exported to the authors' format")
    if data.rews is None:
        raise ValueError("field 'rews': the authors' format needs rewards, and these data have none")
    if data.acts is None:
        raise ValueError("field 'acts': the authors' format needs actions, and these data hold states alone")
    counts = data.rows_per_trajectory
    if not np.array_equal(counts, data.episode_lengths):
        raise ValueError("field 'episode_lengths': the authors' format holds whole trajectories; these data are subsampled")
    assert isinstance(data.next_obs, np.ndarray)
    splits = np.cumsum(counts)[:-1]
    dones = data.terminated | data.truncated
    return {
        "states": [np.array(part) for part in np.split(data.obs, splits)],
        "next_states": [np.array(part) for part in np.split(data.next_obs, splits)],
        "actions": [np.array(part) for part in np.split(data.acts, splits)],
        "rewards": [np.array(part) for part in np.split(data.rews, splits)],
        "dones": [np.array(part) for part in np.split(dones, splits)],
        "lengths": [int(n) for n in counts],
    }


def _check_pickle_stream(content: bytes) -> None:
    """Walk a pickle's opcodes without running them and refuse one no pickler writes.

    Damaged or made-up bytes can ask the unpickler to index its memo at, say, 1.3e9, which it allocates first (about
    10 GB, a minute or more); a pickler numbers its memo 0, 1, 2, ... ``pickletools.genops`` also stops at unknown
    opcodes and at arguments cut short, so a damaged file fails here, fast, before any object is built.
    """
    memo = 0
    for opcode, arg, position in pickletools.genops(content):
        if opcode.name in ("PUT", "BINPUT", "LONG_BINPUT"):
            if not isinstance(arg, int) or arg > memo:
                raise ValueError(f"at byte {position}: memo index {arg} out of order (a pickler writes 0, 1, 2, ...)")
            memo = max(memo, arg + 1)
        elif opcode.name == "MEMOIZE":
            memo += 1
        elif opcode.name in ("GET", "BINGET", "LONG_BINGET") and (not isinstance(arg, int) or arg >= memo):
            raise ValueError(f"at byte {position}: memo index {arg} read before it is written")
        elif opcode.name == "STOP":
            return


def load_authors_file(
    path: str | os.PathLike[str], max_episode_steps: int | None = None, unknown_ends: str = "raise"
) -> ExpertData:
    """Read the authors' dict format from a pickle (``.pkl``/``.pickle``) or a ``.npy`` holding a pickled dict.

    Unpickling can execute arbitrary code: only read files you trust.

    :param path: the file.
    :param max_episode_steps: the env's time limit, if known (see :func:`from_authors_dict`).
    :param unknown_ends: what a ``done`` end is without ``max_episode_steps`` (see :func:`from_authors_dict`).
    :return: the data.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no such file: {path}")
    content = path.read_bytes()
    try:
        if path.suffix.lower() == ".npy":
            stream = io.BytesIO(content)
            version = np.lib.format.read_magic(stream)
            read_header = np.lib.format.read_array_header_1_0 if version == (1, 0) else np.lib.format.read_array_header_2_0
            _, _, dtype = read_header(stream)
            if dtype.hasobject:
                _check_pickle_stream(content[stream.tell() :])
            loaded = np.load(io.BytesIO(content), allow_pickle=True)
            d = loaded.item() if isinstance(loaded, np.ndarray) and loaded.dtype == object and loaded.ndim == 0 else loaded
        else:
            _check_pickle_stream(content)
            d = pickle.loads(content)
    except Exception as err:
        raise ValueError(f"{path}: cannot unpickle the file (truncated or corrupt?): {err!r}") from err
    return from_authors_dict(d, source=str(path), max_episode_steps=max_episode_steps, unknown_ends=unknown_ends)


# ------------------------------------------------------------------------- load


def _check_count(value: Any, name: str) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise ValueError(f"argument '{name}' must be an int, got {value!r}")
    if value < 1:
        raise ValueError(f"argument '{name}' must be >= 1, got {value}")


def _env_time_limit(env: Any) -> int | None:
    """``max_episode_steps`` of a gymnasium Env's or VecEnv's spec, if it has one."""
    try:
        spec = env.get_attr("spec", indices=[0])[0] if hasattr(env, "get_attr") else getattr(env, "spec", None)
    except Exception:  # not every VecEnv can tell
        return None
    return getattr(spec, "max_episode_steps", None)


def load(
    path: str | os.PathLike[str],
    n_trajectories: int | None = None,
    subsample: int = 1,
    seed: int | None = 0,
    allow_pickle: bool = False,
    env: gym.Env | VecEnv | None = None,
    max_episode_steps: int | None = None,
    subsample_jitter: bool = False,
    unknown_ends: str = "raise",
) -> ExpertData:
    """Load demonstrations, choosing the format by suffix: ``.npz`` native, ``.pkl``/``.pickle``/``.npy`` the
    authors' dict format (pickled: only with ``allow_pickle=True``).

    A relative path that does not exist from the working directory is looked up among the shipped files, so
    ``"expert_data/CartPole-v1.npz"`` loads from anywhere (see :func:`sb3_iq.paths.resolve_path`). First
    ``n_trajectories`` whole trajectories are picked (see :meth:`ExpertData.select_trajectories`), then every
    ``subsample``-th row of each is kept (rows 0, k, 2k, ..., or one drawn at random in each window of k rows with
    ``subsample_jitter``; see :meth:`ExpertData.subsample`), then the result is checked against ``env``'s spaces.

    :param path: the file.
    :param n_trajectories: how many trajectories to keep, picked at random (None: all, in order).
    :param subsample: keep every ``subsample``-th transition of each trajectory (an int >= 1).
    :param seed: seed of the trajectory choice and of the jittered subsampling (``np.random.default_rng(seed)``).
    :param allow_pickle: allow reading pickles (the authors' format), which can execute code.
    :param env: a gymnasium Env or VecEnv whose observation and action spaces the data must fit, or None; its
        spec's ``max_episode_steps`` is the time limit of the authors' format when ``max_episode_steps`` is not given.
    :param max_episode_steps: the env's time limit, for the authors' format only (see :func:`from_authors_dict`).
    :param subsample_jitter: keep a random row of each window of ``subsample`` rows instead of its first.
    :param unknown_ends: the authors' format without a time limit: what a ``done`` end is (see
        :func:`from_authors_dict`).
    :return: the data.
    """
    from sb3_iq.paths import resolve_path

    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (NATIVE_SUFFIX, *PICKLE_SUFFIXES):
        raise ValueError(
            f"{path}: unknown suffix {path.suffix!r}: expected '{NATIVE_SUFFIX}' (native) or one of "
            f"{list(PICKLE_SUFFIXES)} (the authors' pickled dict)"
        )
    with _source(str(path)):
        if n_trajectories is not None:
            _check_count(n_trajectories, "n_trajectories")
        _check_count(subsample, "subsample")
        if suffix in PICKLE_SUFFIXES and not allow_pickle:
            raise ValueError(
                "is a pickle, and unpickling executes code on load: pass allow_pickle=True only if you trust the file"
            )
    with contextlib.suppress(FileNotFoundError):  # the readers say "no such file"
        path = resolve_path(path)
    if suffix == NATIVE_SUFFIX:
        data = load_npz(path)
    else:
        if max_episode_steps is None and env is not None:
            max_episode_steps = _env_time_limit(env)
        data = load_authors_file(path, max_episode_steps=max_episode_steps, unknown_ends=unknown_ends)
    with _source(str(path)):
        if n_trajectories is not None:
            data = data.select_trajectories(n_trajectories, seed=seed)
        data = data.subsample(subsample, jitter=subsample_jitter, seed=seed)
    if env is not None:
        data.check_spaces(env.observation_space, env.action_space, source=str(path))
    return data
