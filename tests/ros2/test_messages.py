"""``testbed.ros2.messages``: what the nodes put in a ROS 2 message is what the other side reads back.

rclpy loads only with the wheels' library path (``testbed.ros2.environment.ros_env``), which this
process may lack, so the checks run in one child process started with it; no ROS graph is needed.
The nodes that exchange these messages are run end to end by tests/ros2/test_ros2_runs.py.
"""

import subprocess
import sys
import textwrap

from testbed.ros2.environment import ros_env

CHECKS = textwrap.dedent("""
    import math
    from testbed.ros2.messages import (odometry, read_odometry, read_reference, reference, robot_frame,
                                       seconds, stamp, twist)

    # a stamp holds the time to the nanosecond, and never 10^9 nanoseconds (a rounding carried over)
    for t in (0.0, 1.5, 12.345678912, 2.9999999999):
        s = stamp(t)
        assert 0 <= s.nanosec <= 999_999_999 and abs(seconds(s) - t) <= 1e-9, (t, s)

    # the world's odometry: pose and world-frame velocity back as sent, the heading exactly
    for theta in (0.0, 0.5, -2.0, math.pi):
        msg, exact = odometry(3.25, 2, (1.5, -0.25, theta), (0.3, -0.1), 0.7)
        (x, y, th), velocity = read_odometry(msg)
        assert (x, y, velocity) == (1.5, -0.25, (0.3, -0.1)) and msg.twist.twist.angular.z == 0.7
        assert exact and th == theta, (theta, th)
        assert seconds(msg.header.stamp) == 3.25

    # a real robot's odometry has its twist in its own frame: turned into the world's by its heading
    msg, _ = odometry(0.0, 0, (0.0, 0.0, math.pi / 2), (1.0, 0.0), 0.0)
    msg.child_frame_id = robot_frame(0) + "/base_link"
    (_, _, th), (vx, vy) = read_odometry(msg)
    assert abs(vx) < 1e-12 and abs(vy - 1.0) < 1e-12, (vx, vy)

    # a reference and a command carry their values unchanged
    assert read_reference(reference(1.0, 1, (2.0, 3.0), (0.5, -0.5))) == ((2.0, 3.0), (0.5, -0.5))
    cmd = twist(0.25, -1.5)
    assert (cmd.linear.x, cmd.angular.z, cmd.linear.y) == (0.25, -1.5, 0.0)
    assert robot_frame(3) == "robot_3"
    print("ok")
""")


