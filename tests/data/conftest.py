"""Fixtures of the ``sb3_iq.data`` tests (helpers live in ``tests.data.expert_data_helpers``)."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.data.expert_data_helpers import reference_arrays, write_native

try:  # torch is only needed by the collect tests; keep it to one thread on the shared machine
    import torch

    torch.set_num_threads(1)
except ImportError:  # pragma: no cover
    pass


@pytest.fixture
def native_file(tmp_path: Path) -> Path:
    """The reference file: 5 trajectories of lengths 7, 3, 10, 4, 6."""
    return write_native(tmp_path / "expert.npz", reference_arrays())
