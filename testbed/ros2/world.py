"""The world node: the testbed's own loop (``testbed.runner.run``) with the trackers on the robots.

``RemoteTrackers`` stands in for the scenario's tracker in ``testbed.loop.Simulation``: its
``command`` sends each robot node its measured pose (``/robot_I/odom``) and its reference
(``/robot_I/reference``), then waits for every robot's ``/robot_I/cmd_vel`` and returns them as
the tracker's (v, ω). Everything else of a step (sensing, the coordinator, saturation, the
safety filter, the plant, the log, the video, completion) is the in-process run's, unchanged;
with the robots computing the same numbers on their own rows, a lockstep run's log equals the
in-process run's (docs/ros2.md says when and why it can differ).

Lockstep (default): the step waits until every robot has answered this step (re-sending the
step's messages to a robot silent for ``resend_s``); a robot process that died (``watch``) or
stays silent for ``timeout_s`` ends the run in order (``StopRun``: end_reason error, the detail
names the robot). Real time: steps start on the wall clock every control period; a robot that
has not answered the step within half a period is late: its last command applies again and the
late command is counted. A real-time robot node reads only the newest reference (it skips stale
ones when it falls behind), so which step a command answers is read from the ρ it publishes
right after it, stamped with that step's stamp; every answer's latency (from the step's messages
to its ρ's arrival) goes into metrics.json.

Imports rclpy: import only after ``testbed.ros2.environment.ensure_loadable()``.
"""

from __future__ import annotations

import sys
import time
from typing import Callable

import numpy as np
import rclpy
from geometry_msgs.msg import Twist, Vector3Stamped
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from visualization_msgs.msg import MarkerArray

from testbed.interop import topics
from testbed.loop import StopRun
from testbed.ros2 import messages as M
from testbed.ros2 import wire

MARKER_PERIOD_S = 0.1   # markers at ≤ 10 Hz of sim time: enough for RViz, cheap for 30 robots


