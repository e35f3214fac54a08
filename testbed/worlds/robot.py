"""The differential-drive robot: geometry read from its URDF; a fleet's sensing and actuation.

Geometry is read by link and joint name (never by position in the XML), so the URDF can be
reordered or extended without changing what the controller is told about the robot.

Actuation maps a unicycle command (v, ω) to wheel angular velocities,

    ω_left = (v − ω b / 2) / r,    ω_right = (v + ω b / 2) / r,

with r the wheel radius and b the track width, and saturates them by scaling both wheels by
the same factor, which keeps the curvature ω / v of the commanded arc.
"""

from __future__ import annotations

import importlib.resources
import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from testbed.worlds.kinematic import RobotStates

BASE_LINK = "base_link"
LEFT_WHEEL_JOINT = "left_wheel_joint"
RIGHT_WHEEL_JOINT = "right_wheel_joint"
DECK_JOINT = "deck_joint"


def robot_urdf_path() -> Path:
    """Path of the shipped robot model: package data when installed (editable or from a wheel),
    else the checkout's ``urdf/`` — what a script run from a checkout's root imports when a
    wheel is installed, since the checkout's ``testbed/`` then comes first on sys.path and the
    wheel's ``testbed.urdf`` is not inside it."""
    try:
        return Path(str(importlib.resources.files("testbed.urdf").joinpath("diff_drive.urdf")))
    except ModuleNotFoundError:
        return Path(__file__).resolve().parents[2] / "urdf" / "diff_drive.urdf"


@dataclass(frozen=True)
class RobotModel:
    """Which URDF the robots are, and the names its parts go by.

    The wheel links are the children of the two wheel joints (velocity-controlled, continuous);
    ``deck_joint`` is the passive turntable a carried plate rests on (None: a robot without a
    deck, which can push but not carry). Everything else is read off the file by these names.
    """

    urdf: Path
    base_link: str = BASE_LINK
    left_wheel_joint: str = LEFT_WHEEL_JOINT
    right_wheel_joint: str = RIGHT_WHEEL_JOINT
    deck_joint: str | None = DECK_JOINT


def default_model() -> RobotModel:
    """The shipped robot (``urdf/diff_drive.urdf``)."""
    return RobotModel(robot_urdf_path())


@dataclass(frozen=True)
class RobotGeometry:
    """What the testbed needs to know about the robot's shape, in metres.

    wheel_radius_m: driven wheel radius.
    track_width_m: distance between the two driven wheels' contact points.
    body_radius_m: radius of the robot's footprint about its base origin (clearance, separation).
    base_height_m: height of the base link origin above flat ground when standing.
    deck_height_m: height of the deck's top surface above flat ground (without a deck: the top of
        the chassis collision).
    deck_radius_m: radius of the (disc) deck (0 without a deck).
    mass_kg: total mass of all links.
    """

    wheel_radius_m: float
    track_width_m: float
    body_radius_m: float
    base_height_m: float
    deck_height_m: float
    deck_radius_m: float
    mass_kg: float


def _vector(text: str | None) -> np.ndarray:
    return np.zeros(3) if text is None else np.array([float(x) for x in text.split()])


def _named(root: ET.Element, tag: str, name: str) -> ET.Element:
    found = [e for e in root.findall(tag) if e.get("name") == name]
    if len(found) != 1:
        raise ValueError(f"URDF must have exactly one <{tag} name={name!r}>, found {len(found)}")
    return found[0]


def _joint(root: ET.Element, name: str, parent: str) -> tuple[str, np.ndarray]:
    """(child link, origin in the parent's frame) of the named joint, checking its parent."""
    joint = _named(root, "joint", name)
    joint_parent, child = joint.find("parent").get("link"), joint.find("child").get("link")
    if joint_parent != parent:
        raise ValueError(f"joint {name!r} must hang from {parent!r}, not {joint_parent!r}")
    origin = joint.find("origin")
    return child, _vector(None if origin is None else origin.get("xyz"))


def _collision(link: ET.Element) -> tuple[ET.Element, np.ndarray]:
    """The link's one collision primitive, and that collision's origin."""
    collisions = link.findall("collision")
    if len(collisions) != 1:
        name = link.get("name")
        raise ValueError(f"link {name!r} must have one <collision>, has {len(collisions)}")
    shape = collisions[0].find("geometry")[0]
    origin = collisions[0].find("origin")
    return shape, _vector(None if origin is None else origin.get("xyz"))


