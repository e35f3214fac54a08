"""ROS 2 nodes: the lockstep real-time factor with 3, 10 and 30 robot processes, and the command
latency in real time (issue #25; targets: 10 robots ≥ 2× real time in lockstep at 30 Hz control,
p99 ≤ 5 ms on one machine).

Each figure is one ``formation-testbed ros2 launch`` (kinematic world, no payload, no video, a
polygon of m robots at 30 Hz control, ``duration`` s simulated), its own DDS domain on this host.
The real-time factor is metrics.json's: simulated time over the wall time of the stepping loop
(process start-up and discovery excluded). Latency: from the world sending a step's odom and
reference to the world taking a robot's answer (lockstep its cmd_vel, real time the ρ it publishes
right after), over every command of the run: a round trip timed on the world's clock.

Run:  python -m benchmarks --only ros2 [--quick]   (or python -m benchmarks.bench_ros2 [--quick])
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

from testbed.ros2.environment import ros_env


def launch(m: int, duration: float, *, realtime: bool = False, domain: int = 0) -> dict:
    env = ros_env()
    env["ROS_DOMAIN_ID"] = str(domain)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "run"
        cmd = [sys.executable, "-m", "testbed", "ros2", "launch", "carry_triangle", "--backend", "kinematic",
               "--no-video", "--quiet", "--out", str(out), "--set", "payload.mode=none", "--set", f"robots.count={m}",
               "--set", "formation.side=0.8", "--set", "rates.control_hz=30", "--set", f"duration={duration}"]
        if realtime:
            cmd.append("--realtime")
        proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=1800)
        if proc.returncode != 0:
            raise RuntimeError(f"ros2 launch ({m} robots) failed: {proc.stderr[-1000:]}")
        return json.loads((out / "metrics.json").read_text())


def _cpu(r: dict) -> str:
    c = r["cpu_ms_per_step"]
    if c["world"] is None:
        return "CPU per step n/a"
    return f"CPU per step: world {c['world']:.2f} ms, robots {c['robots']:.2f} ms together"


def ros2_nodes(quick: bool):
    """Rows for benchmarks/__main__.py. The machine's load average (1 min) before each launch is in the
    note: these figures are wall-clock ones, and on a shared machine they say as much about the load
    as about the nodes; the CPU ms per step (world process, all robot processes) do not."""
    from benchmarks.sections import row

    duration = 4.0 if quick else 10.0
    domain = 150 + os.getpid() % 50
    for m in (3, 10) if quick else (3, 10, 30):
        load = os.getloadavg()[0]
        metrics = launch(m, duration, domain=domain)
        r = metrics["ros2"]
        yield row(f"ros2 lockstep real-time factor, {m} robot processes", metrics["real_time_factor"], "× real time",
                  "≥ 2" if m == 10 else None, f"30 Hz control, {r['steps']} steps; round trip p50 "
                  f"{r['latency_ms']['p50']:.2f} ms; {_cpu(r)}; load average {load:.1f} on {os.cpu_count()} CPUs")
    for m in (3, 10):
        load = os.getloadavg()[0]
        r = launch(m, duration, realtime=True, domain=domain)["ros2"]
        lat = r["latency_ms"]
        yield row(f"ros2 real-time latency p50, {m} robots", lat["p50"], "ms", None, f"load average {load:.1f}")
        yield row(f"ros2 real-time latency p99, {m} robots", lat["p99"], "ms", "≤ 5",
                  f"max {lat['max']:.2f} ms; {r['late_commands']} late of {r['steps'] * r['robots']} commands; "
                  f"{_cpu(r)}; load average {load:.1f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args()
    from benchmarks.sections import format_row

    for r in ros2_nodes(args.quick):
        print(format_row(r), flush=True)


if __name__ == "__main__":
    main()
