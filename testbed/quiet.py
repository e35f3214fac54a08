"""Silence what PyBullet's C code prints (its build time on import, ``argv[0]=`` on connect).

Those lines come from C ``printf`` and bypass ``sys.stdout``, so they are silenced at the file
descriptor level. Python's own buffers are flushed first so nothing of ours is lost.
"""

from __future__ import annotations

import contextlib
import os
import sys


@contextlib.contextmanager
def c_output_silenced():
    """Redirect the process's stdout and stderr file descriptors to /dev/null for the block."""
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (AttributeError, ValueError):
            pass
    saved = []
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
    except OSError:
        yield
        return
    try:
        for fd in (1, 2):
            try:
                saved.append((fd, os.dup(fd)))
                os.dup2(devnull, fd)
            except OSError:  # no such descriptor (e.g. a daemon): nothing to silence
                pass
        yield
    finally:
        for fd, copy in saved:
            os.dup2(copy, fd)
            os.close(copy)
        os.close(devnull)


def import_pybullet():
    """Import pybullet without its build-time banner; later imports reuse the module."""
    if "pybullet" not in sys.modules:
        with c_output_silenced():
            import pybullet  # noqa: F401
    return sys.modules["pybullet"]
