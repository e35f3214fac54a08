"""The render pools: where the recorder's frames are rendered, in this process or in workers.

Workers. ``workers`` > 0 renders in that many 'spawn' processes (``ProcessPool``), each building
its world once. Frames go out with their index, each through its worker's own pipe (to the one
with the fewest in flight), and come back in any order, already converted to the encoder's YUV
4:2:0 (``testbed.recording.yuv.to_i420``); the main process writes them in order. At most
``slots`` frames are in flight (the recorder's ``max_pending``: the loop waits for the renders
beyond that), so memory stays bounded whatever the run's length. A frame comes back through
shared memory: frame k is written into slot k mod ``slots`` of one shared array and only its
index goes back through the worker's pipe (a pickled 460 kB frame through a queue cost both
processes a copy in and out, ~1 ms CPU a frame in the main process); the slot is free again once
frame k is written to the video, which is before frame k + ``slots`` is submitted. Workers ignore SIGINT (a
Ctrl-C in a terminal reaches the whole process group; the parent turns it into an orderly stop)
and exit when the parent goes away. ``workers: 0`` renders inline (``InlinePool``), in the loop's thread.
``on_start`` waits until every worker has built its world, so a renderer that cannot start
(``egl`` asked for where it does not load) fails the run at its start, as it does inline; a
worker that fails or dies later stops the recording (with a RuntimeWarning), not the run.
A script that records with workers needs the ``if __name__ == "__main__":`` guard of every
'spawn' program.
"""

from __future__ import annotations

import contextlib
import gc
import multiprocessing
import multiprocessing.connection
import os
import time
import traceback

import numpy as np

from testbed.processes import become_worker, spawn_context, start_workers
from testbed.recording.frames import FrameRenderer
from testbed.recording.yuv import to_i420


class RecorderError(RuntimeError):
    """The recorder cannot go on (a render worker failed or died, the video cannot be written)."""


class InlinePool:
    """Renders in this process, at submit time."""

    def __init__(self, scene, options):
        self._renderer = FrameRenderer(scene, options.renderer, options.overlays, options.speed)
        self.kind, self.note = self._renderer.kind, self._renderer.note
        self._done: list = []

    def submit(self, index, sample, camera) -> None:
        image = self._renderer.render(sample, camera)
        self._done.append((index, image, self._renderer.last_visible))

    def get(self, timeout_s: float):
        return self._done.pop(0) if self._done else None

    def close(self, timeout_s: float = 0.0) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


