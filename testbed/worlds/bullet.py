"""The PyBullet world: URDF differential-drive robots on a plane, a shared payload, obstacles.

It implements ``testbed.worlds.World``. Each world owns one ``BulletClient`` (its own physics
server), so several worlds can live in one process, or one per worker.

Engine settings are fixed, in one place (``ENGINE``, ``URDF_FLAGS``, ``BODY_DYNAMICS`` below),
so every run of every scenario integrates the same way:

- fixed time step 1 / physics_hz, no sub-stepping: a control period is an exact integer
  number of physics steps;
- 50 solver iterations (PyBullet's default; the solver stops earlier once its residual is
  small, about 26 iterations a step here). At 10 the robots creep while standing still;
- ``deterministicOverlappingPairs=1``: the broadphase pair order does not depend on memory
  layout, so the same construction and commands give bitwise-identical trajectories;
- cone friction (not the pyramid approximation), isotropic: the ball wheels give the
  unicycle kinematics exactly (see ``urdf/diff_drive.urdf``), so no anisotropic friction is
  needed to stop sideways skid;
- friction: PyBullet multiplies the two bodies' coefficients; the ground is 1.0, so each
  link's URDF ``<contact>`` coefficient is the one that acts on the ground;
- inertia from the URDF (PyBullet otherwise recomputes it from the collision shapes) and
  implicit cylinders (otherwise URDF cylinders become faceted convex hulls);
- sleeping disabled on every body: a robot at rest must answer a command at once;
- no velocity damping (PyBullet's default 0.04 per body is not a property of the robot).

After construction the world has settled for ``settle_s`` with the motors holding still, so
a carried payload has come to rest on the decks; ``time_s`` counts from there.

A carried payload is *dropped* when it is no longer resting level on the decks:
``payload_dropped()`` is True once its centre is more than ``drop_height_tolerance_m`` below
deck height plus half its thickness, or it is tilted more than ``drop_tilt_rad``. A pushed
payload is never dropped; ``payload_contacts()`` tells which robots are on it.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Callable

import numpy as np

from testbed.errors import DisplayUnavailableError
from testbed.quiet import import_pybullet, native_output

pybullet = import_pybullet()
from pybullet_utils.bullet_client import BulletClient  # noqa: E402 (after the quiet import)

from testbed.worlds.kinematic import RobotStates
from testbed.worlds.robot import Fleet, RobotGeometry, RobotModel, default_model, read_geometry

GRAVITY_M_S2 = 9.81
GROUND_FRICTION = 1.0
OBSTACLE_HEIGHT_M = 0.5
# The ground's visual: a box whose top face is the plane z = 0 (a plane visual, or a
# collision-only plane, crashes the EGL renderer plugin); drawn only, it never collides. It is
# thick because EGL's shadow map (which culls front faces, so it stores the box's bottom) wrongly
# darkens the ground beyond a line through the camera target when the box is thin: the line
# moves out with the thickness, out of any view of the 100 m square at 10 m.
GROUND_VISUAL_HALF_EXTENT_M = 50.0
GROUND_VISUAL_THICKNESS_M = 10.0
GROUND_COLOR = (0.78, 0.78, 0.75, 1.0)

# The engine, in one place; the module docstring says why each is set.
ENGINE = dict(
    numSolverIterations=50,
    numSubSteps=0,
    deterministicOverlappingPairs=1,
    enableConeFriction=1,
)
URDF_FLAGS = pybullet.URDF_USE_INERTIA_FROM_FILE | pybullet.URDF_USE_IMPLICIT_CYLINDER
BODY_DYNAMICS = dict(
    linearDamping=0.0,
    angularDamping=0.0,
    activationState=pybullet.ACTIVATION_STATE_DISABLE_SLEEPING,
)


@dataclass(frozen=True)
class PayloadSpec:
    """The shared box.

    mode: 'carry' (resting on the robots' decks) or 'push' (on the ground, pushed).
    size_m: (3,) full extents along the box's x, y, z.
    mass_kg, friction: its mass and its lateral friction coefficient (with the ground, the
        decks: PyBullet multiplies the two coefficients in a contact).
    x_m, y_m, yaw_rad: where its centre starts, in the plane.
    """

    mode: str
    size_m: tuple[float, float, float]
    mass_kg: float
    friction: float
    x_m: float
    y_m: float
    yaw_rad: float = 0.0

    def __post_init__(self):
        if self.mode not in ("carry", "push"):
            raise ValueError(f"payload mode must be 'carry' or 'push', got {self.mode!r}")
        if len(self.size_m) != 3 or min(self.size_m) <= 0:
            raise ValueError(f"payload size_m must be three positive extents, got {self.size_m}")
        if self.mass_kg <= 0:
            raise ValueError(f"payload mass_kg must be positive, got {self.mass_kg}")


def _yaw_quaternion(yaw_rad: np.ndarray) -> np.ndarray:
    half = 0.5 * np.asarray(yaw_rad, dtype=float)
    zeros = np.zeros_like(half)
    return np.stack([zeros, zeros, np.sin(half), np.cos(half)], axis=-1)


class BulletWorld:
    """Robots, payload and obstacles in their own PyBullet physics server.

    start_pose: (m, 3) x_m, y_m, heading_rad of each robot, standing on the ground.
    physics_hz, control_hz: physics step rate and control rate; control_hz must divide
        physics_hz, and ``advance()`` runs physics_hz / control_hz steps.
    payload: the shared box, or None. When carrying, it starts resting on the decks centred at
        (x_m, y_m); the robots must be under it.
    obstacles: static cylinders (x_m, y_m, radius_m), 0.5 m tall.
    boxes: static boxes (x_m, y_m, length_x_m, length_y_m, yaw_rad), 0.5 m tall (walls, doorways).
    gui: open PyBullet's window (needs DISPLAY; else ``DisplayUnavailableError``).
    renderer: None (no off-screen camera), or a callable taking the new client and returning its
        renderer (``testbed.recording.camera.Renderer``: the recorder passes it, so the plant
        does not import the recording layer). It is called right after connecting, before any
        body (as the EGL plugin needs), and kept as ``self.renderer``; ``renderer_kind`` says
        which one loaded. It only draws: the bodies and their dynamics are the same with or
        without it.
    max_wheel_speed_rad_s, motor_torque_n_m: wheel motor limits (speed saturation keeps the
        commanded curvature; see ``testbed.worlds.robot.wheel_speeds``).
    deck_friction_torque_n_m: bearing friction of the passive turntable under each deck.
    settle_s: simulated time spent at construction letting everything come to rest.
    drop_height_tolerance_m, drop_tilt_rad: when a carried payload counts as dropped.
    robot: the URDF and the names of its parts (``testbed.worlds.robot.RobotModel``); default
        the shipped robot.

    Body ids: ``plane_id``, ``robot_ids`` (m,), ``payload_id`` (or None), ``obstacle_ids``, ``box_ids``.
    The ground collides as an infinite plane and is drawn as a 100 m square (a box visual).
    """

    def __init__(
        self,
        *,
        start_pose: np.ndarray,
        physics_hz: int = 240,
        control_hz: int = 48,
        payload: PayloadSpec | None = None,
        obstacles: list[tuple[float, float, float]] = (),
        boxes: list[tuple[float, float, float, float, float]] = (),
        gui: bool = False,
        renderer: Callable[[BulletClient], object] | None = None,
        max_wheel_speed_rad_s: float = 20.0,
        motor_torque_n_m: float = 1.0,
        deck_friction_torque_n_m: float = 0.005,
        settle_s: float = 0.5,
        drop_height_tolerance_m: float = 0.02,
        drop_tilt_rad: float = 0.2,
        robot: RobotModel | None = None,
    ):
        start_pose = np.array(start_pose, dtype=float)
        if start_pose.ndim != 2 or start_pose.shape[1] != 3 or len(start_pose) == 0:
            raise ValueError(f"start_pose must have shape (m, 3), got {start_pose.shape}")
        if not np.isfinite(start_pose).all():
            raise ValueError("start_pose must be finite")
        if physics_hz <= 0 or control_hz <= 0 or physics_hz % control_hz != 0:
            raise ValueError(
                f"control_hz ({control_hz}) must be a positive divisor of physics_hz ({physics_hz})"
            )
        self.num_robots = start_pose.shape[0]
        self.physics_hz = int(physics_hz)
        self.control_hz = int(control_hz)
        self.control_dt = 1.0 / control_hz
        self.steps_per_control = physics_hz // control_hz
        self.drop_height_tolerance_m = float(drop_height_tolerance_m)
        self.drop_tilt_rad = float(drop_tilt_rad)
        self.payload_spec = payload

        if gui and not os.environ.get("DISPLAY"):
            raise DisplayUnavailableError("gui=True needs a display, and DISPLAY is not set")
        with native_output(fds=(1,)):  # PyBullet prints argv[0]= on connect
            self.client = BulletClient(pybullet.GUI if gui else pybullet.DIRECT)
        client = self.client
        self.renderer = None if renderer is None else renderer(client)
        client.setPhysicsEngineParameter(fixedTimeStep=1.0 / physics_hz, **ENGINE)
        client.setGravity(0.0, 0.0, -GRAVITY_M_S2)

        self.robot_model = robot or default_model()
        urdf = self.robot_model.urdf
        self.geometry: RobotGeometry = read_geometry(urdf, self.robot_model)
        geometry = self.geometry

        plane_shape = client.createCollisionShape(client.GEOM_PLANE)
        half = GROUND_VISUAL_HALF_EXTENT_M
        thickness = GROUND_VISUAL_THICKNESS_M
        ground_visual = client.createVisualShape(
            client.GEOM_BOX,
            halfExtents=[half, half, 0.5 * thickness],
            visualFramePosition=[0.0, 0.0, -0.5 * thickness],
            rgbaColor=list(GROUND_COLOR),
        )
        self.plane_id = client.createMultiBody(0.0, plane_shape, ground_visual)
        client.changeDynamics(self.plane_id, -1, lateralFriction=GROUND_FRICTION)

        self.robot_ids = []
        for x, y, yaw in start_pose:
            body = client.loadURDF(
                str(urdf),
                basePosition=[x, y, geometry.base_height_m],
                baseOrientation=_yaw_quaternion(yaw).tolist(),
                flags=URDF_FLAGS,
            )
            self.robot_ids.append(body)
        self._robot_index = {body: i for i, body in enumerate(self.robot_ids)}
        # Base COM height at rest: resetBasePositionAndOrientation places the COM, not the
        # URDF link frame.
        self._robot_com_z = client.getBasePositionAndOrientation(self.robot_ids[0])[0][2]
        self.fleet = Fleet(
            client,
            self.robot_ids,
            geometry,
            max_wheel_speed_rad_s=max_wheel_speed_rad_s,
            motor_torque_n_m=motor_torque_n_m,
            deck_friction_torque_n_m=deck_friction_torque_n_m,
            model=self.robot_model,
        )

        self.payload_id = None if payload is None else self._add_payload(payload)
        self.obstacle_ids = [self._add_obstacle(*o) for o in obstacles]
        self.box_ids = [self._add_box(*b) for b in boxes]

        for body in self._dynamic_bodies():
            client.changeDynamics(body, -1, **BODY_DYNAMICS)
        self._step = client.stepSimulation            # bound once: see Fleet
        self._get_pose = client.getBasePositionAndOrientation
        self._settle(settle_s)
        self.step_count = 0
        self._pushes: dict[int, list[float]] = {}

    # -- construction -------------------------------------------------------------------

    def _payload_rest_z(self, spec: PayloadSpec) -> float:
        half = 0.5 * spec.size_m[2]
        return (self.geometry.deck_height_m if spec.mode == "carry" else 0.0) + half

    def _add_payload(self, spec: PayloadSpec) -> int:
        client = self.client
        half = [0.5 * s for s in spec.size_m]
        shape = client.createCollisionShape(client.GEOM_BOX, halfExtents=half)
        visual = client.createVisualShape(
            client.GEOM_BOX, halfExtents=half, rgbaColor=[0.85, 0.65, 0.35, 1.0]
        )
        body = client.createMultiBody(
            spec.mass_kg,
            shape,
            visual,
            basePosition=[spec.x_m, spec.y_m, self._payload_rest_z(spec)],
            baseOrientation=_yaw_quaternion(spec.yaw_rad).tolist(),
        )
        client.changeDynamics(
            body, -1, lateralFriction=spec.friction, spinningFriction=0.0, rollingFriction=0.0
        )
        return body

    def _add_obstacle(self, x_m: float, y_m: float, radius_m: float) -> int:
        client = self.client
        shape = client.createCollisionShape(
            client.GEOM_CYLINDER, radius=radius_m, height=OBSTACLE_HEIGHT_M
        )
        visual = client.createVisualShape(
            client.GEOM_CYLINDER,
            radius=radius_m,
            length=OBSTACLE_HEIGHT_M,
            rgbaColor=[0.6, 0.2, 0.2, 1.0],
        )
        return client.createMultiBody(
            0.0, shape, visual, basePosition=[x_m, y_m, 0.5 * OBSTACLE_HEIGHT_M]
        )

    def _add_box(self, x_m: float, y_m: float, length_x_m: float, length_y_m: float, yaw_rad: float) -> int:
        client = self.client
        half = [0.5 * length_x_m, 0.5 * length_y_m, 0.5 * OBSTACLE_HEIGHT_M]
        shape = client.createCollisionShape(client.GEOM_BOX, halfExtents=half)
        visual = client.createVisualShape(client.GEOM_BOX, halfExtents=half, rgbaColor=[0.55, 0.5, 0.45, 1.0])
        return client.createMultiBody(0.0, shape, visual, basePosition=[x_m, y_m, 0.5 * OBSTACLE_HEIGHT_M],
                                      baseOrientation=_yaw_quaternion(yaw_rad).tolist())

    def _dynamic_bodies(self) -> list[int]:
        return self.robot_ids + ([] if self.payload_id is None else [self.payload_id])

    def _settle(self, settle_s: float) -> None:
        """Let the payload come to rest on the decks (or ground) with the motors holding still."""
        for _ in range(int(round(settle_s * self.physics_hz))):
            self.client.stepSimulation()

    # -- World interface ----------------------------------------------------------------

    def sense(self) -> RobotStates:
        return self.fleet.sense()

    def actuate(self, v: np.ndarray, omega: np.ndarray, target: np.ndarray | None = None) -> None:
        self.fleet.drive(v, omega)

    def advance(self) -> None:
        step = self._step
        if self._pushes:
            return self._advance_pushed()
        for _ in range(self.steps_per_control):
            step()
        self.step_count += self.steps_per_control

    def _advance_pushed(self) -> None:
        """Physics steps with the push forces applied at every one (PyBullet clears external
        forces after each stepSimulation)."""
        client = self.client
        for _ in range(self.steps_per_control):
            for body, force in self._pushes.items():
                com = self._get_pose(body)[0]
                client.applyExternalForce(body, -1, force, com, client.WORLD_FRAME)
            self._step()
        self.step_count += self.steps_per_control

    def payload_pose(self) -> np.ndarray | None:
        if self.payload_id is None:
            return None
        position, quaternion = self._get_pose(self.payload_id)
        return np.array(position + quaternion)

    def close(self) -> None:
        if self.client is not None:
            if self.renderer is not None:
                self.renderer.close()
            self.client.disconnect()
            self.client = None

    def __enter__(self) -> BulletWorld:
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()

    # -- faults (testbed.realism.faults) -------------------------------------------------

    def set_wheel_slip(self, robot: int, wheel: str, friction: float | None) -> None:
        """wheel_slip: the wheel's lateral friction (rolling 0) while set; None restores it."""
        self.fleet.set_wheel_friction(robot, wheel, friction)

    def set_motor_torque(self, robot: int, torque_n_m: float | None) -> None:
        """motor_weak: robot's wheel motor torque limit, N·m; None restores the rating."""
        self.fleet.set_motor_torque(robot, torque_n_m)

    def set_push(self, robot: int | None, force_n: np.ndarray | None) -> None:
        """push: a world-frame force (N) on the payload (robot None) or a robot's base at every
        physics step from now; None stops it."""
        body = self.payload_id if robot is None else self.robot_ids[robot]
        if body is None:
            raise ValueError("a push without a robot acts on the payload, and this world has none")
        if force_n is None:
            self._pushes.pop(body, None)
        else:
            self._pushes[body] = [float(f) for f in force_n]

    def odometry_speed(self) -> np.ndarray:
        """(m,) forward speed the wheel encoders read, m/s."""
        return self.fleet.odometry_speed()

    # -- beyond the interface -----------------------------------------------------------

    @property
    def renderer_kind(self) -> str | None:
        """The renderer in use: "egl", "tiny", or None for a world built without one."""
        return None if self.renderer is None else self.renderer.kind

    @property
    def time_s(self) -> float:
        """Simulated time since construction finished (settling excluded)."""
        return self.step_count / self.physics_hz

    def set_state(self, robot_pose: np.ndarray, payload_pose: np.ndarray | None = None) -> None:
        """Teleport robots to (m, 3) planar poses and the payload to a (7,) pose; zero velocities.

        For replay: the bodies are placed, not simulated there.
        """
        client = self.client
        robot_pose = np.asarray(robot_pose, dtype=float).reshape(self.num_robots, 3)
        quaternions = _yaw_quaternion(robot_pose[:, 2])
        for body, (x, y, _), q in zip(self.robot_ids, robot_pose, quaternions):
            client.resetBasePositionAndOrientation(body, [x, y, self._robot_com_z], q.tolist())
            client.resetBaseVelocity(body, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0])
        if payload_pose is not None:
            if self.payload_id is None:
                raise ValueError("this world has no payload to place")
            payload_pose = np.asarray(payload_pose, dtype=float)
            client.resetBasePositionAndOrientation(
                self.payload_id, payload_pose[:3].tolist(), payload_pose[3:].tolist()
            )
            client.resetBaseVelocity(self.payload_id, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0])

    def payload_contacts(self) -> np.ndarray | None:
        """(m,) bool: robot i touched the payload (any link) in the last physics step; None without one.

        Contact is the deck when carrying and the bumper when pushing. The contacts are those
        of the last ``stepSimulation``; a ``set_state`` teleport does not update them.
        """
        if self.payload_id is None:
            return None
        touching = np.zeros(self.num_robots, dtype=bool)
        for contact in self.client.getContactPoints(bodyA=self.payload_id):
            i = self._robot_index.get(contact[2])
            if i is not None:
                touching[i] = True
        return touching

    def payload_tilt_rad(self) -> float:
        """Angle between the payload's z axis and the world z axis."""
        pose = self.payload_pose()
        if pose is None:
            raise ValueError("this world has no payload")
        x, y, _, _ = pose[3:]
        # z component of the body z axis, R[2, 2] = 1 - 2 (x² + y²)
        return float(np.arccos(np.clip(1.0 - 2.0 * (x * x + y * y), -1.0, 1.0)))

    def payload_dropped(self) -> bool | None:
        """A carried payload has fallen off or is sliding off the decks (see module docstring);
        None without a payload, False for a pushed one."""
        spec = self.payload_spec
        if spec is None:
            return None
        if spec.mode != "carry":
            return False
        low = self.payload_pose()[2] < self._payload_rest_z(spec) - self.drop_height_tolerance_m
        return bool(low or self.payload_tilt_rad() > self.drop_tilt_rad)
