"""The standard messages of a run (``testbed.interop.topics`` names them), built and read here.

Imports rclpy's message packages: import this module only after
``testbed.ros2.environment.ensure_loadable()``.
"""

from __future__ import annotations

import math
import os

import rclpy.executors
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Twist, Vector3Stamped
from nav_msgs.msg import Odometry
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from visualization_msgs.msg import Marker, MarkerArray

from testbed.interop import topics
from testbed.ros2 import wire
from testbed.ros2.encoding import heading_quaternion, to_world, yaw

RELIABLE = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST)
"""What every node publishes, and reads in lockstep: reliable, the last 10 (lockstep has one message
in flight per topic)."""
BEST_EFFORT = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT, history=HistoryPolicy.KEEP_LAST)
"""A robot base's odometry published with the sensor QoS (``ros2 robot --odom-best-effort``)."""
LATEST_BEST_EFFORT = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT, history=HistoryPolicy.KEEP_LAST)
"""What a real-time robot node reads: its reference and odometry, the newest only (a node that fell
behind skips the stale ones instead of answering each of them late), best effort. The
publishers stay reliable (a reliable reader elsewhere still gets every message); a best-effort
reader matches them and any robot base's odometry, and spares each message the acknowledgement
protocol (ACKNACKs and heartbeats: wake-ups of the DDS threads in both processes). A message lost is a reference not answered: the world counts that command late, as
it would a command sent again after a loss, which arrives late anyway."""
REALTIME_WORLD = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT, history=HistoryPolicy.KEEP_LAST)
"""What a real-time world reads: every robot's cmd_vel and rho, best effort (as above)."""

QUIET_PUBLISHER = {"event_callbacks": PublisherEventCallbacks(use_default_callbacks=False)}
QUIET_SUBSCRIPTION = {"event_callbacks": SubscriptionEventCallbacks(use_default_callbacks=False)}
"""``create_publisher`` / ``create_subscription`` keywords: no QoS-event handlers (rclpy's default
adds two per topic, each a wait-set entry every executor turn: with 10 robots the world's wait
set then holds ~70 more entries). For the topics between the testbed's own nodes, whose QoS
always match; a robot node's odometry keeps them (a robot base's QoS may not match: rclpy warns)."""


def executor():
    """rclpy's EventsExecutor (its C++ executor: ~40 % less CPU per message than the
    SingleThreadedExecutor, measured here), or the SingleThreadedExecutor where rclpy has none, or
    with ``FORMATION_TESTBED_ROS2_EXECUTOR=single``."""
    if os.environ.get("FORMATION_TESTBED_ROS2_EXECUTOR", "events") != "single":
        try:
            from rclpy.experimental import EventsExecutor
        except ImportError:
            pass
        else:
            return EventsExecutor()
    return rclpy.executors.SingleThreadedExecutor()


def stamp(t_s: float) -> Time:
    """A builtin_interfaces/Time of ``t_s`` seconds (sim time, or wall time in real time)."""
    return _set_stamp(Time(), t_s)


def _set_stamp(time: Time, t_s: float) -> Time:
    time.sec, time.nanosec = _sec_nanosec(t_s)
    return time


def seconds(time: Time) -> float:
    return time.sec + 1e-9 * time.nanosec


def robot_frame(i: int) -> str:
    return f"robot_{int(i)}"


def odometry(t_s: float, i: int, pose, velocity, omega: float, into: Odometry | None = None) -> tuple[Odometry, bool]:
    """(robot i's odom, exact): pose (x m, y m, θ rad), world-frame velocity (m/s) and yaw rate (rad/s).

    The twist is given in the world frame (``child_frame_id`` = the world frame, see
    ``testbed.ros2.encoding``) and the heading as the quaternion that decodes to θ exactly;
    ``exact`` is False when none does. ``into``: a message of an earlier step to fill instead of a
    new one (publishing copies it; a new Odometry costs ~0.1 ms, its covariance arrays included).
    """
    msg = into if into is not None else world_odometry()
    _set_stamp(msg.header.stamp, t_s)
    msg.pose.pose.position.x, msg.pose.pose.position.y = float(pose[0]), float(pose[1])
    (qx, qy, qz, qw), exact = heading_quaternion(float(pose[2]))
    o = msg.pose.pose.orientation
    o.x, o.y, o.z, o.w = qx, qy, qz, qw
    msg.twist.twist.linear.x, msg.twist.twist.linear.y = float(velocity[0]), float(velocity[1])
    msg.twist.twist.angular.z = float(omega)
    return msg, exact


