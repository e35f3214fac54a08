"""The robot model in PyBullet: geometry as loaded, physically consistent URDF, clean load, wheels driven.

The geometry reading and the fleet's calls without PyBullet: test_robot_geometry.py, test_fleet.py.
"""

from __future__ import annotations

import subprocess
import sys
import textwrap
import xml.etree.ElementTree as ET

import numpy as np
import pybullet
import pytest
from pybullet_utils.bullet_client import BulletClient

from testbed.worlds.bullet import BulletWorld
from testbed.worlds.robot import (
    LEFT_WHEEL_JOINT,
    RIGHT_WHEEL_JOINT,
    read_geometry,
    robot_urdf_path,
    yaw_from_quaternion,
)

GEOMETRY = read_geometry(robot_urdf_path())


# -- geometry -------------------------------------------------------------------------------


def test_geometry_agrees_with_what_pybullet_loads():
    client = BulletClient(pybullet.DIRECT)
    body = client.loadURDF(str(robot_urdf_path()), flags=client.URDF_USE_INERTIA_FROM_FILE)
    joints = {
        client.getJointInfo(body, j)[1].decode(): j for j in range(client.getNumJoints(body))
    }
    axles = [
        np.array(client.getJointInfo(body, joints[name])[14])  # parent frame position
        for name in (LEFT_WHEEL_JOINT, RIGHT_WHEEL_JOINT)
    ]
    assert np.linalg.norm(axles[0] - axles[1]) == pytest.approx(GEOMETRY.track_width_m)
    wheel_shape = client.getCollisionShapeData(body, joints[LEFT_WHEEL_JOINT])[0]
    assert wheel_shape[3][0] == pytest.approx(GEOMETRY.wheel_radius_m)  # sphere radius
    links = [-1] + list(joints.values())
    total_mass = sum(client.getDynamicsInfo(body, link)[0] for link in links)
    assert total_mass == pytest.approx(GEOMETRY.mass_kg)
    client.disconnect()


def _rotation_rpy(rpy):
    r, p, y = rpy
    rx = np.array([[1, 0, 0], [0, np.cos(r), -np.sin(r)], [0, np.sin(r), np.cos(r)]])
    ry = np.array([[np.cos(p), 0, np.sin(p)], [0, 1, 0], [-np.sin(p), 0, np.cos(p)]])
    rz = np.array([[np.cos(y), -np.sin(y), 0], [np.sin(y), np.cos(y), 0], [0, 0, 1]])
    return rz @ ry @ rx


def _primitive_inertia(shape, mass):
    if shape.tag == "sphere":
        return np.eye(3) * 0.4 * mass * float(shape.get("radius")) ** 2
    if shape.tag == "cylinder":
        r, h = float(shape.get("radius")), float(shape.get("length"))
        across = mass * (3 * r * r + h * h) / 12
        return np.diag([across, across, 0.5 * mass * r * r])
    x, y, z = (float(s) for s in shape.get("size").split())
    return mass / 12 * np.diag([y * y + z * z, x * x + z * z, x * x + y * y])


def test_every_inertia_is_the_closed_form_of_the_links_body():
    root = ET.parse(robot_urdf_path()).getroot()
    for link in root.findall("link"):
        inertial = link.find("inertial")
        mass = float(inertial.find("mass").get("value"))
        body = link.find("visual")  # the first visual is the link's body
        rotation = _rotation_rpy([float(a) for a in body.find("origin").get("rpy").split()])
        expected = rotation @ _primitive_inertia(body.find("geometry")[0], mass) @ rotation.T
        given = inertial.find("inertia").attrib
        tensor = np.array(
            [[float(given.get(f"i{a}{b}", given.get(f"i{b}{a}"))) for b in "xyz"] for a in "xyz"]
        )
        np.testing.assert_allclose(tensor, expected, rtol=1e-4, atol=1e-9, err_msg=link.get("name"))
        centre = inertial.find("origin").get("xyz")
        assert centre == body.find("origin").get("xyz"), link.get("name")