def _radius(shape: ET.Element, link_name: str) -> float:
    if shape.tag not in ("sphere", "cylinder"):
        raise ValueError(f"link {link_name!r} collision must be a sphere or cylinder: {shape.tag}")
    return float(shape.get("radius"))


def _top(shape: ET.Element, offset: np.ndarray) -> float:
    """Height of a collision primitive's top above its link's origin."""
    if shape.tag == "cylinder":
        return float(offset[2] + 0.5 * float(shape.get("length")))
    if shape.tag == "sphere":
        return float(offset[2] + float(shape.get("radius")))
    if shape.tag == "box":
        return float(offset[2] + 0.5 * _vector(shape.get("size"))[2])
    raise ValueError(f"collision {shape.tag!r} has no known height")


def read_geometry(urdf_path: str | Path, model: RobotModel | None = None) -> RobotGeometry:
    """Read the robot's geometry from its URDF, by link and joint name (``model``: the names;
    default the shipped robot's).

    The wheel radius is the radius of the wheel link's collision (a sphere, or a cylinder).
    The ground is where the wheels touch it: one wheel radius below the axle; the base origin
    and the deck are placed relative to that. The footprint radius is the farthest reach, in
    the plane, of the chassis and wheel collisions from the base origin.
    """
    model = model or RobotModel(Path(urdf_path))
    root = ET.parse(urdf_path).getroot()
    base = model.base_link
    left_link, left_axle = _joint(root, model.left_wheel_joint, base)
    right_link, right_axle = _joint(root, model.right_wheel_joint, base)
    wheel_radius = {}
    for link_name in (left_link, right_link):
        shape, _ = _collision(_named(root, "link", link_name))
        wheel_radius[link_name] = _radius(shape, link_name)
    if not np.isclose(wheel_radius[left_link], wheel_radius[right_link]):
        raise ValueError(f"left and right wheel radii differ: {wheel_radius}")
    radius = wheel_radius[left_link]
    if not np.isclose(left_axle[2], right_axle[2]):
        raise ValueError("left and right wheel axles are at different heights")
    base_height = radius - left_axle[2]

    chassis, chassis_offset = _collision(_named(root, "link", base))
    if model.deck_joint is not None:
        deck_link, deck_mount = _joint(root, model.deck_joint, base)
        deck_disc, deck_offset = _collision(_named(root, "link", deck_link))
        if deck_disc.tag != "cylinder":
            raise ValueError(f"link {deck_link!r} collision must be a cylinder, is {deck_disc.tag}")
        # summed in this order since the first round: the deck height is part of every carry run's numbers
        deck_top = deck_mount[2] + deck_offset[2] + 0.5 * float(deck_disc.get("length"))
        deck_radius = float(deck_disc.get("radius"))
    else:
        deck_top, deck_radius = _top(chassis, chassis_offset), 0.0

    reach = [_radius(chassis, base) + float(np.hypot(*chassis_offset[:2]))]
    reach += [radius + float(np.hypot(*axle[:2])) for axle in (left_axle, right_axle)]

    mass = sum(float(m.get("value")) for m in root.findall("link/inertial/mass"))
    return RobotGeometry(
        wheel_radius_m=radius,
        track_width_m=float(np.linalg.norm(left_axle - right_axle)),
        body_radius_m=max(reach),
        base_height_m=float(base_height),
        deck_height_m=float(base_height + deck_top),
        deck_radius_m=deck_radius,
        mass_kg=mass,
    )


def wheel_speeds(
    v: np.ndarray, omega: np.ndarray, geometry: RobotGeometry, max_wheel_speed_rad_s: float
) -> tuple[np.ndarray, np.ndarray]:
    """Left and right wheel angular velocities (rad/s) for unicycle commands v (m/s), ω (rad/s).

    When either wheel would exceed ``max_wheel_speed_rad_s`` both are divided by the same
    factor, so the robot drives the commanded arc more slowly instead of a different arc.
    """
    v, omega = np.broadcast_arrays(np.asarray(v, dtype=float), np.asarray(omega, dtype=float))
    speeds = _wheel_speeds(v.ravel(), omega.ravel(), _unicycle_to_wheels(geometry), max_wheel_speed_rad_s)
    return speeds[:, 0].reshape(v.shape), speeds[:, 1].reshape(v.shape)


