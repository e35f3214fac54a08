"""The render pools: where the recorder's frames are rendered, in this process or in workers.

Workers. ``workers`` > 0 renders in that many 'spawn' processes (``ProcessPool``), each building its world
once; frames go out with their index and come back in any order, already converted to the
encoder's YUV 4:2:0 (``testbed.recording.video.to_i420``), and the main process writes them in
order. At most ``slots`` frames are in flight (the recorder's ``max_pending``: the loop waits for
the renders beyond that), so memory stays bounded whatever the run's length. A frame comes back
through shared memory, not the result queue: frame k is written into slot k mod ``slots`` of one
shared array and only its index goes through the queue (a pickled 460 kB frame through a pipe
cost both processes a copy in and out, ~1 ms CPU a frame in the main process); the slot is free
again once frame k is written to the video, which is before frame k + ``slots`` is submitted. Workers ignore SIGINT (a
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
import multiprocessing
import os
import queue
import time
import traceback

import numpy as np

from testbed.processes import become_worker, spawn_context, start_workers
from testbed.recording.frames import FrameRenderer
from testbed.recording.video import to_i420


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
    """A render process: build the world once, then render (index, sample, camera) tasks, each
    frame into its slot of ``shared`` (see the module notes)."""
    become_worker(exit_with_parent=False)   # the loop below drains the queue first, then leaves
    if threads:
        os.environ.setdefault("LP_NUM_THREADS", str(threads))  # llvmpipe: one frame per core
    parent = multiprocessing.parent_process()
    # No _frames_from_mmap here: a frame's dozen full-size temporaries (ground, mask, blends)
    # would each be mapped and unmapped, a third of the worker's time in page faults; a
    # worker's heap is reused frame after frame, it is the main process that collects frames.
    try:
        renderer = FrameRenderer(scene, options.renderer, options.overlays, options.speed)
        frames = _frame_slots(shared, options, slots)
        results.put(("ready", os.getpid(), renderer.kind, renderer.note))
        while True:
            try:
                task = tasks.get(timeout=1.0)
            except queue.Empty:
                if parent is not None and not parent.is_alive():
                    # nobody will read what is still queued: exit without flushing it (the
                    # other workers hold the pipe open, so a full pipe would block forever)
                    results.cancel_join_thread()
                    break
                continue
            if task is None:
                break
            index, sample, camera = task
            # converted for the encoder here, in parallel: half the bytes of BGR
            frames[index % slots] = to_i420(renderer.render(sample, camera))
            results.put(("frame", index, renderer.last_visible))
        renderer.close()
    except Exception:
        results.put(("error", os.getpid(), traceback.format_exc()))


class ProcessPool:
    """``workers`` processes fed by one task queue; results come back in any order, at most
    ``slots`` in flight (see the module notes: the caller must not submit frame k + ``slots``
    before it is done with frame k)."""

    def __init__(self, scene, options, workers: int, slots: int):
        context = spawn_context()
        self.tasks = context.Queue()
        self.results = context.Queue()
        self.slots = int(slots)
        shared = context.RawArray("B", self.slots * options.height * 3 // 2 * options.width)
        self._frames = _frame_slots(shared, options, self.slots)
        threads = max(1, (os.cpu_count() or 1) // workers) if "LP_NUM_THREADS" not in os.environ else 0
        self.processes = [context.Process(target=_worker_main, name=f"render-worker-{i}", daemon=True,
                                          args=(scene, options, self.tasks, self.results, threads, shared, self.slots))
                          for i in range(workers)]
        self.kind = self.note = None
        start_workers(self.processes)

    def wait_ready(self, timeout_s: float) -> None:
        """Wait until every worker has built its world; RecorderError if one failed or died."""
        ready, deadline = set(), time.monotonic() + timeout_s
        while len(ready) < len(self.processes):
            try:
                message = self.results.get(timeout=0.25)
            except queue.Empty:
                self._check_alive()
                if time.monotonic() > deadline:
                    raise RecorderError(f"render workers not ready after {timeout_s:g} s") from None
                continue
            if message[0] == "error":
                raise RecorderError(f"render worker {message[1]} failed:\n{message[2]}")
            ready.add(message[1])
            self.kind, self.note = message[2], message[3]

    def _check_alive(self) -> None:
        dead = [p for p in self.processes if p.exitcode not in (None, 0)]
        if dead:
            raise RecorderError(f"render worker {dead[0].pid} died (exit code {dead[0].exitcode})")

    def submit(self, index, sample, camera) -> None:
        self.tasks.put((index, sample, camera))

    def get(self, timeout_s: float):
        """The next (index, image, robots visible), or None after ``timeout_s``; raises RecorderError when a
        worker failed or died. The image is the frame's slot of the shared array, valid until
        frame index + ``slots`` is submitted."""
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                message = self.results.get(timeout=max(0.0, min(0.25, deadline - time.monotonic())))
            except queue.Empty:
                self._check_alive()
                if time.monotonic() >= deadline:
                    return None
                continue
            if message[0] == "frame":
                return message[1], self._frames[message[1] % self.slots], message[2]
            raise RecorderError(f"render worker {message[1]} failed:\n{message[2]}")

    def close(self, timeout_s: float = 2.0) -> None:
        """Ask every worker to stop, wait up to ``timeout_s``, then terminate the rest."""
        for _ in self.processes:
            with contextlib.suppress(Exception):
                self.tasks.put_nowait(None)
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
        for q in (self.tasks, self.results):
            q.cancel_join_thread()  # never block this process's exit on undelivered items
            q.close()

    def _discard_results(self) -> None:
        """A worker cannot exit while its result queue's pipe is full: empty it."""
        with contextlib.suppress(queue.Empty, OSError, ValueError):
            while True:
                self.results.get_nowait()
