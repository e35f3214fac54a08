"""Worker processes, one way for every pool (render workers, sweep workers).

``start_workers`` starts 'spawn' processes (forking would hand them the parent's OpenGL/EGL
state, which crashes llvmpipe) with SIGINT blocked while they start, their stdout silenced
(PyBullet's banners) and the user's main module hidden from multiprocessing's preparation (an
unguarded script, or one fed on stdin, would otherwise run again in every worker: the targets
and their arguments all live in ``testbed``). A worker calls ``become_worker`` first: it
ignores Ctrl-C (the parent handles it and stops the pool) and, with ``exit_with_parent``, ends
itself when the parent dies, so no orphan keeps computing.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import multiprocessing.connection
import os
import signal
import sys
import threading

from testbed.quiet import native_output


def spawn_context():
    return multiprocessing.get_context("spawn")


@contextlib.contextmanager
def _main_module_hidden():
    main = sys.modules.get("__main__")
    saved = {}
    if main is not None:
        for name in ("__file__", "__spec__"):
            if name in vars(main):
                saved[name] = vars(main)[name]
        main.__dict__.pop("__file__", None)
        main.__spec__ = None
    try:
        yield
    finally:
        if main is not None:
            main.__dict__.pop("__spec__", None)
            main.__dict__.update(saved)


def start_workers(processes) -> None:
    """Start ``processes`` (made with ``spawn_context().Process``) as described in the module notes."""
    # children start with SIGINT blocked (inherited through exec) until they ignore it, so a
    # Ctrl-C during their start-up cannot kill them
    blocked = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        with native_output(None, fds=(1,)), _main_module_hidden():
            for process in processes:
                process.start()
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, blocked)


def become_worker(*, exit_with_parent: bool = True, quiet_stdout: bool = False):
    """First call in a worker: ignore Ctrl-C; optionally exit when the parent dies and send
    stdout to /dev/null (C-level printf lines would land in the parent's terminal). Returns the
    parent process (or None)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
    parent = multiprocessing.parent_process()
    if exit_with_parent and parent is not None:
        def orphaned():
            multiprocessing.connection.wait([parent.sentinel])
            os._exit(1)
        threading.Thread(target=orphaned, daemon=True).start()
    if quiet_stdout:
        try:
            devnull = os.open(os.devnull, os.O_WRONLY)
            sys.stdout.flush()
            os.dup2(devnull, 1)
            os.close(devnull)
        except OSError:
            pass
    return parent
