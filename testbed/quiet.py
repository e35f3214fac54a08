"""What C libraries print, kept off the user's terminal: PyBullet's build-time banner on import
and ``argv[0]=`` on connect, the EGL plugin's GL banner, OpenCV's FFmpeg warnings.

Those lines come from C ``printf`` and bypass ``sys.stdout``, so they are redirected at the
file descriptor level; Python's and C's own buffers are flushed first so nothing is lost or
misplaced.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import sys
import tempfile


@contextlib.contextmanager
def native_output(sink: list[str] | None = None, fds=(1, 2)):
    """Redirect what C code writes to ``fds`` for the block: into ``sink`` (one string
    appended) when given, else discard it."""
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (AttributeError, ValueError):
            pass
    libc = ctypes.CDLL(None)
    with (tempfile.TemporaryFile() if sink is not None else open(os.devnull, "wb")) as tmp:
        saved = []
        for fd in fds:
            try:
                saved.append((fd, os.dup(fd)))
                os.dup2(tmp.fileno(), fd)
            except OSError:  # no such descriptor (a daemon): nothing to redirect
                pass
        try:
            yield
        finally:
            libc.fflush(None)  # C stdio buffers fully when stdout is a pipe
            for fd, original in saved:
                os.dup2(original, fd)
                os.close(original)
            if sink is not None:
                tmp.seek(0)
                sink.append(tmp.read().decode(errors="replace"))


def import_pybullet():
    """Import pybullet without its build-time banner; later imports reuse the module."""
    if "pybullet" not in sys.modules:
        with native_output():
            import pybullet  # noqa: F401
    return sys.modules["pybullet"]