def _unicycle_to_wheels(geometry: RobotGeometry) -> np.ndarray:
    """M with [ω_left, ω_right] = [v, ω] M."""
    r, half_track = geometry.wheel_radius_m, 0.5 * geometry.track_width_m
    return np.array([[1.0 / r, 1.0 / r], [-half_track / r, half_track / r]])


def _wheel_speeds(v, omega, to_wheels: np.ndarray, max_wheel_speed_rad_s: float) -> np.ndarray:
    """(m, 2) saturated (left, right) wheel speeds: one matrix product for all robots."""
    command = np.empty((len(v), 2))
    command[:, 0] = v
    command[:, 1] = omega
    speeds = command @ to_wheels
    if not _within(speeds, max_wheel_speed_rad_s):   # some wheel over its limit (or NaN)
        peak = np.abs(speeds).max(axis=1, initial=0.0)
        speeds /= np.maximum(1.0, peak / max_wheel_speed_rad_s)[:, None]
    return speeds


def _within(speeds: np.ndarray, limit: float) -> bool:
    """Every |speed| ≤ limit, False for a NaN (as ``np.abs(speeds).max() <= limit``); for a few
    robots from the list, cheaper than numpy's two calls."""
    if speeds.size > 16:
        return bool(np.abs(speeds).max(initial=0.0) <= limit)
    listed = speeds.ravel().tolist()
    if math.isnan(sum(listed)):   # a NaN (Python's max would skip it unless first), or inf − inf
        return bool(np.abs(speeds).max(initial=0.0) <= limit)
    return max(map(abs, listed), default=0.0) <= limit


def yaw_from_quaternion(quaternion_xyzw: np.ndarray) -> np.ndarray:
    """Heading (rad) of rows of quaternions (x, y, z, w): rotation of the body x axis about z."""
    x, y, z, w = np.moveaxis(np.asarray(quaternion_xyzw, dtype=float), -1, 0)
    return np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