def read_odometry(msg: Odometry) -> tuple[tuple[float, float, float], tuple[float, float]]:
    """((x, y, θ), (ẋ, ẏ)) in the world frame from any robot's odometry: a real robot's twist is
    in its own frame (``child_frame_id`` its base frame) and is turned with θ; the testbed
    world's is in the world frame already (``child_frame_id`` equal to ``header.frame_id``)."""
    p, o, lin = msg.pose.pose.position, msg.pose.pose.orientation, msg.twist.twist.linear
    return _world_pose_velocity(msg.header.frame_id, msg.child_frame_id, (p.x, p.y), (o.x, o.y, o.z, o.w),
                                (lin.x, lin.y))


def read_odometry_bytes(view: wire.OdometryView) -> tuple[tuple[float, float, float], tuple[float, float]]:
    """``read_odometry`` of a serialized Odometry (a ``raw=True`` subscription's message)."""
    return _world_pose_velocity(view.frame_id, view.child_frame_id, view.position, view.orientation, view.linear)


def _world_pose_velocity(frame_id, child_frame_id, position, orientation, linear):
    theta = yaw(*orientation)
    if child_frame_id and child_frame_id == frame_id:
        velocity = (linear[0], linear[1])
    else:
        velocity = to_world(theta, linear[0], linear[1])
    return (position[0], position[1], theta), velocity


def world_odometry() -> Odometry:
    """An Odometry in the world frame, its twist too (``child_frame_id`` = ``header.frame_id``)."""
    msg = Odometry()
    msg.header.frame_id = topics.FRAME
    msg.child_frame_id = topics.FRAME   # the twist is in the world frame
    return msg


def reference(t_s: float, i: int, position, velocity, into: Odometry | None = None) -> Odometry:
    """Robot i's reference: x_id in pose.position, ẋ_id (world frame, m/s) in twist.linear.
    ``into``: as ``odometry``'s."""
    msg = into if into is not None else world_odometry()
    _set_stamp(msg.header.stamp, t_s)
    msg.pose.pose.position.x, msg.pose.pose.position.y = float(position[0]), float(position[1])
    msg.pose.pose.orientation.w = 1.0
    msg.twist.twist.linear.x, msg.twist.twist.linear.y = float(velocity[0]), float(velocity[1])
    return msg


def read_reference(msg: Odometry) -> tuple[tuple[float, float], tuple[float, float]]:
    p, lin = msg.pose.pose.position, msg.twist.twist.linear
    return (p.x, p.y), (lin.x, lin.y)


def read_reference_bytes(view: wire.OdometryView) -> tuple[tuple[float, float], tuple[float, float]]:
    """``read_reference`` of a serialized Odometry."""
    return view.position, view.linear


def _sec_nanosec(t_s: float) -> tuple[int, int]:
    sec = math.floor(t_s)
    return int(sec), min(int(round((t_s - sec) * 1e9)), 999_999_999)