_CAPTURE_LOAD = textwrap.dedent(
    """
    import os, sys
    with open(sys.argv[2], "wb") as capture:
        os.dup2(capture.fileno(), 1)  # the C library writes to the descriptors, not sys.stdout
        os.dup2(capture.fileno(), 2)
    if sys.argv[1] == "world":
        from testbed.worlds.bullet import BulletWorld, PayloadSpec
        plate = PayloadSpec("carry", (1.4, 1.4, 0.05), 2.0, 1.0, 0.5, 0.3)
        BulletWorld(start_pose=[[0, 0, 0], [1, 0, 0], [0.5, 0.87, 0]], payload=plate,
                    obstacles=[(3.0, 3.0, 0.2)], settle_s=0.1).close()
    else:
        import pybullet
        pybullet.connect(pybullet.DIRECT)
        pybullet.loadURDF(sys.argv[1])
    """
)


def test_loading_prints_no_inertia_warning(tmp_path):
    """Capture the C-level output of a fresh process while it builds a world with every body.

    The same capture of a URDF without <inertial> must show the warning, or the check proves
    nothing.
    """
    bare = tmp_path / "bare.urdf"
    bare.write_text(
        '<robot name="bare"><link name="a"><collision><geometry>'
        '<box size="0.1 0.1 0.1"/></geometry></collision></link></robot>'
    )

    def captured(what: str, name: str) -> str:
        out = tmp_path / f"{name}.txt"
        subprocess.run([sys.executable, "-c", _CAPTURE_LOAD, what, str(out)], check=True)
        return out.read_text(errors="replace").lower()

    assert "inertia" in captured(str(bare), "bare")
    text = captured("world", "world")
    assert "inertia" not in text
    assert "warning" not in text


# -- actuation ------------------------------------------------------------------------------


@pytest.mark.parametrize("v, omega", [(0.3, 0.0), (0.2, 0.5), (0.0, 1.0), (0.5, -1.0), (0.1, 2.0)])
def test_commanded_unicycle_speeds_are_driven(v, omega):
    world = BulletWorld(start_pose=[[0.0, 0.0, 0.3]])
    for _ in range(world.control_hz):  # 1 s
        world.actuate(np.array([v]), np.array([omega]), None)
        world.advance()
    state = world.sense()
    heading = state.pose[0, 2]
    forward = state.velocity[0] @ [np.cos(heading), np.sin(heading)]
    sideways = state.velocity[0] @ [-np.sin(heading), np.cos(heading)]
    world.close()
    assert forward == pytest.approx(v, rel=0.05, abs=0.005)
    assert state.omega[0] == pytest.approx(omega, rel=0.05, abs=0.005)
    assert abs(sideways) < 0.005  # no skidding


def test_wheel_speed_limit_slows_the_arc_without_bending_it():
    world = BulletWorld(start_pose=[[0.0, 0.0, 0.0]], max_wheel_speed_rad_s=10.0)
    v, omega = 1.0, 2.0  # needs (1 + 0.2) / 0.05 = 24 rad/s on the right wheel
    for _ in range(world.control_hz):
        world.actuate(np.array([v]), np.array([omega]), None)
        world.advance()
    state = world.sense()
    world.close()
    heading = state.pose[0, 2]
    forward = state.velocity[0] @ [np.cos(heading), np.sin(heading)]
    half_track, radius = 0.5 * GEOMETRY.track_width_m, GEOMETRY.wheel_radius_m
    right_wheel = (forward + half_track * state.omega[0]) / radius
    assert right_wheel == pytest.approx(10.0, rel=0.02)
    assert state.omega[0] / forward == pytest.approx(omega / v, rel=0.02)


def test_bad_commands_are_refused():
    world = BulletWorld(start_pose=[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]], settle_s=0.0)
    with pytest.raises(ValueError, match="shape"):
        world.actuate(np.zeros(3), np.zeros(3), None)
    with pytest.raises(ValueError, match="finite"):
        world.actuate(np.array([0.1, np.nan]), np.zeros(2), None)
    world.close()


def test_sensed_heading_is_the_yaw_of_each_body_quaternion():
    """Fleet.sense computes the heading in its per-body loop; it must be yaw_from_quaternion's."""
    world = BulletWorld(start_pose=[[0.0, 0.0, -3.0], [1.0, 0.0, 0.4], [0.0, 1.0, 2.9]])
    try:
        world.actuate(np.array([0.2, 0.1, 0.0]), np.array([1.0, -0.5, 2.0]))
        for _ in range(10):
            world.advance()
        quaternions = np.array([world.client.getBasePositionAndOrientation(b)[1] for b in world.robot_ids])
        np.testing.assert_allclose(world.sense().heading, yaw_from_quaternion(quaternions), rtol=0, atol=1e-15)
    finally:
        world.close()
