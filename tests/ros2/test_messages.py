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
