"""Where a sweep's runs execute: ``execute`` (one run, never raises), a spawned local pool, Ray."""

from __future__ import annotations

import multiprocessing
import multiprocessing.connection
import os
import shutil
import signal
import tempfile
import time
from pathlib import Path
from typing import Any, Callable

from testbed.processes import become_worker, spawn_context, start_workers
from testbed.sweep.planning import SweepError, _failed, _one_line

POLL_S = 0.5


RAY_MISSING = "ray: Ray is not installed; pip install 'formation-testbed[ray]'"


def execute(task: dict) -> dict:
    """Run one sweep run; never raises. Called in the worker.

    task: ``scenario``; ``out`` (the run directory, or None to run in memory); ``plots``;
    ``collect``: run in a temporary directory and return its files (Ray, whose workers may be
    on other machines than the sweep directory).
    Returns {status: ok | failed, metrics, error[, files: {name: bytes}]}.
    """
    from testbed.runner import run

    tmp = tempfile.mkdtemp(prefix="sweep-run-") if task.get("collect") else None
    out = Path(tmp) / "run" if tmp else task.get("out")
    try:
        result = run(scenario=task["scenario"], out=out, plots=task.get("plots", False), handle_signals=False)
        if result.outcome.reason == "error":   # stopped by a failed write: a failed row, run again on resume
            reply = {"status": "failed", "metrics": None, "error": result.outcome.detail}
        else:
            reply = {"status": "ok", "metrics": result.metrics, "error": None}
    except Exception as exc:  # the run's failure is the row's, not the sweep's
        reply = {"status": "failed", "metrics": None, "error": _one_line(exc)}
    if tmp:
        try:
            files = sorted(p for p in out.iterdir() if p.is_file()) if out.is_dir() else []
            reply["files"] = {p.name: p.read_bytes() for p in files}
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
    return reply


class LocalPool:
    """Spawned worker processes, each given one task at a time through its own pipe.

    A worker that dies (a crash in C, the OOM killer, a kill) fails only the task it held: its
    exit is seen on the process sentinel, the task gets a failed reply and a new worker takes
    its place. Workers ignore SIGINT (Ctrl-C is the sweep's to handle) and end themselves when
    the sweep's process dies, so a killed sweep leaves no runs going on behind it.
    """

    def __init__(self, workers: int, target: Callable[[Any], dict] = execute, *, run_timeout: float | None = None):
        self._ctx = spawn_context()
        self._target = target
        self.run_timeout = run_timeout   # wall seconds a task may take; then its worker is killed
        self._slots: list[list] = []   # [process, connection, key of the task it holds or None, start time]
        for _ in range(workers):
            self._slots.append(self._start())

    @property
    def capacity(self) -> int:
        return len(self._slots)

    @property
    def busy(self) -> int:
        return sum(slot[2] is not None for slot in self._slots)

    def _start(self) -> list:
        here, there = self._ctx.Pipe()
        process = self._ctx.Process(target=_worker_main, args=(there, self._target), name="sweep-worker")
        start_workers([process])
        there.close()
        return [process, here, None, None]

    def submit(self, key, payload) -> None:
        for i, slot in enumerate(self._slots):
            if slot[2] is None:
                try:
                    slot[1].send(payload)
                except (BrokenPipeError, EOFError, OSError):   # it died while idle: replace it
                    self._replace(i)
                    slot = self._slots[i]
                    slot[1].send(payload)
                slot[2] = key
                slot[3] = time.monotonic()
                return
        raise RuntimeError("no idle worker")

    def wait(self, timeout: float) -> list[tuple[Any, dict]]:
        busy = [slot for slot in self._slots if slot[2] is not None]
        if not busy:
            return []
        ready = set(multiprocessing.connection.wait([s[1] for s in busy] + [s[0].sentinel for s in busy], timeout))
        done = []
        now = time.monotonic()
        for i, slot in enumerate(self._slots):
            process, conn, key, started = slot
            if (key is not None and self.run_timeout is not None and conn not in ready
                    and now - started > self.run_timeout):
                done.append((key, _failed(f"took longer than the run timeout ({self.run_timeout:g} s); ended")))
                self._replace(i)
                continue
            if key is None or (conn not in ready and process.sentinel not in ready):
                continue
            reply = None
            if conn in ready:
                try:
                    reply = conn.recv()
                except (EOFError, OSError):
                    reply = None
            if reply is not None:
                slot[2] = None
                done.append((key, reply))
                continue
            process.join(5)
            done.append((key, _failed(_death(process.exitcode))))
            self._replace(i)
        return done

    def _replace(self, i: int) -> None:
        process, conn, _, _ = self._slots[i]
        conn.close()
        if process.is_alive():
            process.kill()
        process.join(5)
        self._slots[i] = self._start()

    def close(self, *, abandon: bool = False) -> None:
        """Stop the workers: let idle ones exit, or (abandon) end them at once, tasks and all."""
        for process, conn, _, _ in self._slots:
            try:
                if abandon:
                    process.terminate()
                else:
                    conn.send(None)
            except (BrokenPipeError, OSError):
                pass
        for process, conn, _, _ in self._slots:
            process.join(10)
            if process.is_alive():
                process.kill()
                process.join(5)
            conn.close()
        self._slots = []


