"""formation-testbed export from a run that was interrupted (Ctrl-C: log.npz written at the
interruption) and from one that was killed (SIGKILL: only the log's chunks): run.mcap and run.rrd
hold every logged step, read back with rosbags and with Rerun's own reader."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from testbed.cli import main
from testbed.interop import topics
from testbed.log import load_log
from tests.interop.bags import read_mcap

pytestmark = pytest.mark.slow

# a path too long to finish before the signal; checkpoints often
COMMAND = ["-m", "testbed", "run", "carry_triangle", "--backend", "kinematic", "--no-video", "--quiet",
           "--set", "duration=100000", "--set", "path.points=[[0, 0], [10000, 0]]", "--checkpoint", "0.2"]


def _start(out, *extra):
    return subprocess.Popen([sys.executable, *COMMAND, "--out", str(out), *extra], stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)


def _wait_for_chunks(process, parts, n=3, timeout=120.0):
    deadline = time.monotonic() + timeout
    while len(list(parts.glob("*.npz"))) < n and time.monotonic() < deadline and process.poll() is None:
        time.sleep(0.05)
    assert process.poll() is None, process.stderr.read()
    assert len(list(parts.glob("*.npz"))) >= n, "no checkpoints written in time"


def rrd_robot_times(path) -> np.ndarray:
    """sim_time (ns) of every /world/robots row in run.rrd, read with rerun.chunk.RrdReader."""
    import rerun as rr

    times = [chunk.to_record_batch().column("sim_time").cast("int64").to_numpy()
             for chunk in rr.chunk.RrdReader(path).stream() if chunk.entity_path == "/world/robots" and not chunk.is_static]
    return np.sort(np.concatenate(times))


def _exports_hold_every_step(out, t):
    """Export both ways from ``out``; each file holds exactly the steps logged at times ``t``."""
    stamps = np.round(t * 1e9).astype(np.int64)
    assert main(["export", str(out), "--to", "mcap", "--force"]) == 0
    messages, counts = read_mcap(out / "run.mcap", only={topics.CLOCK})
    assert set(counts.values()) == {len(t)}
    assert [stamp for stamp, _ in messages[topics.CLOCK]] == list(stamps)
    assert main(["export", str(out), "--to", "rerun"]) == 0
    assert np.array_equal(rrd_robot_times(out / "run.rrd"), stamps)


def test_an_interrupted_run_exports_every_step_it_logged(tmp_path):
    out = tmp_path / "interrupted"
    process = _start(out, "--set", "recorder.mcap=true")
    try:
        _wait_for_chunks(process, out / "log.parts")
        process.send_signal(signal.SIGINT)
        _, stderr = process.communicate(timeout=60)
    finally:
        if process.poll() is None:
            process.kill()
    assert process.returncode == 130, stderr
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["interrupted"] is True
    log = load_log(out / "log.npz")
    steps = len(log["t"])
    assert steps == metrics["steps"] > 0
    # the live file was closed at the interruption with every step
    assert metrics["mcap"] == {"file": "run.mcap", "steps": steps, "error": None}
    _, counts = read_mcap(out / "run.mcap", only=())
    assert set(counts.values()) == {steps}
    _exports_hold_every_step(out, log["t"])


def test_a_killed_run_exports_every_checkpointed_step(tmp_path):
    out = tmp_path / "killed"
    process = _start(out)
    try:
        _wait_for_chunks(process, out / "log.parts")
        os.kill(process.pid, signal.SIGKILL)
        process.wait(timeout=30)
    finally:
        if process.poll() is None:
            process.kill()
    assert not (out / "log.npz").exists() and not (out / "run.mcap").exists()
    log = load_log(out / "log.npz")   # the chunks
    assert len(log["t"]) > 0
    _exports_hold_every_step(out, log["t"])
