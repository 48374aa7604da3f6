"""The machine and package versions recorded beside every benchmark result row."""

from __future__ import annotations

import platform
import subprocess
from pathlib import Path
from typing import Any


def _git(directory: Path, *args: str) -> str | None:
    """A git command's output in ``directory``, or None where git or the repository is missing."""
    try:
        result = subprocess.run(["git", "-C", str(directory), *args], capture_output=True, text=True, timeout=30)
    except (OSError, subprocess.TimeoutExpired):
        return None
    return result.stdout.strip() if result.returncode == 0 else None


def source() -> dict[str, Any]:
    """Which ``sb3_iq`` the run imported: its folder, the commit of the checkout it lies in and whether its files differ
    from that commit (None where it is not in a git checkout, e.g. installed from a wheel).

    A benchmark started from a second checkout (a git worktree) imports the package of an editable install, which can
    lie in another checkout: the folder and commit say which code produced a row."""
    import sb3_iq

    package = Path(sb3_iq.__file__).resolve().parent
    commit = _git(package, "rev-parse", "HEAD")
    status = _git(package, "status", "--porcelain", "--", ".") if commit is not None else None
    return dict(path=str(package), commit=commit, modified=None if status is None else bool(status))


def provenance() -> dict[str, Any]:
    """``machine`` (processor, cores, torch threads), ``versions`` of the packages a result depends on, and the ``source``
    of ``sb3_iq`` (:func:`source`)."""
    import os

    import gymnasium
    import stable_baselines3
    import torch as th

    import sb3_iq

    return dict(
        machine=f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, torch threads {th.get_num_threads()}",
        versions=dict(
            sb3_iq=sb3_iq.__version__,
            stable_baselines3=stable_baselines3.__version__,
            torch=th.__version__,
            gymnasium=gymnasium.__version__,
        ),
        source=source(),
    )