def _death(exitcode) -> str:
    if exitcode is None:
        return "worker process did not answer and was ended"
    if exitcode < 0:
        try:
            return f"worker process killed by {signal.Signals(-exitcode).name}"
        except ValueError:
            return f"worker process killed by signal {-exitcode}"
    return f"worker process exited with code {exitcode}"


def _worker_main(conn, target) -> None:
    become_worker(exit_with_parent=True, quiet_stdout=True)
    while True:
        try:
            payload = conn.recv()
        except (EOFError, OSError):
            return
        if payload is None:
            return
        reply = target(payload)
        try:
            conn.send(reply)
        except (BrokenPipeError, OSError):
            return


def _ray_execute(task: dict) -> dict:
    # ``out`` is a path on the sweep's machine: the run goes to a local temporary directory and
    # its files travel back with the reply
    return execute({**task, "out": None, "collect": task.get("out") is not None})


class RayPool:
    """Runs as Ray tasks (one CPU each) on a local Ray instance or an existing cluster.

    address None starts a local instance with ``num_cpus=workers`` and no dashboard; otherwise
    ``ray.init(address=...)`` joins the cluster (whose nodes must have this
    package installed). The runs' files come back with the results, so the sweep directory only
    has to exist where the sweep runs. A task whose worker dies fails (no retries).
    """

    def __init__(self, workers: int | None, address: str | None = None, *, run_timeout: float | None = None):
        self.run_timeout = run_timeout
        try:
            import ray
        except ImportError:
            raise SweepError(RAY_MISSING) from None
        self._ray = ray
        self._owns = False
        if not ray.is_initialized():
            os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")   # no usage report leaves the machine
            try:
                if address is None:
                    ray.init(num_cpus=workers or os.cpu_count() or 1, include_dashboard=False, log_to_driver=False,
                             logging_level="WARNING")
                else:
                    ray.init(address=address, log_to_driver=False, logging_level="WARNING")
            except Exception as exc:
                raise SweepError(f"ray: cannot start or join Ray{f' at {address}' if address else ''}: "
                                 f"{_one_line(exc)}") from None
            self._owns = True
        self.capacity = workers or max(1, int(ray.cluster_resources().get("CPU", 1)))
        self._remote = ray.remote(num_cpus=1, max_retries=0)(_ray_execute)
        self._refs: dict = {}
        self._started: dict = {}

    @property
    def busy(self) -> int:
        return len(self._refs)

    def submit(self, key, payload) -> None:
        ref = self._remote.remote(payload)
        self._refs[ref] = key
        self._started[ref] = time.monotonic()

    def wait(self, timeout: float) -> list[tuple[Any, dict]]:
        if not self._refs:
            return []
        ready, _ = self._ray.wait(list(self._refs), num_returns=1, timeout=timeout)
        if ready:
            ready, _ = self._ray.wait(list(self._refs), num_returns=len(self._refs), timeout=0)
        done = []
        if self.run_timeout is not None:
            now = time.monotonic()
            for ref in [r for r in self._refs if r not in ready and now - self._started[r] > self.run_timeout]:
                try:
                    self._ray.cancel(ref, force=True)
                except Exception:
                    pass
                self._started.pop(ref, None)
                done.append((self._refs.pop(ref),
                             _failed(f"took longer than the run timeout ({self.run_timeout:g} s); cancelled")))
        for ref in ready:
            self._started.pop(ref, None)
            key = self._refs.pop(ref)
            try:
                done.append((key, self._ray.get(ref)))
            except Exception as exc:   # the worker died, or Ray could not run the task
                done.append((key, _failed(_one_line(exc).splitlines()[0])))
        return done

    def close(self, *, abandon: bool = False) -> None:
        if abandon:
            for ref in list(self._refs):
                try:
                    self._ray.cancel(ref, force=True)
                except Exception:
                    pass
        self._refs.clear()
        if self._owns:
            self._ray.shutdown()
