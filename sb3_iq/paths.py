"""Where the shipped files are: the demonstrations (``expert_data/``) and RL Zoo hyperparameters (``hyperparams/``).

In a source checkout (and an editable install) they are the repository's top-level folders. A wheel or a
non-editable ``pip install .`` carries copies of them inside the package, under ``sb3_iq/_shipped/`` (``setup.py``
puts them there when it builds), so that the demos and ``hyperparams/iq.yml`` are found from any working directory
either way.
"""

from __future__ import annotations

import os
import pathlib

_PACKAGE = pathlib.Path(__file__).resolve().parent
#: The copies a built package carries (absent from a source checkout).
PACKAGED_DATA = _PACKAGE / "_shipped"
#: The repository root of a source checkout (meaningless in a built package, where ``PACKAGED_DATA`` is used).
REPO_ROOT = _PACKAGE.parent


def shipped_root() -> pathlib.Path:
    """The folder that holds ``expert_data/`` and ``hyperparams/``: the package's copies, else the repository root."""
    return PACKAGED_DATA if PACKAGED_DATA.is_dir() else REPO_ROOT


def expert_data_dir() -> pathlib.Path:
    """The folder of the shipped demonstrations."""
    return shipped_root() / "expert_data"


def hyperparams_path(name: str = "iq") -> pathlib.Path:
    """The shipped RL Zoo hyperparameter file ``hyperparams/<name>.yml``."""
    return shipped_root() / "hyperparams" / f"{name}.yml"


def shipped_demos() -> list[str]:
    """The names of the shipped demonstration files (their stems: ``"CartPole-v1_ppo"``, ...)."""
    return sorted(path.stem for path in expert_data_dir().glob("*.npz"))


def expert_data_path(name: str) -> pathlib.Path:
    """The path of a shipped demonstration file, by name: ``expert_data_path("CartPole-v1_ppo")``.

    :param name: the file's stem, or its file name (``"CartPole-v1_ppo.npz"``)
    :return: the existing file
    :raises FileNotFoundError: naming the demos that are shipped
    """
    stem = name[: -len(".npz")] if name.endswith(".npz") else name
    path = expert_data_dir() / f"{stem}.npz"
    if not path.is_file():
        raise FileNotFoundError(f"no shipped demonstrations named {name!r} in {expert_data_dir()}; shipped: {shipped_demos()}")
    return path


def resolve_path(path: str | os.PathLike[str]) -> pathlib.Path:
    """``path`` itself if it exists (from the working directory), else the shipped file of that relative path.

    So ``"expert_data/CartPole-v1.npz"`` (as ``hyperparams/iq.yml`` names the demos) is found from any working
    directory, in a source checkout and in an installed package alike.

    :param path: a file path
    :return: the existing path
    :raises FileNotFoundError: naming every place looked at
    """
    candidate = pathlib.Path(path).expanduser()
    if candidate.exists():
        return candidate
    if candidate.is_absolute():
        raise FileNotFoundError(f"no such file: {candidate}")
    shipped = shipped_root() / candidate
    if shipped.exists():
        return shipped
    raise FileNotFoundError(f"no such file: {candidate} (looked in {pathlib.Path.cwd()} and {shipped_root()})")


__all__ = [
    "PACKAGED_DATA",
    "REPO_ROOT",
    "expert_data_dir",
    "expert_data_path",
    "hyperparams_path",
    "resolve_path",
    "shipped_demos",
    "shipped_root",
]
