"""The coordinator node: the scenario's coordination layer for robots without a world node.

With real robots (or any plant publishing ``/robot_I/odom`` and taking ``/robot_I/cmd_vel``) there
is no testbed loop; this node is then the coordination layer the loop would have run. Every
control period (wall clock) it reads the newest odometry of every robot, and makes one step of
the in-process loop's coordination:

    rho = coordinator.tracking_errors(positions)      # ρ_i, m
    reference = coordinator.reference(rho)            # x_id, ẋ_id
    publish /robot_I/reference (stamped now), /formation/markers
    coordinator.advance(rho, dt, reference=reference)

and ends when the run is complete by the testbed's own criterion (``testbed.completion``: the
leader at the path end, every ρ_i and the shape error within ``completion.tolerance``) or after
``duration`` s. The robot nodes (``ros2 robot --realtime``) answer the references. (With a world
node the coordinator runs inside the world's loop instead: docs/ros2.md says why.)

Imports rclpy: import only after ``testbed.ros2.environment.ensure_loadable()``.
"""

from __future__ import annotations

import sys
import time

import numpy as np
import rclpy
from nav_msgs.msg import Odometry
from visualization_msgs.msg import MarkerArray

from testbed.interop import topics
from testbed.ros2 import messages as M


class _OdomWorld:
    """What ``testbed.completion.CompletionCheck`` reads of a world, from the robots' odometry (no payload)."""

    def __init__(self, poses: np.ndarray):
        self.poses = poses

    def sense(self):
        from testbed.worlds import RobotStates

        m = len(self.poses)
        return RobotStates(self.poses.copy(), np.zeros((m, 2)), np.zeros(m))

    def payload_pose(self):
        return None


class _Step:
    payload_pose = None


class CoordinatorNode:
    def __init__(self, node, scenario):
        from testbed import build
        from testbed.completion import CompletionCheck

        self.node, self.scenario = node, scenario
        self.setup = build.prepare(scenario, np.random.default_rng(scenario.seed))
        self.coordinator = self.setup.coordinator
        self.m = scenario.robots.count
        self.dt = 1.0 / scenario.rates.control_hz
        self.poses = np.full((self.m, 3), np.nan)
        self.world = _OdomWorld(self.poses)
        self.complete = CompletionCheck(self.setup, self.world)
        self.references = [node.create_publisher(Odometry, topics.reference(i), M.RELIABLE) for i in range(self.m)]
        self.markers = node.create_publisher(MarkerArray, topics.MARKERS, 10)
        for i in range(self.m):
            node.create_subscription(Odometry, topics.odom(i), self._odom(i), M.RELIABLE)
        self.steps = 0
        self.rho_max = np.nan

    def _odom(self, i: int):
        def on_odom(msg: Odometry) -> None:
            self.poses[i] = M.read_odometry(msg)[0]
        return on_odom

    def step(self) -> bool:
        """One coordination step (once every robot has sent odometry); True when complete."""
        if np.isnan(self.poses).any():
            return False
        c = self.coordinator
        rho = c.tracking_errors(self.poses[:, :2].copy())
        reference = c.reference(rho)
        now = time.time()
        for i in range(self.m):
            self.references[i].publish(M.reference(now, i, reference.position[i], reference.velocity[i]))
        if self.steps % 3 == 0:
            self.markers.publish(M.markers(now, self.poses[:, :2], reference.position, self.setup.robot_radius))
        c.advance(rho, self.dt, reference=reference)
        self.steps += 1
        self.rho_max = float(np.max(rho))
        return bool(self.complete(_Step()))


def main(scenario, *, quiet: bool = False, ros_args=()) -> int:
    """``formation-testbed ros2 coordinator SCENARIO``: 0 when complete, 1 after ``duration`` s without."""
    import signal

    from rclpy.signals import SignalHandlerOptions

    from testbed.ros2.robot import _interrupt

    signal.signal(signal.SIGTERM, _interrupt)
    rclpy.init(args=["formation_coordinator", "--ros-args", *ros_args], signal_handler_options=SignalHandlerOptions.NO)
    reason = "interrupted"
    try:
        node = rclpy.create_node("formation_coordinator", start_parameter_services=False)
        coordinator = CoordinatorNode(node, scenario)
        executor = M.executor()
        executor.add_node(node)
        start = time.monotonic()
        due = start
        reason = "duration"
        while time.monotonic() - start < scenario.duration:
            executor.spin_once(timeout_sec=max(0.0, due - time.monotonic()))
            if time.monotonic() >= due:
                due = max(due + coordinator.dt, time.monotonic())   # behind: no burst of steps
                if coordinator.step():
                    reason = "completed"
                    break
    except KeyboardInterrupt:
        pass
    finally:
        rclpy.try_shutdown()
    if not quiet:
        print(f"{scenario.name}: {reason} after {coordinator.steps} coordination steps "
              f"({coordinator.steps * coordinator.dt:.1f} s), path {coordinator.coordinator.s0:.2f} of "
              f"{coordinator.setup.path.length:.2f} m, max ρ {coordinator.rho_max:.3f} m", file=sys.stderr)
    return {"completed": 0, "duration": 1}.get(reason, 130)