class Fleet:
    """Sensing and actuation of a set of robots loaded from the same URDF into one client.

    ``client`` is a ``pybullet_utils.bullet_client.BulletClient``; joint indices are looked up
    by name once, here. ``wheel_speeds_rad_s`` (m, 2) holds the (left, right) wheel speeds last
    sent, after saturation.
    """

    def __init__(
        self,
        client,
        body_ids: list[int],
        geometry: RobotGeometry,
        *,
        max_wheel_speed_rad_s: float,
        motor_torque_n_m: float,
        deck_friction_torque_n_m: float,
        model: RobotModel | None = None,
    ):
        self._client = client
        self.body_ids = list(body_ids)
        self.geometry = geometry
        self.max_wheel_speed_rad_s = float(max_wheel_speed_rad_s)
        self.motor_torque_n_m = float(motor_torque_n_m)
        model = model or RobotModel(Path())
        joints = self._joint_indices(self.body_ids[0])
        self._wheel_joints = [joints[model.left_wheel_joint], joints[model.right_wheel_joint]]
        self._deck_joint = None if model.deck_joint is None else joints[model.deck_joint]
        self._wheel_forces = [self.motor_torque_n_m] * 2
        self._body_forces = [self._wheel_forces] * len(self.body_ids)   # per robot: a motor_weak fault changes one
        self._to_wheels = _unicycle_to_wheels(geometry)
        self.wheel_speeds_rad_s = np.zeros((len(self.body_ids), 2))
        # BulletClient builds a new bound function on every attribute access (~3 µs); bind once
        self._get_pose = client.getBasePositionAndOrientation
        self._get_velocity = client.getBaseVelocity
        self._set_motors = client.setJointMotorControlArray
        self._velocity_control = client.VELOCITY_CONTROL
        for body in self.body_ids if self._deck_joint is not None else ():
            # The turntable is passive: a velocity motor towards zero with a small torque
            # limit stands in for its bearing friction.
            client.setJointMotorControl2(
                body,
                self._deck_joint,
                client.VELOCITY_CONTROL,
                targetVelocity=0.0,
                force=deck_friction_torque_n_m,
            )
        self.actuate(np.zeros(len(self.body_ids)), np.zeros(len(self.body_ids)))

    def _joint_indices(self, body: int) -> dict[str, int]:
        client = self._client
        return {
            client.getJointInfo(body, j)[1].decode(): j for j in range(client.getNumJoints(body))
        }

    def sense(self) -> RobotStates:
        """Pose and planar velocity of every robot's base, read in one pass.

        The heading is taken from each quaternion (x, y, z, w) as ``yaw_from_quaternion``
        does, in the loop that already visits every body: for a handful of robots numpy's
        fixed cost per call would be most of this function's time.
        """
        get_pose, get_velocity, atan2 = self._get_pose, self._get_velocity, math.atan2
        rows = []
        for body in self.body_ids:
            (x, y, _), (qx, qy, qz, qw) = get_pose(body)
            (vx, vy, _), (_, _, wz) = get_velocity(body)
            rows.append((x, y, atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz)), vx, vy, wz))
        a = np.array(rows)
        return RobotStates(pose=a[:, :3], velocity=a[:, 3:5], omega=a[:, 5])

    def actuate(self, v: np.ndarray, omega: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Command wheel velocities for (v, ω); returns the (left, right) wheel speeds sent."""
        self.drive(v, omega)
        speeds = self.wheel_speeds_rad_s
        return speeds[:, 0].copy(), speeds[:, 1].copy()

    def drive(self, v: np.ndarray, omega: np.ndarray) -> None:
        """``actuate`` without returning the wheel speeds (they are in ``wheel_speeds_rad_s``)."""
        m = len(self.body_ids)
        v = np.asarray(v, dtype=float)
        omega = np.asarray(omega, dtype=float)
        if v.shape != (m,) or omega.shape != (m,):
            raise ValueError(f"v and omega must have shape ({m},), got {v.shape} and {omega.shape}")
        self._send(_wheel_speeds(v, omega, self._to_wheels, self.max_wheel_speed_rad_s))

    def set_wheel_speeds(self, left_rad_s: np.ndarray, right_rad_s: np.ndarray) -> None:
        """Velocity-control both wheels of every robot, torque-limited to the motor's rating."""
        speeds = np.empty((len(self.body_ids), 2))
        speeds[:, 0] = left_rad_s
        speeds[:, 1] = right_rad_s
        self._send(speeds)

    def _send(self, speeds: np.ndarray) -> None:
        """(m, 2) wheel speeds to the motors, after one finiteness check of them all."""
        # a NaN or an infinite command (or an inf/inf from its saturation) makes the sum non-finite
        rows = speeds.tolist()
        if not math.isfinite(sum(map(sum, rows))):
            raise ValueError("wheel speeds must be finite (a command was NaN or infinite)")
        self.wheel_speeds_rad_s = speeds
        motors, joints, mode = self._set_motors, self._wheel_joints, self._velocity_control
        for body, targets, forces in zip(self.body_ids, rows, self._body_forces):
            motors(body, joints, mode, targetVelocities=targets, forces=forces)

    # -- faults (testbed.realism.faults) ------------------------------------------------------

    def set_motor_torque(self, robot: int, torque_n_m: float | None) -> None:
        """Robot ``robot``'s wheel motors' torque limit (N·m); None restores the rating."""
        forces = self._wheel_forces if torque_n_m is None else [float(torque_n_m)] * 2
        self._body_forces = list(self._body_forces)
        self._body_forces[robot] = forces

    def set_wheel_friction(self, robot: int, wheel: str, friction: float | None) -> None:
        """Lateral friction of a wheel ("left" | "right" | "both"), rolling friction 0 while set;
        None restores the URDF's values."""
        client, body = self._client, self.body_ids[robot]
        if not hasattr(self, "_wheel_friction"):
            info = client.getDynamicsInfo(body, self._wheel_joints[0])
            self._wheel_friction = (info[1], info[6])        # lateral, rolling (the same URDF for every robot)
        links = {"left": self._wheel_joints[:1], "right": self._wheel_joints[1:], "both": self._wheel_joints}[wheel]
        lateral, rolling = self._wheel_friction if friction is None else (float(friction), 0.0)
        for link in links:   # a wheel link's index is its joint's
            client.changeDynamics(body, link, lateralFriction=lateral, rollingFriction=rolling)

    def odometry_speed(self) -> np.ndarray:
        """(m,) forward speed from the wheel encoders, r (ω_l + ω_r) / 2, m/s (what the wheels turn
        at, which is not how the robot moves when they slip)."""
        get = self._client.getJointStates
        rates = np.array([[state[1] for state in get(body, self._wheel_joints)] for body in self.body_ids])
        return 0.5 * self.geometry.wheel_radius_m * rates.sum(axis=1)
