"""The world interface, and the two simulator-free worlds (``kinematic``, ``ideal``).

A world is the plant: it holds the robots' true state, takes one (v, ω) command per robot
and advances by one control period. The PyBullet world (``testbed.worlds.bullet``)
implements the same interface, so the control loop in ``testbed.loop`` does not know which
plant it drives.

Contract, called once per control step in this order by the loop::

    state = world.sense()                 # true state at time t
    world.actuate(v, omega, target)       # commands held over [t, t + dt)
    world.advance()                       # t <- t + dt

``target`` is the reference position each robot should be on at t + dt (m, 2); only the
``ideal`` world uses it (it places every robot exactly on its reference, the perfect-tracking
assumption of Theorem II.1). Sensor noise is not the world's business: the loop adds it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from controllers.angles import wrap_angle

# the backends a scenario can name; testbed.build.WORLDS makes each one's plant
BACKENDS = ("pybullet", "kinematic", "ideal")


@dataclass(frozen=True)
class RobotStates:
    """Planar state of every robot, one row each.

    pose: (m, 3) x_m, y_m, heading_rad.
    velocity: (m, 2) world-frame linear velocity of the robot's centre, m/s.
    omega: (m,) yaw rate, rad/s.
    """

    pose: np.ndarray
    velocity: np.ndarray
    omega: np.ndarray

    @property
    def position(self) -> np.ndarray:
        return self.pose[:, :2]

    @property
    def heading(self) -> np.ndarray:
        return self.pose[:, 2]


class World(Protocol):
    """What the control loop needs from a plant."""

    num_robots: int
    control_dt: float

    def sense(self) -> RobotStates: ...

    def actuate(self, v: np.ndarray, omega: np.ndarray, target: np.ndarray) -> None: ...

    def advance(self) -> None: ...

    def payload_pose(self) -> np.ndarray | None:
        """(7,) position and quaternion (x, y, z, w) of the payload, or None without one."""
        ...

    def payload_contacts(self) -> np.ndarray | None:
        """(m,) bool: robot i touched the payload in the last step; None without a payload."""
        ...

    def payload_dropped(self) -> bool | None:
        """A carried payload fell off the decks; None without a payload."""
        ...

    def close(self) -> None: ...


class _NoPayload:
    """The payload half of the World interface for plants that simulate none."""

    def payload_pose(self) -> None:
        return None

    def payload_contacts(self) -> None:
        return None

    def payload_dropped(self) -> None:
        return None


def unicycle_step(pose: np.ndarray, v: np.ndarray, omega: np.ndarray, dt: float) -> np.ndarray:
    """Exact integral of ẋ = v cos φ, ẏ = v sin φ, φ̇ = ω over dt for constant v, ω.

    Uses the chord form Δ = v·dt·sinc(ω dt / 2)·(cos, sin)(φ + ω dt / 2), which is exact for
    arcs and stays well conditioned as ω → 0 (straight line); sinc(0) = 1 is the one special
    case (sin(h)/h written out: np.sinc costs twice as much for the same function).
    """
    half = 0.5 * np.asarray(omega, dtype=float) * dt
    sinc = np.divide(np.sin(half), half, out=np.ones_like(half), where=half != 0.0)
    chord = v * dt * sinc
    mid = pose[:, 2] + half
    out = np.empty_like(pose)
    out[:, 0] = pose[:, 0] + chord * np.cos(mid)
    out[:, 1] = pose[:, 1] + chord * np.sin(mid)
    out[:, 2] = wrap_angle(pose[:, 2] + omega * dt)
    return out


class KinematicWorld(_NoPayload):
    """Unicycles integrated exactly over each control period; no dynamics, no contact."""

    def __init__(self, start_pose: np.ndarray, control_dt: float):
        self._pose = np.array(start_pose, dtype=float).reshape(-1, 3)
        self.num_robots = self._pose.shape[0]
        self.control_dt = float(control_dt)
        self._v = np.zeros(self.num_robots)
        self._omega = np.zeros(self.num_robots)

    def sense(self) -> RobotStates:
        heading = self._pose[:, 2]
        velocity = np.empty((self.num_robots, 2))
        np.multiply(self._v, np.cos(heading), out=velocity[:, 0])
        np.multiply(self._v, np.sin(heading), out=velocity[:, 1])
        return RobotStates(self._pose.copy(), velocity, self._omega.copy())

    def actuate(self, v: np.ndarray, omega: np.ndarray, target: np.ndarray) -> None:
        self._v = np.asarray(v, dtype=float).copy()
        self._omega = np.asarray(omega, dtype=float).copy()

    def advance(self) -> None:
        self._pose = unicycle_step(self._pose, self._v, self._omega, self.control_dt)

    def odometry_speed(self) -> np.ndarray:
        """(m,) forward speed the wheels turned at over the last period (no slip here), m/s."""
        return self._v.copy()

    def close(self) -> None:
        pass


class IdealWorld(_NoPayload):
    """Every robot sits exactly on its reference point (ρ_i = 0, Theorem II.1).

    The heading follows the direction the reference moved in; a robot whose reference did
    not move keeps its heading.
    """

    def __init__(self, start_pose: np.ndarray, control_dt: float):
        self._pose = np.array(start_pose, dtype=float).reshape(-1, 3)
        self.num_robots = self._pose.shape[0]
        self.control_dt = float(control_dt)
        self._next = self._pose[:, :2].copy()
        self._velocity = np.zeros((self.num_robots, 2))
        self._omega = np.zeros(self.num_robots)

    def sense(self) -> RobotStates:
        return RobotStates(self._pose.copy(), self._velocity.copy(), self._omega.copy())

    def actuate(self, v: np.ndarray, omega: np.ndarray, target: np.ndarray) -> None:
        self._next = np.array(target, dtype=float).reshape(-1, 2)

    def advance(self) -> None:
        step = self._next - self._pose[:, :2]
        moved = np.hypot(step[:, 0], step[:, 1]) > 1e-12
        heading = np.where(moved, np.arctan2(step[:, 1], step[:, 0]), self._pose[:, 2])
        self._velocity = step / self.control_dt
        self._omega = wrap_angle(heading - self._pose[:, 2]) / self.control_dt
        self._pose = np.column_stack([self._next, heading])

    def odometry_speed(self) -> np.ndarray:
        """(m,) the speed along the heading over the last period, m/s."""
        heading = self._pose[:, 2]
        return self._velocity[:, 0] * np.cos(heading) + self._velocity[:, 1] * np.sin(heading)

    def close(self) -> None:
        pass
