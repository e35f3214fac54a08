"""The robot node: the scenario's tracker on one robot, the unit a user deploys on a real robot.

It subscribes to ``/robot_I/odom`` (its measured pose: the world's, or a real robot's odometry
remapped there) and ``/robot_I/reference`` (x_Id, ẋ_Id from the world or the coordinator node),
and answers each reference with one ``/robot_I/cmd_vel`` — the tracker's ``command`` called on
its own row, the same call the in-process loop makes on all rows — and its ρ_I = ‖x_I − x_Id‖ on
``/robot_I/rho``, stamped with the reference's stamp.

Lockstep (default): a reference is answered with the odometry of the same stamp (the world sends
both for each step; whichever comes second triggers the answer). Real time (``realtime=True``,
with a real robot or ``--realtime`` worlds): each reference is answered at once with the newest
odometry, and the command is saturated to the scenario's robot limits (no world does it).

Imports rclpy: import only after ``testbed.ros2.environment.ensure_loadable()``.
"""

from __future__ import annotations

import math
import os
import sys

import numpy as np
import rclpy
from geometry_msgs.msg import Twist, Vector3Stamped
from nav_msgs.msg import Odometry

from controllers.tracking import saturate
from testbed.interop import topics
from testbed.ros2 import messages as M
from testbed.ros2 import wire
from testbed.ros2.rows import RowTracker, scenario_tracker


class RobotNode:
    """Wires robot i's topics to its ``RowTracker``; ``realtime`` see the module notes."""

    def __init__(self, node, i: int, tracker: RowTracker, limits=(math.inf, math.inf), *, realtime: bool = False,
                 odom_qos=M.RELIABLE):
        self.node, self.i, self.tracker, self.limits, self.realtime = node, int(i), tracker, limits, realtime
        self.cmd_vel = node.create_publisher(Twist, topics.cmd_vel(i), M.RELIABLE, **M.QUIET_PUBLISHER)
        self.rho = node.create_publisher(Vector3Stamped, topics.rho(i), M.RELIABLE, **M.QUIET_PUBLISHER)
        # raw: the messages as their bytes, read by testbed.ros2.wire (not built as rclpy's objects)
        node.create_subscription(Odometry, topics.odom(i), self.on_odom, odom_qos, raw=True)
        node.create_subscription(Odometry, topics.reference(i), self.on_reference,
                                 M.LATEST_BEST_EFFORT if realtime else M.RELIABLE, raw=True, **M.QUIET_SUBSCRIPTION)
        self.out = M.Outgoing()   # cmd_vel and rho as bytes
        self.odom = None          # the newest odometry (a wire.OdometryView)
        self.pending = None       # a reference not answered yet (lockstep: its odometry not here yet)
        self.references = self.commands = 0   # received, sent (the summary line at the end)
        self.answered = None      # (sec, nanosec) of the last reference answered
        self.queue = []           # commands waiting for the world's cmd_vel subscription to match
        self.retry = node.create_timer(0.05, self.flush)   # runs only while commands wait for the match
        self.retry.cancel()

    def on_odom(self, buf: bytes) -> None:
        self.odom = msg = wire.OdometryView(buf)
        if self.pending is not None and msg.stamp == self.pending.stamp:
            self._answer(self.pending)

    def on_reference(self, buf: bytes) -> None:
        self.references += 1
        msg = wire.OdometryView(buf)
        if msg.stamp == self.answered:   # the world sent a step again: answered already
            return
        if self.realtime or (self.odom is not None and self.odom.stamp == msg.stamp):
            self._answer(msg)
        else:
            self.pending = msg

    def _answer(self, ref: wire.OdometryView) -> None:
        self.pending = None
        self.answered = ref.stamp
        position, ref_velocity = M.read_reference_bytes(ref)
        if self.odom is None:   # real time before the first odometry: stand still
            v = omega = 0.0
            rho = math.nan
        else:
            pose, velocity = M.read_odometry_bytes(self.odom)
            v, omega = self.tracker.command(pose, velocity, position, ref_velocity)
            rho = math.hypot(pose[0] - position[0], pose[1] - position[1])
            if self.realtime:
                sv, so = saturate(np.array([v]), np.array([omega]), *self.limits)
                v, omega = float(sv[0]), float(so[0])
        self.queue.append((self.out.twist(v, omega), self.out.rho(ref.stamp, rho)))
        self.flush()

    def flush(self) -> None:
        if self.queue and not self.cmd_vel.get_subscription_count():
            if self.retry.is_canceled():
                self.retry.reset()
            return
        self.retry.cancel()
        if self.queue:
            for command, rho in self.queue:
                self.cmd_vel.publish(command)
                self.commands += 1
                self.rho.publish(rho)
            self.queue.clear()


def spin(node, *, watch_parent: bool = False) -> None:
    """Spin until SIGINT / SIGTERM (KeyboardInterrupt) or, with ``watch_parent``, until the
    process that started this one is gone (the launcher: no robot outlives its run)."""
    parent = os.getppid()
    executor = M.executor()
    executor.add_node(node)
    while rclpy.ok():
        executor.spin_once(timeout_sec=0.2)
        if watch_parent and os.getppid() != parent:
            return


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def main(scenario, i: int, *, realtime: bool = False, watch_parent: bool = False, odom_best_effort: bool = False,
         ros_args=()) -> int:
    """``formation-testbed ros2 robot SCENARIO --robot I``."""
    import signal

    from rclpy.signals import SignalHandlerOptions

    tracker, limits = scenario_tracker(scenario, i)
    signal.signal(signal.SIGTERM, _interrupt)
    robot = None
    rclpy.init(args=["formation_robot", "--ros-args", *ros_args], signal_handler_options=SignalHandlerOptions.NO)
    try:
        node = rclpy.create_node(f"formation_robot_{i}", start_parameter_services=False)
        odom_qos = (M.LATEST_BEST_EFFORT if realtime else M.BEST_EFFORT if odom_best_effort else M.RELIABLE)
        robot = RobotNode(node, i, tracker, limits, realtime=realtime, odom_qos=odom_qos)
        print(f"ros2: robot {i} up ({'real time' if realtime else 'lockstep'})", file=sys.stderr, flush=True)
        spin(node, watch_parent=watch_parent)
    except KeyboardInterrupt:
        pass
    finally:
        rclpy.try_shutdown()
    if robot is not None:
        print(f"ros2: robot {i}: {robot.references} references, {robot.commands} commands", file=sys.stderr, flush=True)
    return 0
