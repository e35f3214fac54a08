"""``formation-testbed ros2 ...`` end to end: a world, robot processes, DDS in between.

Slow (each run starts several Python processes and waits for DDS discovery); every wait is
generous, since the machine running them may be loaded (discovery alone took ~2 s under load).
"""

import json
import os
import re
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from testbed import build
from testbed.runner import run
from testbed.scenario import load_scenario
from tests.ros2.conftest import CLI, HERE, start, stop, wait_for_line

pytestmark = pytest.mark.slow

# short runs (the suite's time): a path with one corner for carry_triangle (payload carried, ~15 s of
# sim time, ~700 steps), a straight metre for the 10 robots and the real-time runs (~7-9 s)
CORNER = ["--set", "path.points=[[0,0],[1.5,0],[1.5,1]]", "--set", "path.corner_radius=0.5"]
SHORT = ["--set", "payload.mode=none", "--set", "path.points=[[0,0],[1,0]]"]
TEN = ["--set", "payload.mode=none", "--set", "robots.count=10", "--set", "formation.side=0.8",
       "--set", "path.points=[[0,0],[1,0]]"]
LAUNCH_TIMEOUT_S = 300   # a hung launch fails the test (subprocess.run kills it; its robots watch it and exit)


def _scenario(name, args):
    overrides = [args[k + 1] for k, a in enumerate(args) if a == "--set"]
    backend = args[args.index("--backend") + 1] if "--backend" in args else None
    return load_scenario(name, [*overrides, "recorder.video=false"], backend=backend)


def _launch(env, tmp_path, name, args, *extra, timeout=LAUNCH_TIMEOUT_S):
    out = tmp_path / "ros2"
    proc = subprocess.run(CLI + ["ros2", "launch", name, *args, "--no-video", "--out", str(out), *extra],
                          env=env, capture_output=True, text=True, timeout=timeout)
    return proc, out


@pytest.mark.parametrize("name, args", [
    ("carry_triangle", ["--backend", "kinematic", *CORNER]),
    ("carry_triangle", ["--backend", "pybullet", *CORNER]),
    ("carry_triangle", ["--backend", "kinematic", *TEN]),
], ids=["carry_triangle-kinematic", "carry_triangle-pybullet", "ten-robots-kinematic"])
def test_lockstep_launch_log_equals_the_in_process_run(ros_domain, tmp_path, name, args):
    proc, out = _launch(ros_domain, tmp_path, name, args)
    assert proc.returncode == 0, proc.stderr[-2000:]
    scenario = _scenario(name, args)
    reference = run(scenario=scenario, out=tmp_path / "in_process", handle_signals=False)
    assert reference.outcome.completed
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["end_reason"] == "completed" and metrics["ros2"]["mode"] == "lockstep"
    assert metrics["ros2"]["robots"] == scenario.robots.count and metrics["ros2"]["inexact_headings"] == 0
    log = np.load(out / "log.npz")
    assert sorted(log.files) == sorted(reference.log)
    for key, expected in reference.log.items():   # bit for bit
        assert log[key].shape == expected.shape and log[key].tobytes() == expected.tobytes(), key
    # the same results directory as `run` (the same files, plots included)
    assert {p.name for p in out.iterdir()} == {p.name for p in reference.directory.iterdir()}


def _running(proc, timeout=120):
    """Wait (reading the launcher's stderr on a thread) until the run is under way; the robots' pids
    by index. The rest of stderr goes on into ``proc.rest``."""
    proc.rest = wait_for_line(proc, "matched, running", timeout)
    return {int(m[1]): int(m[2]) for m in re.finditer(r"ros2: robot (\d+): pid (\d+)", "".join(proc.rest))}


def _gone(pid) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    with open(f"/proc/{pid}/stat") as fh:   # a zombie is gone too
        return fh.read().split(") ")[-1].startswith("Z")


