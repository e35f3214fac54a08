"""The fleet's sensing and actuation, through a recording stand-in for the PyBullet client.

``Fleet`` talks to PyBullet only through the client's calls; a stand-in that records them shows
which joint of which body gets which target and torque, without a physics engine (so these run
in-process, unlike tests/worlds/test_robot.py). The joints are listed in a scrambled order, so a
wheel found by position instead of by name gets the wrong index.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from testbed.worlds.robot import (
    Fleet,
    RobotGeometry,
    RobotModel,
    read_geometry,
    robot_urdf_path,
    wheel_speeds,
    yaw_from_quaternion,
)

GEOMETRY = RobotGeometry(wheel_radius_m=0.05, track_width_m=0.2, body_radius_m=0.15, base_height_m=0.05,
                         deck_height_m=0.12, deck_radius_m=0.12, mass_kg=2.8)
JOINTS = ["caster_joint", "right_wheel_joint", "deck_joint", "left_wheel_joint"]   # left 3, right 1, deck 2
LEFT, RIGHT, DECK = 3, 1, 2


class Client:
    """Records motor, dynamics and state calls; bodies 7, 8, 9 with the joints above."""

    VELOCITY_CONTROL = 17

    def __init__(self):
        self.calls = []
        self.poses = {}
        self.velocities = {}
        self.joint_rates = {}

    def getNumJoints(self, body):
        return len(JOINTS)

    def getJointInfo(self, body, j):
        return (j, JOINTS[j].encode())

    def setJointMotorControl2(self, body, joint, mode, **kwargs):
        self.calls.append(("motor", body, joint, mode, kwargs))

    def setJointMotorControlArray(self, body, joints, mode, **kwargs):
        self.calls.append(("motors", body, list(joints), mode, kwargs))

    def getBasePositionAndOrientation(self, body):
        return self.poses[body]

    def getBaseVelocity(self, body):
        return self.velocities[body]

    def getDynamicsInfo(self, body, link):
        self.calls.append(("info", body, link))
        return (1.0, 0.8, None, None, None, None, 0.003)     # lateral 0.8, rolling 0.003

    def changeDynamics(self, body, link, **kwargs):
        self.calls.append(("dynamics", body, link, kwargs))

    def getJointStates(self, body, joints):
        self.calls.append(("states", body, list(joints)))
        return [(0.0, self.joint_rates[body][joint], None, 0.0) for joint in joints]

    def sent(self):
        """{body: (targets, forces)} of the last wheel command each body got."""
        return {c[1]: (c[4]["targetVelocities"], c[4]["forces"]) for c in self.calls if c[0] == "motors"}


def _fleet(client=None, model=RobotModel(robot_urdf_path()), limit=20.0):
    client = client or Client()
    return client, Fleet(client, [7, 8, 9], GEOMETRY, max_wheel_speed_rad_s=limit, motor_torque_n_m=0.6,
                         deck_friction_torque_n_m=0.02, model=model)


def test_each_deck_gets_a_weak_brake_and_every_robot_starts_commanded_still():
    client, fleet = _fleet()
    decks = [c for c in client.calls if c[0] == "motor"]
    assert decks == [("motor", body, DECK, Client.VELOCITY_CONTROL, {"targetVelocity": 0.0, "force": 0.02})
                     for body in (7, 8, 9)]
    motors = [c for c in client.calls if c[0] == "motors"]
    assert motors == [("motors", body, [LEFT, RIGHT], Client.VELOCITY_CONTROL,
                       {"targetVelocities": [0.0, 0.0], "forces": [0.6, 0.6]}) for body in (7, 8, 9)]
    assert fleet.wheel_speeds_rad_s.tolist() == [[0.0, 0.0]] * 3


def test_the_joints_are_found_by_the_models_names_and_by_default_the_shipped_robots():
    class Renamed(Client):
        def getJointInfo(self, body, j):
            return (j, ["caster_joint", "starboard", "turntable", "port"][j].encode())

    _, fleet = _fleet(Renamed(), RobotModel(robot_urdf_path(), left_wheel_joint="port", right_wheel_joint="starboard",
                                          deck_joint="turntable"))
    assert (fleet._wheel_joints, fleet._deck_joint) == ([LEFT, RIGHT], DECK)
    client = Client()
    alone = Fleet(client, [4], GEOMETRY, max_wheel_speed_rad_s=20.0, motor_torque_n_m=0.6, deck_friction_torque_n_m=0.02)
    assert (alone._wheel_joints, alone._deck_joint) == ([LEFT, RIGHT], DECK)     # one robot: its own joints
    assert client.sent() == {4: ([0.0, 0.0], [0.6, 0.6])}


def test_a_robot_without_a_deck_sets_no_deck_motor():
    client, _ = _fleet(model=RobotModel(robot_urdf_path(), deck_joint=None))
    assert [c for c in client.calls if c[0] == "motor"] == []


def test_each_robots_wheels_get_its_own_command_and_only_a_robot_over_the_limit_is_slowed():
    client, fleet = _fleet(limit=10.0)
    v, omega = np.array([0.2, 1.0, -0.1]), np.array([1.0, 2.0, -3.0])
    left, right = fleet.actuate(v, omega)
    # ω_l,r = (v ∓ ω b / 2) / r: robot 0 (2, 6) and robot 2 (4, −8) are within 10 rad/s;
    # robot 1 (16, 24) is over and both wheels are divided by 24 / 10
    np.testing.assert_allclose(left, [2.0, 16.0 / 2.4, 4.0], rtol=1e-14)
    np.testing.assert_allclose(right, [6.0, 10.0, -8.0], rtol=1e-14)
    sent = client.sent()
    for i, body in enumerate((7, 8, 9)):
        np.testing.assert_allclose(sent[body][0], [left[i], right[i]], rtol=1e-15)
        assert sent[body][1] == [0.6, 0.6]
    np.testing.assert_array_equal(fleet.wheel_speeds_rad_s, np.column_stack([left, right]))
    left[0] = 99.0   # the returned speeds are copies
    assert fleet.wheel_speeds_rad_s[0, 0] == 2.0


def test_under_a_limit_below_one_rad_s_slow_commands_are_untouched():
    _, fleet = _fleet(limit=0.5)
    left, right = fleet.actuate(np.array([0.01, 0.0, -0.01]), np.array([0.0, 0.1, 0.0]))
    np.testing.assert_allclose(left, [0.2, -0.2, -0.2], rtol=1e-14)
    np.testing.assert_allclose(right, [0.2, 0.2, -0.2], rtol=1e-14)


@pytest.mark.parametrize("v, omega", [(np.zeros(2), np.zeros(3)), (np.zeros(3), np.zeros(4)),
                                      (np.zeros((3, 1)), np.zeros(3))], ids=["v", "omega", "column"])
def test_a_command_of_the_wrong_shape_is_refused(v, omega):
    client, fleet = _fleet()
    before = len(client.calls)
    with pytest.raises(ValueError, match=r"shape \(3,\)"):
        fleet.actuate(v, omega)
    assert len(client.calls) == before


@pytest.mark.filterwarnings("ignore:invalid value encountered in divide")   # inf / inf in the saturation
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf], ids=["nan", "inf", "minus_inf"])
def test_a_non_finite_command_reaches_no_motor_and_keeps_the_last_speeds(bad):
    client, fleet = _fleet()
    fleet.actuate(np.array([0.1, 0.2, 0.3]), np.zeros(3))
    kept, before = fleet.wheel_speeds_rad_s.copy(), len(client.calls)
    with pytest.raises(ValueError, match="finite"):
        fleet.actuate(np.array([0.1, bad, 0.3]), np.zeros(3))
    with pytest.raises(ValueError, match="finite"):
        fleet.set_wheel_speeds(np.array([0.0, 0.0, bad]), np.zeros(3))
    assert len(client.calls) == before
    np.testing.assert_array_equal(fleet.wheel_speeds_rad_s, kept)


def test_wheel_speeds_set_directly_go_to_the_named_wheels_unscaled():
    client, fleet = _fleet(limit=1.0)
    fleet.set_wheel_speeds(np.array([3.0, -1.0, 0.5]), np.array([4.0, 2.0, -0.5]))
    assert client.sent() == {7: ([3.0, 4.0], [0.6, 0.6]), 8: ([-1.0, 2.0], [0.6, 0.6]), 9: ([0.5, -0.5], [0.6, 0.6])}
    assert fleet.wheel_speeds_rad_s.tolist() == [[3.0, 4.0], [-1.0, 2.0], [0.5, -0.5]]


def test_a_weakened_motor_changes_one_robots_torque_until_restored():
    client, fleet = _fleet()
    fleet.set_motor_torque(1, 0.25)
    fleet.set_motor_torque(2, 1)
    fleet.actuate(np.full(3, 0.1), np.zeros(3))
    assert [client.sent()[b][1] for b in (7, 8, 9)] == [[0.6, 0.6], [0.25, 0.25], [1.0, 1.0]]
    assert all(type(f) is float for f in client.sent()[9][1])
    fleet.set_motor_torque(1, None)
    fleet.actuate(np.full(3, 0.1), np.zeros(3))
    assert [client.sent()[b][1] for b in (7, 8, 9)] == [[0.6, 0.6], [0.6, 0.6], [1.0, 1.0]]


def test_wheel_friction_is_set_on_the_named_wheels_and_restored_to_the_urdfs():
    client, fleet = _fleet()
    fleet.set_wheel_friction(1, "left", 0.3)
    fleet.set_wheel_friction(2, "right", 0.1)
    fleet.set_wheel_friction(0, "both", 0)
    fleet.set_wheel_friction(1, "left", None)
    info = [c for c in client.calls if c[0] == "info"]
    assert info == [("info", 8, LEFT)]        # the URDF's values are read once, from a wheel link
    changes = [c for c in client.calls if c[0] == "dynamics"]
    assert changes == [
        ("dynamics", 8, LEFT, {"lateralFriction": 0.3, "rollingFriction": 0.0}),
        ("dynamics", 9, RIGHT, {"lateralFriction": 0.1, "rollingFriction": 0.0}),
        ("dynamics", 7, LEFT, {"lateralFriction": 0.0, "rollingFriction": 0.0}),
        ("dynamics", 7, RIGHT, {"lateralFriction": 0.0, "rollingFriction": 0.0}),
        ("dynamics", 8, LEFT, {"lateralFriction": 0.8, "rollingFriction": 0.003}),
    ]
    assert type(changes[2][3]["lateralFriction"]) is float


def test_odometry_is_the_mean_wheel_rate_times_the_radius():
    client, fleet = _fleet()
    client.joint_rates = {7: {LEFT: 2.0, RIGHT: 4.0}, 8: {LEFT: -1.0, RIGHT: 1.0}, 9: {LEFT: 0.0, RIGHT: 10.0}}
    np.testing.assert_allclose(fleet.odometry_speed(), [0.15, 0.0, 0.25], rtol=1e-14, atol=1e-17)
    assert [c[2] for c in client.calls if c[0] == "states"] == [[LEFT, RIGHT]] * 3


def _quaternion(roll, pitch, yaw):
    cr, sr, cp, sp, cy, sy = (f(a / 2) for a in (roll, pitch, yaw) for f in (math.cos, math.sin))
    return (sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy,
            cr * cp * cy + sr * sp * sy)


TILTED = [(0.3, -0.2, 2.5), (-0.4, 0.5, -1.0), (0.1, 0.2, 3.1)]


def test_sensing_reads_every_bodys_pose_velocity_and_heading_of_its_x_axis():
    client, fleet = _fleet()
    for body, (angles, xy) in zip((7, 8, 9), zip(TILTED, [(1.0, 2.0), (-3.0, 0.5), (0.0, -1.5)])):
        client.poses[body] = ((*xy, 0.05), _quaternion(*angles))
        client.velocities[body] = ((0.1 * body, -0.2, 0.7), (0.5, -0.5, 0.01 * body))
    state = fleet.sense()
    assert state.pose.shape == (3, 3) and state.velocity.shape == (3, 2) and state.omega.shape == (3,)
    assert state.pose[:, :2].tolist() == [[1.0, 2.0], [-3.0, 0.5], [0.0, -1.5]]
    # the heading of a tilted body is where its x axis points on the floor: for Z-Y-X Euler angles
    # that axis is (cos ψ cos θ, sin ψ cos θ, −sin θ), so the heading is the yaw ψ
    np.testing.assert_allclose(state.heading, [a[2] for a in TILTED], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(state.heading, yaw_from_quaternion([_quaternion(*a) for a in TILTED]))
    np.testing.assert_allclose(state.velocity, [[0.7, -0.2], [0.8, -0.2], [0.9, -0.2]], rtol=1e-15)
    np.testing.assert_allclose(state.omega, [0.07, 0.08, 0.09], rtol=1e-15)


def test_yaw_of_a_tilted_body_is_where_its_x_axis_points():
    """For Z-Y-X Euler angles (roll, pitch, yaw) the body x axis is (cos ψ cos θ, sin ψ cos θ, −sin θ):
    on the floor it points at the yaw ψ, whatever the roll and pitch."""
    quaternions = np.array([_quaternion(*a) for a in TILTED])
    np.testing.assert_allclose(yaw_from_quaternion(quaternions), [a[2] for a in TILTED], rtol=0, atol=1e-12)
    # one quaternion, and a (2, 3, 4) stack: the last axis is the quaternion's
    assert float(yaw_from_quaternion(quaternions[0])) == pytest.approx(TILTED[0][2], abs=1e-12)
    stack = np.stack([quaternions, quaternions[::-1]])
    np.testing.assert_allclose(yaw_from_quaternion(stack), [[a[2] for a in TILTED], [a[2] for a in TILTED[::-1]]],
                               rtol=0, atol=1e-12)


# -- moved from tests/worlds/test_robot.py (pure functions: no PyBullet needed) ----------------


def test_wheel_speed_saturation_keeps_the_curvature():
    geometry = read_geometry(robot_urdf_path())
    v = np.array([0.2, 3.0, 0.0, -2.0])
    omega = np.array([0.5, 1.0, 40.0, 0.3])
    limit = 20.0
    left, right = wheel_speeds(v, omega, geometry, limit)
    assert np.max(np.abs([left, right])) <= limit + 1e-12
    r, b = geometry.wheel_radius_m, geometry.track_width_m
    v_out = 0.5 * r * (left + right)
    omega_out = r * (right - left) / b
    # Same arc: (v, ω) scaled by one positive factor per robot, ≤ 1.
    scale = np.hypot(v_out, omega_out) / np.hypot(v, omega)
    np.testing.assert_allclose(v_out, scale * v, atol=1e-12)
    np.testing.assert_allclose(omega_out, scale * omega, atol=1e-12)
    assert scale[0] == pytest.approx(1.0)  # within the limit: untouched
    assert np.all(scale[1:] < 1.0)


def test_wheel_speeds_broadcast_like_numpy_and_match_the_formula():
    """Scalars and broadcast shapes give the shape numpy would, each entry ω_l,r = (v ∓ ωb/2)/r."""
    geometry = read_geometry(robot_urdf_path())
    r, half = geometry.wheel_radius_m, 0.5 * geometry.track_width_m
    left, right = wheel_speeds(0.3, 0.5, geometry, 1e3)
    assert np.shape(left) == () and left == pytest.approx((0.3 - 0.5 * half) / r, rel=1e-14)
    v, omega = np.array([[0.1], [0.2]]), np.array([0.5, -0.5, 1.0])
    left, right = wheel_speeds(v, omega, geometry, 1e3)
    assert left.shape == right.shape == (2, 3)
    np.testing.assert_allclose(left, (v - omega * half) / r, rtol=1e-14)
    np.testing.assert_allclose(right, (v + omega * half) / r, rtol=1e-14)


def test_yaw_from_quaternion_inverts_a_yaw_rotation():
    yaw = np.linspace(-3.1, 3.1, 13)
    zero = np.zeros_like(yaw)
    quaternion = np.column_stack([zero, zero, np.sin(yaw / 2), np.cos(yaw / 2)])
    np.testing.assert_allclose(yaw_from_quaternion(quaternion), yaw, atol=1e-12)
