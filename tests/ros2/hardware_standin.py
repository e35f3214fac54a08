"""A stand-in for robot hardware, outside the package: plain unicycles that speak only ROS 2.

For each robot i it takes ``/robot_i/cmd_vel`` (geometry_msgs/Twist: linear.x m/s, angular.z
rad/s), integrates x' = v cos θ, y' = v sin θ, θ' = ω at ``--rate`` Hz on the wall clock, and
publishes ``/robot_i/odom`` (nav_msgs/Odometry) as a robot base does: the pose in ``odom``, the
twist in the robot's own frame ``robot_i/base_link``. It imports nothing of the testbed.

    python tests/ros2/hardware_standin.py --start '[[x, y, theta], ...]' [--rate 30] [--name tb]
"""

import argparse
import json
import math
import os
import signal
import sys
import time

import rclpy
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions


def main(argv=None) -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--start", required=True, help="JSON list of [x, y, theta] per robot")
    parser.add_argument("--rate", type=float, default=30.0)
    parser.add_argument("--name", default="robot", help="robot i's topics: /<name>_i/cmd_vel, /<name>_i/odom")
    args = parser.parse_args(argv)
    state = [list(map(float, p)) for p in json.loads(args.start)]
    command = [[0.0, 0.0] for _ in state]

    def stop(signum, frame):
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, stop)
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("hardware_standin")
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    odom = [node.create_publisher(Odometry, f"/{args.name}_{i}/odom", qos) for i in range(len(state))]

    def listener(i):
        def on_cmd_vel(msg):
            command[i] = [msg.linear.x, msg.angular.z]
        return on_cmd_vel

    for i in range(len(state)):
        node.create_subscription(Twist, f"/{args.name}_{i}/cmd_vel", listener(i), qos)
    dt = 1.0 / args.rate
    last = time.monotonic()
    parent = os.getppid()   # the test that started it: no stand-in outlives its test

    def tick():
        nonlocal last
        if os.getppid() != parent:
            raise KeyboardInterrupt
        now = time.monotonic()
        h, last = now - last, now
        stamp = node.get_clock().now().to_msg()
        for i, (x, y, th) in enumerate(state):
            v, w = command[i]
            state[i] = [x + v * math.cos(th) * h, y + v * math.sin(th) * h, th + w * h]
            msg = Odometry()
            msg.header.stamp = stamp
            msg.header.frame_id = "odom"
            msg.child_frame_id = f"robot_{i}/base_link"
            msg.pose.pose.position.x, msg.pose.pose.position.y = state[i][0], state[i][1]
            msg.pose.pose.orientation.z = math.sin(0.5 * state[i][2])
            msg.pose.pose.orientation.w = math.cos(0.5 * state[i][2])
            msg.twist.twist.linear.x, msg.twist.twist.angular.z = v, w
            odom[i].publish(msg)

    node.create_timer(dt, tick)
    try:
        rclpy.spin(node)
    except KeyboardInterrupt:
        pass
    finally:
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