class Outgoing:
    """The hot path's messages as bytes (``testbed.ros2.wire``): one template each, its numbers
    written before every publish (rclpy publishes ``bytes`` as they are: no conversion, no
    serialization). The same bytes ``odometry``, ``reference``, ``twist`` and ``rho`` give."""

    def __init__(self):
        self._odometry = wire.Template(world_odometry(), wire.ODOMETRY_FIELDS)
        ref = world_odometry()
        ref.pose.pose.orientation.w = 1.0
        self._reference = wire.Template(ref, wire.REFERENCE_FIELDS)
        self._twist = wire.Template(Twist(), wire.TWIST_FIELDS)
        rho_msg = Vector3Stamped()
        rho_msg.header.frame_id = topics.FRAME
        self._rho = wire.Template(rho_msg, wire.RHO_FIELDS)

    def odometry(self, t_s: float, pose, velocity, omega: float) -> tuple[bytes, bool]:
        """(``odometry``'s message as bytes, exact)."""
        sec, nanosec = _sec_nanosec(t_s)
        (qx, qy, qz, qw), exact = heading_quaternion(float(pose[2]))
        return self._odometry.write(sec=sec, nanosec=nanosec, x=float(pose[0]), y=float(pose[1]), qx=qx, qy=qy,
                                    qz=qz, qw=qw, vx=float(velocity[0]), vy=float(velocity[1]),
                                    wz=float(omega)), exact

    def reference(self, t_s: float, position, velocity) -> bytes:
        sec, nanosec = _sec_nanosec(t_s)
        return self._reference.write(sec=sec, nanosec=nanosec, x=float(position[0]), y=float(position[1]),
                                     vx=float(velocity[0]), vy=float(velocity[1]))

    def twist(self, v: float, omega: float) -> bytes:
        return self._twist.write(v=float(v), omega=float(omega))

    def rho(self, stamp_sec_nanosec: tuple[int, int], value_m: float) -> bytes:
        sec, nanosec = stamp_sec_nanosec
        return self._rho.write(sec=sec, nanosec=nanosec, rho=float(value_m))


def twist(v: float, omega: float, into: Twist | None = None) -> Twist:
    """cmd_vel: linear.x = v (m/s), angular.z = ω (rad/s). ``into``: as ``odometry``'s."""
    msg = into if into is not None else Twist()
    msg.linear.x, msg.angular.z = float(v), float(omega)
    return msg


def rho(stamp_msg: Time, value_m: float, into: Vector3Stamped | None = None) -> Vector3Stamped:
    msg = into if into is not None else Vector3Stamped()
    msg.header.stamp.sec, msg.header.stamp.nanosec = stamp_msg.sec, stamp_msg.nanosec
    msg.header.frame_id = topics.FRAME
    msg.vector.x = float(value_m)
    return msg


def clock(t_s: float) -> Clock:
    return Clock(clock=stamp(t_s))


def payload_odometry(t_s: float, pose) -> Odometry:
    """The payload's odometry from the world's (7,) pose: position (m) and quaternion (x, y, z, w)."""
    msg = Odometry()
    msg.header.stamp = stamp(t_s)
    msg.header.frame_id = topics.FRAME
    msg.child_frame_id = "payload"
    p, o = msg.pose.pose.position, msg.pose.pose.orientation
    p.x, p.y, p.z = (float(a) for a in pose[:3])
    o.x, o.y, o.z, o.w = (float(a) for a in pose[3:7])
    return msg


def markers(t_s: float, positions, references, radius_m: float, into: MarkerArray | None = None) -> MarkerArray:
    """RViz / Foxglove markers: each robot a cylinder (namespace ``robots``), each reference x_id a
    small sphere (``references``), both with id = the robot's index. ``into``: the array of an
    earlier call with as many robots, whose markers get the new stamp and positions (a Marker costs
    ~0.1 ms to make)."""
    groups = (("robots", positions, 2.0 * radius_m, (0.2, 0.4, 0.9)),
              ("references", references, 0.5 * radius_m, (0.9, 0.3, 0.2)))
    if into is not None:
        sec_nsec = stamp(t_s)
        ms = iter(into.markers)
        for _, points, _, _ in groups:
            for x, y in points:
                m = next(ms)
                m.header.stamp.sec, m.header.stamp.nanosec = sec_nsec.sec, sec_nsec.nanosec
                m.pose.position.x, m.pose.position.y = float(x), float(y)
        return into
    out = MarkerArray()
    when = stamp(t_s)
    for ns, points, size, colour in groups:
        for i, (x, y) in enumerate(points):
            m = Marker()
            m.header.stamp = when
            m.header.frame_id = topics.FRAME
            m.ns, m.id = ns, i
            m.type = Marker.CYLINDER if ns == "robots" else Marker.SPHERE
            m.action = Marker.ADD
            m.pose.position.x, m.pose.position.y = float(x), float(y)
            m.pose.orientation.w = 1.0
            m.scale.x = m.scale.y = float(size)
            m.scale.z = 0.1 if ns == "robots" else float(size)
            m.color.r, m.color.g, m.color.b = colour
            m.color.a = 1.0
            out.markers.append(m)
    return out
