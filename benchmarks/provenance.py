"""The machine and package versions recorded beside every benchmark result row."""

from __future__ import annotations

import platform
from typing import Any


def provenance() -> dict[str, Any]:
    """``machine`` (processor, cores, torch threads) and ``versions`` of the packages a result depends on."""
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
    )
