"""The ROS 2 topic names and message types of a run (issues #25 and #26: names fixed, scripts
outside the repository use them).

One table serves the ROS 2 nodes (``testbed.ros2``), which publish these topics live, and the MCAP
export, which writes the same topics with the same types from a log, so that a Foxglove layout or
a ROS 2 tool made for one works on the other. Standard message types only (no custom IDL).

Robots are numbered from 0, as in the log (``robot_0`` is row 0 of ``log["pose"]``).
"""

from __future__ import annotations

CLOCK = "/clock"                      # rosgraph_msgs/msg/Clock: sim time
PAYLOAD_ODOM = "/payload/odom"        # nav_msgs/msg/Odometry: the payload's pose and velocity
MARKERS = "/formation/markers"        # visualization_msgs/msg/MarkerArray: robots, payload, obstacles, path, goal

# the scalar series a plot panel wants (issue #26), one message per control step
FORMATION_VALUE = "/formation/value"          # std_msgs/msg/Float64: F(x̃_d), the formation constraint's value
SHAPE_ERROR = "/formation/shape_error"        # std_msgs/msg/Float64: largest |edge length − its target|, m
LEADER_S0 = "/formation/s0"                   # std_msgs/msg/Float64: the virtual leader's arc length s0, m
SAFETY_ACTIVE = "/safety/active"              # std_msgs/msg/Bool: the safety filter changed the command (with a filter)
SAFETY_CORRECTION = "/safety/correction"      # std_msgs/msg/Float64: ‖u − u_nominal‖ in the filter's metric
FAULTS_ACTIVE = "/faults/active"              # std_msgs/msg/UInt8MultiArray: 1 per scenario fault active (with faults)


def cmd_vel(i: int) -> str:
    """geometry_msgs/msg/Twist: robot i's command, linear.x = v (m/s), angular.z = ω (rad/s)."""
    return f"/robot_{int(i)}/cmd_vel"


def odom(i: int) -> str:
    """nav_msgs/msg/Odometry: robot i's pose (live: what its estimator gives; exported: the true pose)."""
    return f"/robot_{int(i)}/odom"


def reference(i: int) -> str:
    """nav_msgs/msg/Odometry: robot i's reference x_id (pose.position) and ẋ_id (twist.linear)."""
    return f"/robot_{int(i)}/reference"


def rho(i: int) -> str:
    """geometry_msgs/msg/Vector3Stamped: robot i's tracking error ρ_i in vector.x (m), stamped."""
    return f"/robot_{int(i)}/rho"


TYPES = {
    "clock": "rosgraph_msgs/msg/Clock",
    "cmd_vel": "geometry_msgs/msg/Twist",
    "odom": "nav_msgs/msg/Odometry",
    "reference": "nav_msgs/msg/Odometry",
    "rho": "geometry_msgs/msg/Vector3Stamped",
    "payload_odom": "nav_msgs/msg/Odometry",
    "markers": "visualization_msgs/msg/MarkerArray",
    "float64": "std_msgs/msg/Float64",
    "bool": "std_msgs/msg/Bool",
    "uint8_array": "std_msgs/msg/UInt8MultiArray",
}
"""Message type of each kind of topic, in the ``package/msg/Name`` form rosbags and MCAP use."""

FRAME = "world"
"""The fixed frame every pose is given in (``header.frame_id``); robots' child frames are ``robot_I``."""


def robot_topics(m: int) -> list[tuple[str, str]]:
    """Every per-robot (topic, type) pair of a run with m robots, robot by robot."""
    return [(name(i), TYPES[kind]) for i in range(m)
            for kind, name in (("cmd_vel", cmd_vel), ("odom", odom), ("reference", reference), ("rho", rho))]