class RemoteTrackers:
    """A ``controllers.protocols.TrackerLaw`` whose rows are computed by robot nodes over ROS 2.

    node: the world's rclpy node; m: robots; dt: control period (s); realtime: step on the wall
    clock; timeout_s: lockstep wait for a silent robot before the run ends; watch: called while
    waiting, returns a one-line reason when a robot process is gone (the launcher's), else None;
    robots_cpu: returns the CPU seconds the robot processes used so far (the launcher's; for
    ``cpu_ms_per_step`` in the report).
    """

    def __init__(self, node, m: int, dt: float, *, realtime: bool = False, timeout_s: float = 10.0,
                 resend_s: float = 1.0, watch: Callable[[], str | None] | None = None,
                 robots_cpu: Callable[[], float] | None = None):
        self.node, self.m, self.dt = node, int(m), float(dt)
        self.realtime, self.timeout_s, self.resend_s, self.watch = realtime, float(timeout_s), float(resend_s), watch
        self.executor = M.executor()
        self.executor.add_node(node)
        self.odom = [node.create_publisher(Odometry, topics.odom(i), M.RELIABLE, **M.QUIET_PUBLISHER) for i in range(m)]
        self.reference = [node.create_publisher(Odometry, topics.reference(i), M.RELIABLE, **M.QUIET_PUBLISHER) for i in range(m)]
        # raw: the messages as their bytes (testbed.ros2.wire), read without building rclpy's objects;
        # real time reads best effort (M.REALTIME_WORLD)
        answers = M.REALTIME_WORLD if realtime else M.RELIABLE
        self.cmd_vel = [node.create_subscription(Twist, topics.cmd_vel(i), self._answer(i), answers, raw=True,
                                                 **M.QUIET_SUBSCRIPTION) for i in range(m)]
        if realtime:   # a robot may skip stale references: its ρ, stamped with the step it answers, says which
            self.rho = [node.create_subscription(Vector3Stamped, topics.rho(i), self._answered(i), answers, raw=True,
                                                 **M.QUIET_SUBSCRIPTION) for i in range(m)]
        self.taken = 0                                # messages the callbacks took (cmd_vel and, in real time, rho)
        self.answered = np.full(m, -1)                # real time: the latest step each robot answered (its ρ's stamp)
        self.out = M.Outgoing()                       # the odometry and reference messages as bytes
        self.answers = np.zeros(m, dtype=int)         # cmd_vel messages received from each robot
        self.v, self.omega = np.zeros(m), np.zeros(m)  # the last command of each robot
        self.sent: list[float] = []                   # wall time (monotonic s) each step's messages went out
        self.latency_s: list[float] = []              # arrival − sending of every command
        self.late = 0                                 # commands not there within the window (real time)
        self.inexact = 0                              # headings sent without an exact quaternion
        self.resent = 0
        self.overruns = 0                             # real-time steps that started more than a period late
        self._start = None
        self.sim = None                               # the Simulation, set by Broadcast.on_start
        self.robots_cpu = robots_cpu
        self._cpu = None                              # (world, robots) CPU s at the first step, at step _cpu_steps
        self._cpu_steps = 0

    def _answer(self, i: int):
        def on_cmd_vel(msg: bytes) -> None:
            j = int(self.answers[i])   # lockstep: the j-th command answers the j-th step sent (reliable, in order)
            if not self.realtime and j < len(self.sent):
                self.latency_s.append(time.monotonic() - self.sent[j])
            self.answers[i] = j + 1
            self.taken += 1
            self.v[i], self.omega[i] = wire.twist(msg)
        return on_cmd_vel

    def _answered(self, i: int):
        def on_rho(msg: bytes) -> None:   # published by robot i right after the cmd_vel of that step
            self.taken += 1
            (sec, nanosec), _ = wire.vector3_stamped(msg)
            j = int(round((sec + 1e-9 * nanosec) / self.dt))
            if self.answered[i] < j < len(self.sent):
                self.latency_s.append(time.monotonic() - self.sent[j])
                self.answered[i] = j
        return on_rho

    def wait_for_robots(self, timeout_s: float) -> None:
        """Until every robot node's subscriptions and publisher are matched (discovery); StopRun naming
        the robots still missing after ``timeout_s``."""
        deadline = time.monotonic() + timeout_s
        while True:
            missing = [i for i in range(self.m) if not (self.odom[i].get_subscription_count()
                                                          and self.reference[i].get_subscription_count()
                                                          and self.cmd_vel[i].get_publisher_count())]
            if not missing:
                return
            self._check()
            if time.monotonic() > deadline:
                raise StopRun(f"robot {missing[0]}: its node did not appear within {timeout_s:g} s "
                              f"({len(missing)} of {self.m} robots missing)")
            self.executor.spin_once(timeout_sec=0.05)

    def _check(self) -> None:
        reason = self.watch() if self.watch is not None else None
        if reason:
            raise StopRun(reason)

    def _send(self, k: int, t: float, pose, velocity, omega, ref_position, ref_velocity, robots) -> None:
        for i in robots:
            msg, exact = self.out.odometry(t, pose[i], velocity[i], omega[i])
            self.inexact += not exact
            self.odom[i].publish(msg)
            self.reference[i].publish(self.out.reference(t, ref_position[i], ref_velocity[i]))

    def command(self, pose, velocity, ref_position, ref_velocity):
        k = len(self.sent)
        t = k * self.dt
        if k == 0:
            self._cpu = [self._cpu_now(), None]
        # the yaw rate is not an input of the tracker protocol: the odometry gets the plant's (read-only)
        omega = self.sim.world.sense().omega if self.sim is not None else np.zeros(self.m)
        if self.realtime:
            now = time.monotonic()
            if self._start is None:
                self._start = now
            due = self._start + k * self.dt
            if now < due:
                time.sleep(due - now)
            elif now - due > self.dt:
                self.overruns += 1
        self.sent.append(time.monotonic())
        self._send(k, t, pose, velocity, omega, ref_position, ref_velocity, range(self.m))
        if self.realtime:
            self._collect_realtime(k)
        else:
            self._collect_lockstep(k, t, pose, velocity, omega, ref_position, ref_velocity)
        if k % 30 == 0:   # every 30th step (reading the robots' /proc files costs ~10 µs each): k steps since the first
            self._cpu[1], self._cpu_steps = self._cpu_now(), k
        return self.v.copy(), self.omega.copy()

    def _cpu_now(self) -> tuple[float, float | None]:
        return time.process_time(), (self.robots_cpu() if self.robots_cpu is not None else None)

    def _collect_lockstep(self, k, t, pose, velocity, omega, ref_position, ref_velocity) -> None:
        start = last_sent = time.monotonic()
        while True:
            waiting = np.flatnonzero(self.answers <= k)
            if not len(waiting):
                return
            self._check()
            now = time.monotonic()
            if now - start > self.timeout_s:
                raise StopRun(f"robot {waiting[0]}: no cmd_vel for step {k} (t = {t:.3f} s) within "
                              f"{self.timeout_s:g} s (lockstep timeout)")
            if now - last_sent > self.resend_s:   # a message sent before its reader matched: send again
                self._send(k, t, pose, velocity, omega, ref_position, ref_velocity, waiting)
                self.resent += len(waiting)
                last_sent = now
            self.executor.spin_once(timeout_sec=0.05)

    def _collect_realtime(self, k: int) -> None:
        deadline = self.sent[k] + 0.5 * self.dt
        while (self.answered < k).any():
            self._check()
            left = deadline - time.monotonic()
            taken = self.taken
            self.executor.spin_once(timeout_sec=max(0.0, left))
            if left <= 0 and self.taken == taken:   # past the window and nothing more waiting to be read
                break
        self.late += int((self.answered < k).sum())   # these robots' last commands apply again

    def _cpu_per_step(self) -> dict:
        """CPU ms per step of the world process (its whole step: the loop, the messages, the waiting)
        and of all robot processes together (None when they are not this world's children)."""
        if self._cpu is None or self._cpu[1] is None:
            return {"world": None, "robots": None}
        (w0, r0), (w1, r1) = self._cpu
        if self._cpu_steps == 0:
            return {"world": None, "robots": None}
        steps = self._cpu_steps
        return {"world": 1e3 * (w1 - w0) / steps, "robots": None if r0 is None else 1e3 * (r1 - r0) / steps}

    def report(self) -> dict:
        """The ``ros2`` section of metrics.json."""
        lat = np.asarray(self.latency_s) * 1e3
        pct = (lambda q: float(np.percentile(lat, q))) if len(lat) else (lambda q: None)
        out = {"mode": "realtime" if self.realtime else "lockstep", "robots": self.m, "steps": len(self.sent),
               "commands": int(self.answers.sum()),
               "latency_ms": {"p50": pct(50), "p99": pct(99), "max": float(lat.max()) if len(lat) else None},
               "inexact_headings": self.inexact}
        out["cpu_ms_per_step"] = self._cpu_per_step()
        if self.realtime:
            out.update(late_commands=self.late, overruns=self.overruns)
        else:
            out.update(resent=self.resent)
        return out


