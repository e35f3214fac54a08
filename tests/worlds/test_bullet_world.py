"""The PyBullet world: construction checks, carrying and pushing, determinism, isolation."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from controllers.angles import wrap_angle
from testbed.worlds.bullet import BulletWorld, DisplayUnavailableError, PayloadSpec
from testbed.worlds.robot import yaw_from_quaternion

SIDE_M = 1.0
CIRCUMRADIUS_M = SIDE_M / np.sqrt(3.0)
CORNER_ANGLES_RAD = np.deg2rad([-90.0, 30.0, 150.0])
TRIANGLE = CIRCUMRADIUS_M * np.column_stack(
    [np.cos(CORNER_ANGLES_RAD), np.sin(CORNER_ANGLES_RAD), np.zeros(3)]
)
PLATE = PayloadSpec("carry", size_m=(1.4, 1.4, 0.05), mass_kg=2.0, friction=1.0, x_m=0.0, y_m=0.0)


def _rigid_triangle_commands(control_hz: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """Open-loop (v, ω) per control step that move the triangle as one rigid body.

    Translate 3 s along +x; each robot turns on the spot to face along its circle about the
    centroid (the turntable decks let them turn under the plate); then the triangle turns
    half a revolution about its centroid at Ω, each robot on its circle with v = Ω R, ω = Ω.
    """
    zero = np.zeros(3)
    tangent = wrap_angle(CORNER_ANGLES_RAD + np.pi / 2)
    rate = 0.3
    phases = [
        (np.full(3, 0.2), zero, 3.0),
        (zero, zero, 0.5),
        (zero, tangent / 2.0, 2.0),
        (zero, zero, 0.5),
        (np.full(3, rate * CIRCUMRADIUS_M), np.full(3, rate), np.pi / rate),
        (zero, zero, 0.5),
    ]
    steps = []
    for v, omega, duration_s in phases:
        steps += [(v, omega)] * int(round(duration_s * control_hz))
    return steps


def test_control_rate_must_divide_physics_rate():
    with pytest.raises(ValueError, match="divisor"):
        BulletWorld(start_pose=[[0.0, 0.0, 0.0]], physics_hz=240, control_hz=50)


def test_start_pose_must_be_m_by_3():
    with pytest.raises(ValueError, match=r"\(m, 3\)"):
        BulletWorld(start_pose=[0.0, 0.0, 0.0, 1.0, 0.0, 0.0])


def test_gui_without_display_is_a_clear_error(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    with pytest.raises(DisplayUnavailableError, match="DISPLAY") as error:
        BulletWorld(start_pose=[[0.0, 0.0, 0.0]], gui=True)
    assert isinstance(error.value, RuntimeError)
    assert "\n" not in str(error.value)


def test_bad_payload_is_refused():
    with pytest.raises(ValueError, match="mode"):
        PayloadSpec(mode="throw", size_m=(1, 1, 1), mass_kg=1.0, friction=0.5, x_m=0, y_m=0)


def test_world_is_at_rest_after_construction_with_the_plate_on_the_decks():
    world = BulletWorld(start_pose=TRIANGLE, payload=PLATE)
    state = world.sense()
    np.testing.assert_allclose(state.pose, TRIANGLE, atol=1e-4)
    assert np.abs(state.velocity).max() < 1e-3 and np.abs(state.omega).max() < 1e-3
    rest_z = world.geometry.deck_height_m + 0.5 * PLATE.size_m[2]
    assert world.payload_pose()[2] == pytest.approx(rest_z, abs=1e-3)
    assert world.payload_contacts().all()
    assert not world.payload_dropped()
    assert world.time_s == 0.0
    world.close()


@pytest.mark.slow
def test_carried_plate_stays_on_the_decks_through_a_rigid_motion():
    world = BulletWorld(start_pose=TRIANGLE, payload=PLATE)
    start_yaw = yaw_from_quaternion(world.payload_pose()[3:])
    tilt, height, offset, touching, dropped = [], [], [], [], []
    for v, omega in _rigid_triangle_commands(world.control_hz):
        world.actuate(v, omega, None)
        world.advance()
        pose = world.payload_pose()
        robots = world.sense().pose
        tilt.append(world.payload_tilt_rad())
        height.append(pose[2])
        offset.append(np.hypot(*(pose[:2] - robots[:, :2].mean(axis=0))))
        touching.append(world.payload_contacts().all())
        dropped.append(world.payload_dropped())
    corner = robots[0, :2] - robots[:, :2].mean(axis=0)
    triangle_turn = wrap_angle(np.arctan2(corner[1], corner[0]) - CORNER_ANGLES_RAD[0])
    plate_turn = wrap_angle(yaw_from_quaternion(pose[3:]) - start_yaw)
    centroid_travel = np.hypot(*robots[:, :2].mean(axis=0))
    world.close()

    rest_z = world.geometry.deck_height_m + 0.5 * PLATE.size_m[2]
    assert centroid_travel > 0.5  # the triangle did go somewhere
    assert abs(triangle_turn) > 3.0  # and turned (half a revolution)
    assert np.rad2deg(max(tilt)) < 1.0
    assert np.abs(np.array(height) - rest_z).max() < 0.005
    assert max(offset) < 0.03
    assert np.rad2deg(abs(wrap_angle(plate_turn - triangle_turn))) < 2.0
    assert all(touching) and not any(dropped)


def test_two_robots_push_a_crate_forward_and_stay_on_it():
    crate = PayloadSpec("push", size_m=(0.4, 0.8, 0.3), mass_kg=3.0, friction=0.5, x_m=0.0, y_m=0.0)
    behind = -0.5 * crate.size_m[0] - 0.15 - 0.02  # 2 cm gap to close first
    world = BulletWorld(start_pose=[[behind, 0.2, 0.0], [behind, -0.2, 0.0]], payload=crate)
    assert not world.payload_contacts().any()
    touching = []
    for _ in range(5 * world.control_hz):
        world.actuate(np.full(2, 0.2), np.zeros(2), None)
        world.advance()
        touching.append(world.payload_contacts())
    pose = world.payload_pose()
    world.close()
    assert pose[0] > 0.8  # of the 1 m driven, less the gap closed first
    assert abs(pose[1]) < 0.02 and np.rad2deg(abs(yaw_from_quaternion(pose[3:]))) < 2.0
    assert pose[2] == pytest.approx(0.15, abs=0.005)  # slid, not tipped
    assert np.mean(touching, axis=0).min() > 0.9
    assert not world.payload_dropped()  # a pushed crate is never "dropped"


def test_an_obstacle_stops_a_robot():
    radius = 0.2
    world = BulletWorld(start_pose=[[0.0, 0.0, 0.0]], obstacles=[(1.0, 0.0, radius)])
    for _ in range(5 * world.control_hz):
        world.actuate(np.array([0.3]), np.zeros(1), None)
        world.advance()
    x = world.sense().pose[0, 0]
    world.close()
    assert x < 1.0 - radius - world.geometry.body_radius_m + 0.005


def test_set_state_places_bodies_at_rest_where_told():
    world = BulletWorld(start_pose=TRIANGLE, payload=PLATE)
    robot_pose = TRIANGLE + np.array([0.3, -0.2, 0.7])
    plate_z = world.geometry.deck_height_m + 0.5 * PLATE.size_m[2]
    half = 0.35
    plate_pose = np.array([0.3, -0.2, plate_z, 0.0, 0.0, np.sin(half), np.cos(half)])
    world.set_state(robot_pose, plate_pose)
    state = world.sense()
    np.testing.assert_allclose(state.pose, robot_pose, atol=1e-12)
    np.testing.assert_allclose(world.payload_pose(), plate_pose, atol=1e-12)
    assert np.abs(state.velocity).max() == 0.0
    assert not world.payload_dropped()

    world.set_state(robot_pose, plate_pose - [0, 0, 0.1, 0, 0, 0, 0])
    assert world.payload_dropped()  # fell below the decks
    tilted = np.array([0.3, -0.2, plate_z, np.sin(0.15), 0.0, 0.0, np.cos(0.15)])  # 0.3 rad roll
    world.set_state(robot_pose, tilted)
    assert world.payload_tilt_rad() == pytest.approx(0.3)
    assert world.payload_dropped()
    world.close()


def _wavy_commands(num_robots: int, steps: int) -> list[tuple[np.ndarray, np.ndarray]]:
    k = np.arange(num_robots)
    return [
        (0.15 + 0.1 * np.sin(0.1 * t + k), 0.6 * np.sin(0.07 * t + 2 * k)) for t in range(steps)
    ]


def _rollout(world: BulletWorld, commands) -> bytes:
    trace = []
    for v, omega in commands:
        world.actuate(v, omega, None)
        world.advance()
        state = world.sense()
        trace += [state.pose, state.velocity, state.omega, world.payload_pose()]
    return b"".join(np.ascontiguousarray(a).tobytes() for a in trace)


_ROLLOUT_SCRIPT = textwrap.dedent(
    """
    import sys
    sys.path.insert(0, sys.argv[1])
    from test_bullet_world import PLATE, TRIANGLE, BulletWorld, _rollout, _wavy_commands
    world = BulletWorld(start_pose=TRIANGLE, payload=PLATE)
    with open(sys.argv[2], "w") as out:
        out.write(_rollout(world, _wavy_commands(3, 96)).hex())
    """
)


@pytest.mark.slow
def test_same_commands_give_bitwise_identical_rollouts_in_fresh_processes(tmp_path):
    runs = []
    for run in range(2):
        out = tmp_path / f"run{run}.hex"
        subprocess.run(
            [sys.executable, "-c", _ROLLOUT_SCRIPT, str(Path(__file__).parent), str(out)],
            capture_output=True,
            check=True,
        )
        runs.append(out.read_text())
    world = BulletWorld(start_pose=TRIANGLE, payload=PLATE)
    in_process = _rollout(world, _wavy_commands(3, 96)).hex()
    world.close()
    assert len(runs[0]) > 1000
    assert runs[0] == runs[1] == in_process


def test_worlds_in_one_process_do_not_interfere():
    commands = _wavy_commands(3, 96)
    alone_world = BulletWorld(start_pose=TRIANGLE, payload=PLATE)
    alone = _rollout(alone_world, commands)
    alone_world.close()

    world = BulletWorld(start_pose=TRIANGLE, payload=PLATE)
    other = BulletWorld(
        start_pose=[[2.0, 0.0, 1.0], [2.5, 0.5, 0.0]],
        payload=PayloadSpec("push", (0.3, 0.3, 0.3), 1.0, 0.5, 3.0, 0.0),
    )
    interleaved = []
    for (v, omega), (v_other, omega_other) in zip(commands, _wavy_commands(2, 96)):
        other.actuate(-v_other, omega_other, None)
        other.advance()
        interleaved.append(_rollout(world, [(v, omega)]))
        other.sense()
    world.close()
    other.close()
    assert b"".join(interleaved) == alone
