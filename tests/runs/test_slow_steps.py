"""Work per control step is bounded, signals act inside a slow step, sweeps end slow runs (issue 16, item 6)."""

import json
import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest

from testbed import build
from testbed.scenario import ScenarioError, load_scenario

# a tracker plug-in that stalls in Python once it has been called ``after`` times (a stand-in
# for a stiff descent or a slow controller), touching a file when it starts stalling
SLOW_TRACKER = textwrap.dedent('''
    import os, time
    import numpy as np

    class Slow:
        def __init__(self, delay, after, marker):
            self.delay, self.after, self.marker, self.calls = delay, after, marker, 0

        def command(self, pose, velocity, ref_position, ref_velocity):
            self.calls += 1
            if self.delay and self.calls == self.after:
                open(self.marker, "w").close()
                end = time.monotonic() + self.delay
                while time.monotonic() < end:   # busy in Python, as a long descent is
                    pass
            m = len(pose)
            return np.zeros(m), np.zeros(m)

    def make(*, delay: float = 0.0, after: int = 3, marker: str = "stalling"):
        return Slow(delay, after, marker)
''')


@pytest.fixture
def plugin_env(tmp_path):
    (tmp_path / "slow_tracker.py").write_text(SLOW_TRACKER)
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(tmp_path), env.get("PYTHONPATH", "")])
    return env


def test_a_gain_that_needs_too_many_descent_substeps_is_refused_naming_c():
    with pytest.raises(ScenarioError) as info:
        build.prepare(load_scenario("carry_triangle", ["coordinator.c=1e9"], backend="kinematic"))
    assert info.value.field_path == "coordinator.c"
    assert "substeps" in info.value.message
    # the limit stated is the one that holds: the largest c it suggests passes, and its steps stay within it
    setup = build.prepare(load_scenario("carry_triangle", ["coordinator.c=1000"], backend="kinematic"))
    assert setup.coordinator.descent_substeps(1 / 48) <= 1000
    setup.coordinator.advance(setup.coordinator.tracking_errors(setup.start_pose[:, :2]), 1 / 48)
    assert setup.coordinator.substeps_last <= 1000


def test_sigterm_during_a_slow_step_exits_143_within_2_s(tmp_path, plugin_env):
    marker = tmp_path / "stalling"
    out = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, "-m", "testbed", "run", "carry_triangle", "--backend", "kinematic",
                             "--no-video", "--quiet", "--set", "duration=5", "--set", "tracker.type=slow_tracker:make",
                             "--set", "tracker.delay=120", "--set", f"tracker.marker={marker}", "--out", str(out)],
                            env=plugin_env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while not marker.exists():
        assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
        time.sleep(0.05)
    time.sleep(0.3)   # well inside the 120 s step
    sent = time.monotonic()
    proc.send_signal(signal.SIGTERM)
    code = proc.wait(timeout=30)
    assert code == 143, proc.stderr.read()
    assert time.monotonic() - sent < 2.0
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["interrupted"] is True and metrics["steps"] == 2   # the abandoned third step is not logged


@pytest.mark.slow
def test_a_sweep_with_run_timeout_marks_the_slow_run_failed_and_goes_on(tmp_path, plugin_env):
    out = tmp_path / "sweep"
    started = time.monotonic()
    proc = subprocess.run([sys.executable, "-m", "testbed", "sweep", "carry_triangle", "--backend", "kinematic",
                           "--set", "duration=2", "--set", "tracker.type=slow_tracker:make",
                           "--set", f"tracker.marker={tmp_path / 'stalling'}", "--grid", "tracker.delay=0,600",
                           "--run-timeout", "20", "--workers", "2", "--out", str(out), "--quiet"],
                          env=plugin_env, capture_output=True, text=True, timeout=300)
    assert time.monotonic() - started < 200          # not the 600 s of the slow run
    assert proc.returncode == 0, proc.stderr
    rows = {row["tracker.delay"]: row for row in json.loads((out / "results.json").read_text())}
    assert rows[0]["status"] == "ok" and rows[0]["end_reason"] == "duration"
    assert rows[600]["status"] == "failed" and "run timeout" in rows[600]["error"]