def _frame_slots(shared, options, slots: int) -> np.ndarray:
    """The shared array as (slots, H·3/2, W) uint8 I420 frames."""
    return np.frombuffer(shared, dtype=np.uint8).reshape(slots, options.height * 3 // 2, options.width)


def _worker_main(scene, options, tasks, results, threads, shared=None, slots=0):
    """A render process: build the world once, then render (index, sample, camera) tasks from
    its ``tasks`` pipe, each frame into its slot of ``shared`` (see the module notes), and say
    so on its ``results`` pipe."""
    become_worker(exit_with_parent=False)   # the loop below drains its pipe first, then leaves
    if threads:
        os.environ.setdefault("LP_NUM_THREADS", str(threads))  # llvmpipe: one frame per core
    parent = multiprocessing.parent_process()
    # No _frames_from_mmap here: a frame's dozen full-size temporaries (ground, mask, blends)
    # would each be mapped and unmapped, a third of the worker's time in page faults; a
    # worker's heap is reused frame after frame, it is the main process that collects frames.
    try:
        renderer = FrameRenderer(scene, options.renderer, options.overlays, options.speed)
        frames = _frame_slots(shared, options, slots)
        # what the imports and the world made stays: the collector's full passes skip it
        gc.freeze()
        results.send(("ready", os.getpid(), renderer.kind, renderer.note))
        while True:
            if not tasks.poll(1.0):
                if parent is not None and not parent.is_alive():
                    break
                continue
            task = tasks.recv()
            if task is None:
                break
            index, sample, camera = task
            # converted for the encoder here, in parallel: half the bytes of BGR
            frames[index % slots] = to_i420(renderer.render(sample, camera))
            results.send(("frame", index, renderer.last_visible))
        renderer.close()
    except (EOFError, BrokenPipeError):   # the parent closed its end or is gone: nobody to tell
        pass
    except Exception:
        with contextlib.suppress(OSError):
            results.send(("error", os.getpid(), traceback.format_exc()))


class ProcessPool:
    """``workers`` processes, each fed through its own pipe (the next frame goes to the worker
    with the fewest in flight) and answering through another: no queue's feeder thread on
    either side, whose hand-offs cost both processes CPU every frame. Results come back in any
    order, at most ``slots`` in flight (see the module notes: the caller must not submit frame
    k + ``slots`` before it is done with frame k)."""

    def __init__(self, scene, options, workers: int, slots: int):
        context = spawn_context()
        self.slots = int(slots)
        shared = context.RawArray("B", self.slots * options.height * 3 // 2 * options.width)
        self._frames = _frame_slots(shared, options, self.slots)
        threads = max(1, (os.cpu_count() or 1) // workers) if "LP_NUM_THREADS" not in os.environ else 0
        self.tasks, self.results, self.processes, ends = [], [], [], []
        for i in range(workers):
            task_in, task_out = context.Pipe(duplex=False)
            result_in, result_out = context.Pipe(duplex=False)
            self.tasks.append(task_out)
            self.results.append(result_in)
            ends += [task_in, result_out]
            self.processes.append(context.Process(
                target=_worker_main, name=f"render-worker-{i}", daemon=True,
                args=(scene, options, task_in, result_out, threads, shared, self.slots)))
        self._in_flight = [0] * workers
        self.kind = self.note = None
        try:
            start_workers(self.processes)
        finally:
            for end in ends:   # the workers hold them now: a worker's death closes its pipe
                end.close()

    def wait_ready(self, timeout_s: float) -> None:
        """Wait until every worker has built its world; RecorderError if one failed or died."""
        ready, deadline = set(), time.monotonic() + timeout_s
        while len(ready) < len(self.processes):
            message = self._next(min(0.25, max(0.0, deadline - time.monotonic())))
            if message is None:
                self._check_alive()
                if time.monotonic() > deadline:
                    raise RecorderError(f"render workers not ready after {timeout_s:g} s") from None
                continue
            if message[0] != "ready":
                raise RecorderError(f"render worker {message[1]} failed:\n{message[2]}")
            ready.add(message[1])
            self.kind, self.note = message[2], message[3]

    def _next(self, timeout_s: float):
        """The next message of any worker, or None after ``timeout_s``; RecorderError when a
        worker's pipe closed (it died)."""
        ready = multiprocessing.connection.wait(self.results, timeout=timeout_s)
        if not ready:
            return None
        k = self.results.index(ready[0])
        try:
            message = ready[0].recv()
        except (EOFError, OSError):
            process = self.processes[k]
            process.join(timeout=1.0)
            raise RecorderError(f"render worker {process.pid} died (exit code {process.exitcode})") from None
        if message[0] == "frame":
            self._in_flight[k] -= 1
        return message

    def _check_alive(self) -> None:
        dead = [p for p in self.processes if p.exitcode not in (None, 0)]
        if dead:
            raise RecorderError(f"render worker {dead[0].pid} died (exit code {dead[0].exitcode})")

    def submit(self, index, sample, camera) -> None:
        k = min(range(len(self.tasks)), key=self._in_flight.__getitem__)
        try:
            self.tasks[k].send((index, sample, camera))
        except OSError:   # its end is closed: it died
            self._check_alive()
            raise RecorderError(f"render worker {self.processes[k].pid} is gone") from None
        self._in_flight[k] += 1

    def get(self, timeout_s: float):
        """The next (index, image, robots visible), or None after ``timeout_s``; raises RecorderError when a
        worker failed or died. The image is the frame's slot of the shared array, valid until
        frame index + ``slots`` is submitted."""
        deadline = time.monotonic() + timeout_s
        while True:
            message = self._next(max(0.0, min(0.25, deadline - time.monotonic())))
            if message is None:
                self._check_alive()
                if time.monotonic() >= deadline:
                    return None
                continue
            if message[0] == "frame":
                return message[1], self._frames[message[1] % self.slots], message[2]
            raise RecorderError(f"render worker {message[1]} failed:\n{message[2]}")

    def close(self, timeout_s: float = 2.0) -> None:
        """Ask every worker to stop, wait up to ``timeout_s``, then terminate the rest."""
        for connection in self.tasks:
            with contextlib.suppress(Exception):
                connection.send(None)
        deadline = time.monotonic() + timeout_s
        for process in self.processes:
            while process.is_alive() and time.monotonic() < deadline:
                self._discard_results()
                process.join(timeout=0.05)
        for process in self.processes:
            if process.is_alive():
                process.terminate()
                process.join(timeout=1.0)
            if process.is_alive():
                process.kill()
                process.join(timeout=1.0)
        for connection in self.tasks + self.results:
            connection.close()

    def _discard_results(self) -> None:
        """A worker cannot exit while its result pipe is full: empty it."""
        for connection in self.results:
            with contextlib.suppress(EOFError, OSError, ValueError):
                while connection.poll():
                    connection.recv()