class Broadcast:
    """An observer publishing what a step did: ``/clock`` (sim time), ``/payload/odom``,
    ``/formation/markers``. Reads the ``Step``, changes nothing.

    Last of the run's observers, it says on stderr that the run is under way ("ros2: N robot nodes
    matched, running in lockstep") from ``on_start``: once the results directory is claimed, every
    other observer has started and the loop handles SIGINT and SIGTERM, so a signal after that
    line ends the run in order (log, metrics), as it does in ``run``. Printed before, a signal in
    the set-up found no handler but the launcher's, and left nothing."""

    def __init__(self, node, scenario, robot_radius_m: float, trackers: RemoteTrackers, *, realtime: bool = False):
        self.node, self.trackers, self.radius = node, trackers, float(robot_radius_m)
        self.realtime = realtime
        self.clock = node.create_publisher(Clock, topics.CLOCK, 10, **M.QUIET_PUBLISHER)
        self.payload = node.create_publisher(Odometry, topics.PAYLOAD_ODOM, 10, **M.QUIET_PUBLISHER)
        self.markers = node.create_publisher(MarkerArray, topics.MARKERS, 10, **M.QUIET_PUBLISHER)
        self.every = max(1, int(round(MARKER_PERIOD_S * scenario.rates.control_hz)))
        self._markers = None

    def on_start(self, sim) -> None:
        self.trackers.sim = sim
        print(f"ros2: {self.trackers.m} robot nodes matched, running {'in real time' if self.realtime else 'in lockstep'}",
              file=sys.stderr, flush=True)

    def on_step(self, step) -> None:
        t = step.t   # the step's start time: the stamp of its odom and reference messages
        self.clock.publish(M.clock(t))
        if step.payload_pose is not None:
            self.payload.publish(M.payload_odometry(t, step.payload_pose))
        if step.index % self.every == 0:
            self._markers = M.markers(t, step.truth.position, step.reference.position, self.radius, into=self._markers)
            self.markers.publish(self._markers)

    def on_end(self, sim, outcome) -> None:
        pass


def run_world(scenario, *, out=None, unique_dir: bool = False, realtime: bool = False, timeout_s: float = 10.0,
              discovery_s: float = 120.0, watch: Callable[[], str | None] | None = None,
              robots_cpu: Callable[[], float] | None = None,
              progress_lines: bool = False):
    """Run ``scenario`` (a resolved ``testbed.scenario.Scenario``) as the world node, with the
    trackers on robot nodes; returns ``testbed.runner.RunResult`` (metrics with a ``ros2``
    section), or raises ``StopRun`` when the robot nodes never appear (nothing written then).

    Results go to ``out`` as ``testbed.runner.run`` writes them (log.npz, metrics.json, plots,
    video); the coordinator runs here, in the world's loop, as in the in-process run.
    """
    import json

    from rclpy.signals import SignalHandlerOptions

    from testbed import build
    from testbed.files import atomic_write
    from testbed.runner import run

    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)   # the loop handles SIGINT / SIGTERM
    try:
        node = rclpy.create_node("formation_world", start_parameter_services=False)
        trackers = RemoteTrackers(node, scenario.robots.count, 1.0 / scenario.rates.control_hz, realtime=realtime,
                                  timeout_s=timeout_s, watch=watch, robots_cpu=robots_cpu)
        trackers.wait_for_robots(discovery_s)
        radius = build.robot_geometry(build.robot_model(scenario)).body_radius_m
        result = run(scenario=scenario, out=out, unique_dir=unique_dir, tracker=trackers,
                     observers=[Broadcast(node, scenario, radius, trackers, realtime=realtime)],
                     progress_lines=progress_lines)
        tracker_type = scenario.tracker.type
        result.metrics["controllers"]["tracker"] = f"{tracker_type} (on {trackers.m} ROS 2 robot nodes)"
        result.metrics["ros2"] = trackers.report()
        if result.directory is not None and (result.directory / "metrics.json").exists():
            atomic_write(result.directory / "metrics.json", json.dumps(result.metrics, indent=2, allow_nan=False) + "\n")
        node.destroy_node()
        return result
    finally:
        rclpy.try_shutdown()