def test_messages_carry_poses_velocities_references_and_commands_unchanged():
    proc = subprocess.run([sys.executable, "-c", CHECKS], env=ros_env(), capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0 and proc.stdout.strip() == "ok", proc.stderr

CDR_CHECKS = textwrap.dedent("""
    import math, struct
    from builtin_interfaces.msg import Time
    from geometry_msgs.msg import Twist, Vector3Stamped
    from nav_msgs.msg import Odometry
    from rclpy.serialization import deserialize_message, serialize_message
    from testbed.ros2 import wire
    from testbed.ros2.messages import (Outgoing, odometry, read_odometry, read_odometry_bytes, read_reference,
                                       read_reference_bytes, reference, rho, twist)

    # what the nodes publish as bytes is the message the objects give, field for field
    out = Outgoing()
    for t, pose, vel, w in ((0.0, (0.0, 0.0, 0.0), (0.0, 0.0), 0.0), (3.25, (1.5, -0.25, -2.0), (0.3, -0.1), 0.7),
                            (12.345678912, (-1e3, 7.0, math.pi), (1e-300, -5.0), -1.5)):
        raw, exact = out.odometry(t, pose, vel, w)
        msg, exact_msg = odometry(t, 0, pose, vel, w)
        assert deserialize_message(raw, Odometry) == msg and exact == exact_msg, (t, pose)
        assert deserialize_message(out.reference(t, pose[:2], vel), Odometry) == reference(t, 0, pose[:2], vel)
        assert deserialize_message(out.twist(vel[0], w), Twist) == twist(vel[0], w)
        assert deserialize_message(out.rho((3, 5), vel[1]), Vector3Stamped) == rho(Time(sec=3, nanosec=5), vel[1])

    # any publisher's Odometry is read as read_odometry reads the object: frame names of every
    # length (each padding before the doubles), a twist in the robot's frame or in the world's
    for n in range(10):
        for child in ("", "b" * n, "w" * n):
            msg, _ = odometry(1.0 + n, 0, (0.5 * n, -1.0, 0.1 * n - 0.4), (0.2, -0.3), 0.05)
            msg.header.frame_id, msg.child_frame_id = "w" * n, child
            msg.pose.pose.position.z, msg.twist.twist.linear.z = 9.0, 8.0     # read nowhere: must not shift a field
            msg.pose.covariance[0] = msg.twist.covariance[35] = 7.0
            view = wire.OdometryView(serialize_message(msg))
            assert read_odometry_bytes(view) == read_odometry(msg), (n, child)
            assert read_reference_bytes(view) == read_reference(msg)
            assert view.stamp == (1 + n, 0) and (view.frame_id, view.child_frame_id) == ("w" * n, child)
        v = Vector3Stamped()
        v.header.frame_id, v.header.stamp.sec, v.header.stamp.nanosec, v.vector.x = "f" * n, 4, 999_999_999, -0.125
        assert wire.vector3_stamped(serialize_message(v)) == ((4, 999_999_999), -0.125) and wire.stamp(serialize_message(v)) == (4, 999_999_999)
        tw = Twist()
        tw.linear.x, tw.linear.y, tw.angular.x, tw.angular.z = 0.5, 1.0, 2.0, -0.75
        assert wire.twist(serialize_message(tw)) == (0.5, -0.75)

    # big-endian CDR and XCDR2 (8-byte values aligned to 4): an Odometry encoded by hand in each
    def encode(rep, order, align8, sec, nanosec, frame, child, doubles):
        body = bytearray(struct.pack(order + "iI", sec, nanosec))
        for s in (frame, child):
            body += bytes(-len(body) % 4) + struct.pack(order + "I", len(s) + 1) + s.encode() + b"\\0"
        body += bytes(-len(body) % align8) + struct.pack(order + f"{len(doubles)}d", *doubles)
        return struct.pack(">H", rep) + b"\\0\\0" + bytes(body)
    doubles = [1.5, -2.5, 0.0, 0.0, 0.0, 0.6, 0.8] + [0.0] * 36 + [0.25, -0.5, 0.0, 0.0, 0.0, 0.1] + [0.0] * 36
    msg, _ = odometry(2.5, 0, (1.5, -2.5, 0.0), (0.25, -0.5), 0.1)
    msg.pose.pose.orientation.z, msg.pose.pose.orientation.w = 0.6, 0.8
    msg.header.frame_id, msg.child_frame_id = "odom", "base"
    le = encode(0x0001, "<", 8, 2, 500_000_000, "odom", "base", doubles)
    assert deserialize_message(le, Odometry) == msg      # the hand encoder agrees with rclpy's reader
    for rep, order, align8 in ((0x0000, ">", 8), (0x0006, ">", 4), (0x0007, "<", 4)):
        for frame in ("odom", "od", "o"):
            raw = encode(rep, order, align8, 2, 500_000_000, frame, "base", doubles)
            view = wire.OdometryView(raw)
            assert (view.stamp, view.frame_id, view.position, view.orientation, view.linear) == \\
                ((2, 500_000_000), frame, (1.5, -2.5), (0.0, 0.0, 0.6, 0.8), (0.25, -0.5)), (rep, frame)
    print("ok")
""")


def test_the_hot_paths_bytes_are_the_messages_and_read_as_rclpy_reads_them():
    """The nodes publish bytes and read raw subscriptions (testbed.ros2.wire): the bytes sent
    deserialize to the messages the object builders give, and serialized messages of any
    layout (frame names of every length, big-endian CDR, XCDR2) read back as the objects do."""
    proc = subprocess.run([sys.executable, "-c", CDR_CHECKS], env=ros_env(), capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0 and proc.stdout.strip() == "ok", proc.stderr