def _stopped_launch(env, out, stop_it, *extra, after_s=1.0):
    """Launch kinematic carry_triangle, call ``stop_it(proc, pids)`` ``after_s`` into the run; (proc, pids,
    seconds from that call to the launcher's exit, its stderr)."""
    proc = start(CLI + ["ros2", "launch", "carry_triangle", "--backend", "kinematic", "--no-video", "--out", str(out),
                        *extra], env, stderr=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        pids = _running(proc)
        time.sleep(after_s)
        stop_it(proc, pids)
        stopped = time.monotonic()
        proc.wait(timeout=60)
        ended = time.monotonic() - stopped
        proc.reader.join(timeout=10)
        return proc, pids, ended, "".join(proc.rest)
    finally:
        stop(proc)


def test_a_killed_robot_ends_the_run_in_order_naming_it(ros_domain, tmp_path):
    out = tmp_path / "killed"
    proc, pids, ended, stderr = _stopped_launch(ros_domain, out, lambda proc, pids: os.kill(pids[1], signal.SIGKILL))
    assert proc.returncode == 1, stderr
    assert ended < 5.0, f"the run ended {ended:.1f} s after the kill"
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["end_reason"] == "error"
    assert metrics["end_detail"].startswith(f"robot 1 (pid {pids[1]}) killed by SIGKILL")
    log = np.load(out / "log.npz")
    assert 0 < len(log["t"]) == metrics["steps"]   # the steps before the kill, logged
    assert all(_gone(pid) for pid in pids.values())   # the other robots were stopped


def test_a_robot_that_stops_answering_ends_the_run_after_the_lockstep_timeout(ros_domain, tmp_path):
    """SIGSTOP: the process is there but silent; after --timeout s without its cmd_vel the run ends
    in order naming it, and the launcher's stop (SIGTERM, SIGKILL after 5 s) removes it."""
    out = tmp_path / "silent"
    proc, pids, ended, stderr = _stopped_launch(ros_domain, out, lambda proc, pids: os.kill(pids[1], signal.SIGSTOP),
                                                "--timeout", "2")
    assert proc.returncode == 1, stderr
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["end_reason"] == "error"
    assert re.fullmatch(r"robot 1: no cmd_vel for step \d+ \(t = [\d.]+ s\) within 2 s \(lockstep timeout\)",
                        metrics["end_detail"]), metrics["end_detail"]
    assert 2.0 <= ended < 20.0
    assert len(np.load(out / "log.npz")["t"]) == metrics["steps"] > 0
    assert all(_gone(pid) for pid in pids.values())


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_signal_stops_the_launch_and_every_robot(ros_domain, tmp_path, signum):
    out = tmp_path / "stopped"
    proc, pids, ended, stderr = _stopped_launch(ros_domain, out, lambda proc, pids: proc.send_signal(signum))
    assert proc.returncode == 128 + signum, stderr
    assert ended < 10.0, f"the launch ended {ended:.1f} s after the signal"   # robots get SIGTERM, SIGKILL after 5 s
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["end_reason"] == "interrupted" and len(np.load(out / "log.npz")["t"]) > 0
    assert all(_gone(pid) for pid in pids.values())


def test_a_signal_at_the_running_line_ends_the_run_in_order(ros_domain, tmp_path):
    """The line says the loop is under way (its signal handling in place): a SIGINT the moment it
    appears still gives an interrupted run's metrics and log, however slow the set-up was."""
    out = tmp_path / "at-once"
    proc, pids, ended, stderr = _stopped_launch(ros_domain, out, lambda proc, pids: proc.send_signal(signal.SIGINT),
                                                after_s=0.0)
    assert proc.returncode == 128 + signal.SIGINT, stderr
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["end_reason"] == "interrupted"
    assert len(np.load(out / "log.npz")["t"]) == metrics["steps"]
    assert all(_gone(pid) for pid in pids.values())


def test_realtime_launch_reports_latency_and_late_commands(ros_domain, tmp_path):
    proc, out = _launch(ros_domain, tmp_path, "carry_triangle", ["--backend", "kinematic", *SHORT], "--realtime")
    assert proc.returncode == 0, proc.stderr[-2000:]
    r = json.loads((out / "metrics.json").read_text())["ros2"]
    assert r["mode"] == "realtime"
    lat = r["latency_ms"]
    assert 0 < lat["p50"] <= lat["p99"] <= lat["max"]
    # every robot-step had a command in time or was counted late (its last command held)
    assert r["late_commands"] >= 0 and r["steps"] * r["robots"] - r["late_commands"] <= r["commands"]
    assert len(r["latency_ms"]) == 3 and r["cpu_ms_per_step"]["world"] > 0 and r["cpu_ms_per_step"]["robots"] > 0


def test_robot_nodes_drive_a_standin_hardware_to_a_formation(ros_domain):
    """No world node: a plain unicycle integrator outside the package speaks cmd_vel and odom on its
    own topic names (/tb_i/...), remapped onto the nodes' as a real robot's are; the coordinator
    node and the robot nodes (real time) drive it until the formation is complete."""
    args = ["carry_triangle", "--backend", "kinematic", *SHORT]
    scenario = _scenario("carry_triangle", args[1:])
    m = scenario.robots.count
    start_pose = build.prepare(scenario, np.random.default_rng(scenario.seed)).start_pose
    hardware = start([sys.executable, str(HERE / "hardware_standin.py"), "--name", "tb",
                      "--start", json.dumps(start_pose.tolist())], ros_domain)

    def remap(i, kinds):
        return [a for kind in kinds for a in ("-r", f"/robot_{i}/{kind}:=/tb_{i}/{kind}")]

    robots = [start(CLI + ["ros2", "robot", *args, "--robot", str(i), "--realtime", "--watch-parent",
                           "--ros-args", *remap(i, ("odom", "cmd_vel"))], ros_domain) for i in range(m)]
    try:
        coordinator = subprocess.run(CLI + ["ros2", "coordinator", *args, "--ros-args",
                                            *(a for i in range(m) for a in remap(i, ("odom",)))],
                                     env=ros_domain, capture_output=True, text=True, timeout=LAUNCH_TIMEOUT_S)
    finally:
        stop(hardware, *robots)
    assert coordinator.returncode == 0, coordinator.stderr[-2000:]
    assert "carry_triangle: completed" in coordinator.stderr
