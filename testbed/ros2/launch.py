"""``formation-testbed ros2 launch``: the world node here, one process per robot node, all stopped at the end.

The robot processes run ``formation-testbed ros2 robot`` with the same scenario arguments, each in
its own session (a Ctrl-C in the terminal reaches the launcher, which stops them in order, not
the robots first) and watching this process (a robot whose launcher is gone exits). While the
world waits for commands it polls them: a robot process that exits ends the run at once
(``end_reason: error``, the detail naming the robot and how it ended). At the end every robot
gets SIGTERM, and SIGKILL after ``STOP_S``.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

from testbed.ros2.environment import ros_env

STOP_S = 5.0
_TICKS = os.sysconf("SC_CLK_TCK")


def _how(returncode: int) -> str:
    if returncode < 0:
        try:
            return f"killed by {signal.Signals(-returncode).name}"
        except ValueError:
            return f"killed by signal {-returncode}"
    return f"exited with status {returncode}"


def _last_line(path: Path) -> str:
    try:
        lines = [line.strip() for line in path.read_text(errors="replace").splitlines() if line.strip()]
    except OSError:
        return ""
    return lines[-1][:200] if lines else ""


class Robots:
    """The robot processes of one launch; ``lost()`` is the world's ``watch``."""

    def __init__(self, m: int, node_args: list[str], *, realtime: bool, env: dict):
        self.logs = Path(tempfile.mkdtemp(prefix="formation-ros2-"))
        self.procs = []
        for i in range(m):
            cmd = [sys.executable, "-m", "testbed", "ros2", "robot", *node_args, "--robot", str(i), "--watch-parent"]
            if realtime:
                cmd.append("--realtime")
            log = open(self.logs / f"robot_{i}.log", "wb")
            self.procs.append(subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT,
                                               env=env, start_new_session=True))
            log.close()

    def lost(self) -> str | None:
        for i, proc in enumerate(self.procs):
            code = proc.poll()
            if code is not None:
                last = _last_line(self.logs / f"robot_{i}.log")
                return f"robot {i} (pid {proc.pid}) {_how(code)}" + (f": {last}" if last and code > 0 else "")
        return None

    def cpu_s(self) -> float:
        """CPU seconds (user + system) the robot processes used so far (Linux: /proc/PID/stat)."""
        total = 0
        for proc in self.procs:
            try:
                with open(f"/proc/{proc.pid}/stat") as fh:
                    fields = fh.read().rsplit(")", 1)[1].split()
            except (OSError, IndexError):
                continue   # gone: the run is ending anyway
            total += int(fields[11]) + int(fields[12])   # utime, stime (fields 14, 15 of proc(5))
        return total / _TICKS

    def stop(self) -> None:
        for proc in self.procs:
            if proc.poll() is None:
                proc.terminate()
        for proc in self.procs:
            try:
                proc.wait(timeout=STOP_S)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        if os.environ.get("FORMATION_TESTBED_ROS2_LOGS"):   # debugging: keep the robots' output, say where
            print(f"ros2: the robots' output: {self.logs}", file=sys.stderr)
            return
        for path in self.logs.iterdir():
            path.unlink(missing_ok=True)
        self.logs.rmdir()


def launch(scenario, node_args: list[str], *, out, unique_dir: bool, realtime: bool = False, timeout_s: float = 10.0,
           progress_lines: bool = False):
    """Start the robot nodes, run the world node (``testbed.ros2.world.run_world``) with them, stop them.
    ``node_args``: the scenario arguments every node gets (source, --set, --seed, --backend)."""
    from testbed.ros2.world import run_world

    robots = Robots(scenario.robots.count, node_args, realtime=realtime, env=ros_env())
    previous = {sig: signal.signal(sig, _interrupt) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        for i, proc in enumerate(robots.procs):
            print(f"ros2: robot {i}: pid {proc.pid}", file=sys.stderr, flush=True)
        return run_world(scenario, out=out, unique_dir=unique_dir, realtime=realtime, timeout_s=timeout_s,
                         watch=robots.lost, robots_cpu=robots.cpu_s, progress_lines=progress_lines)
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        robots.stop()


class Interrupted(BaseException):
    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum


def _interrupt(signum, frame):   # before the loop (discovery) and after it: the loop has its own
    raise Interrupted(signum)
