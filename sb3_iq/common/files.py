"""Writing files so that a kill never leaves a half-written one: a temporary file in the same folder, then a rename."""

from __future__ import annotations

import contextlib
import os
import uuid
from collections.abc import Iterator
from pathlib import Path
from typing import BinaryIO


@contextlib.contextmanager
def atomic_write(path: str | os.PathLike[str]) -> Iterator[BinaryIO]:
    """Open a temporary file beside ``path`` for binary writing, and move it over ``path`` when the block ends.

    The file is flushed and fsync'ed before ``os.replace``, so ``path`` is always either the old file or the complete
    new one (a rename within one folder is atomic on POSIX and Windows). If the block raises, the temporary file is
    removed and ``path`` is left as it was. The folder is created if needed.

    :param path: the destination
    :return: the open temporary file
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    # A unique name opened with "xb" (not tempfile.mkstemp, whose 0600 mode would stick to the result).
    tmp_path = path.with_name(f".{path.name}.{uuid.uuid4().hex}.tmp")
    try:
        with open(tmp_path, "xb") as file:
            yield file
            file.flush()
            os.fsync(file.fileno())
        os.replace(tmp_path, path)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp_path.unlink()
        raise


__all__ = ["atomic_write"]
