"""Where the project's files are: the repository root and demo paths relative to it."""

from __future__ import annotations

import pathlib

#: The repository root: demo paths such as ``expert_data/CartPole-v1.npz`` in ``hyperparams/iq.yml`` are relative to it.
REPO_ROOT = pathlib.Path(__file__).resolve().parents[1]


def resolve_path(path: str | pathlib.Path) -> pathlib.Path:
    """``path`` itself if it exists (from the working directory), else relative to the repository root.

    :param path: a demo file path
    :return: the existing path
    :raises FileNotFoundError: naming every place looked at
    """
    candidate = pathlib.Path(path).expanduser()
    if candidate.exists() or candidate.is_absolute():
        if not candidate.exists():
            raise FileNotFoundError(f"Expert data file not found: {candidate}")
        return candidate
    in_repo = REPO_ROOT / candidate
    if in_repo.exists():
        return in_repo
    raise FileNotFoundError(f"Expert data file not found: {candidate} (looked in {pathlib.Path.cwd()} and {REPO_ROOT})")


__all__ = ["REPO_ROOT", "resolve_path"]
