"""Writing results so that a reader never sees half a file: write beside it, then rename over it."""

from __future__ import annotations

import contextlib
import os
from pathlib import Path


@contextlib.contextmanager
def atomic_file(path: str | Path):
    """A binary file handle whose content replaces ``path`` in one rename when the block ends.

    On an error (a full disk, a size limit, an exception in the block) ``path`` keeps what it
    had and the temporary ``<name>.tmp`` is removed, so a failed write leaves nothing behind.
    """
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    try:
        with open(tmp, "wb") as fh:
            yield fh
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise


def atomic_write(path: str | Path, data: bytes | str) -> None:
    """Replace ``path`` with ``data`` (text is written as UTF-8) in one rename."""
    with atomic_file(path) as fh:
        fh.write(data.encode() if isinstance(data, str) else data)
