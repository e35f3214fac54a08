"""The robot's geometry as read from a URDF, on a lopsided robot whose every number differs.

The shipped robot is symmetric, with its chassis and wheels at the base origin, so a reading that
swaps the left and right wheel, drops an offset or takes the wrong end of a shape gives it the same
numbers. Here every part is somewhere else, and each figure is worked out by hand from the
definitions in ``read_geometry``'s docstring. No PyBullet: these tests run in-process.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from testbed.worlds import robot as R
from testbed.worlds.robot import LEFT_WHEEL_JOINT, RobotModel, default_model, read_geometry, robot_urdf_path


def _origin(xyz):
    return "" if xyz is None else f'<origin xyz="{xyz[0]} {xyz[1]} {xyz[2]}" rpy="0 0 0"/>'


def _link(name, shape=None, at=None, mass=None, collisions=1):
    inertial = "" if mass is None else f'<inertial><mass value="{mass}"/></inertial>'
    collision = "" if shape is None else f"<collision>{_origin(at)}<geometry>{shape}</geometry></collision>"
    return f'<link name="{name}">{inertial}{collision * collisions}</link>'


def _joint(name, parent, child, at):
    return (f'<joint name="{name}" type="continuous"><parent link="{parent}"/><child link="{child}"/>'
            f"{_origin(at)}</joint>")


# The lopsided robot: a chassis cylinder off its base origin in x, y and z; the wheels of radius
# 0.06 on axles 1 cm below the base origin, the left one farther out and ahead; a deck disc on a
# mount, itself offset in its link.
CHASSIS = ('<cylinder radius="0.2" length="0.1"/>', (0.03, -0.04, 0.01))
LEFT_AXLE, RIGHT_AXLE = (0.05, 0.3, -0.01), (0.0, -0.25, -0.01)
DECK_MOUNT, DECK = (0.01, 0.0, 0.08), ('<cylinder radius="0.11" length="0.012"/>', (0.0, 0.0, 0.004))
MASSES = {"base_link": 1.5, "left_wheel": 0.25, "right_wheel": 0.2, "deck": 0.4}


def _parts(**change):
    parts = {
        "base_link": _link("base_link", *CHASSIS, mass=MASSES["base_link"]),
        "left_wheel": _link("left_wheel", '<sphere radius="0.06"/>', (0, 0, 0), mass=MASSES["left_wheel"]),
        "right_wheel": _link("right_wheel", '<cylinder radius="0.06" length="0.03"/>', None, mass=MASSES["right_wheel"]),
        "deck": _link("deck", *DECK, mass=MASSES["deck"]),
        "caster": _link("caster", '<sphere radius="0.02"/>', (0.1, 0, -0.05)),   # no inertial: no mass
        "left_wheel_joint": _joint("left_wheel_joint", "base_link", "left_wheel", LEFT_AXLE),
        "right_wheel_joint": _joint("right_wheel_joint", "base_link", "right_wheel", RIGHT_AXLE),
        "deck_joint": _joint("deck_joint", "base_link", "deck", DECK_MOUNT),
        "caster_joint": _joint("caster_joint", "base_link", "caster", (0.1, 0.0, 0.0)),
    }
    parts.update(change)
    return parts


def _write(tmp_path: Path, parts: dict, name="robot.urdf") -> Path:
    path = tmp_path / name
    path.write_text('<robot name="lopsided">' + "".join(p for p in parts.values() if p) + "</robot>")
    return path


def test_every_figure_of_a_lopsided_robot_is_read_from_its_parts(tmp_path):
    g = read_geometry(_write(tmp_path, _parts()))
    assert g.wheel_radius_m == 0.06
    # the contact points are one wheel radius below the axles, 1 cm below the base origin
    assert g.base_height_m == pytest.approx(0.06 + 0.01, abs=1e-15)
    # the track: the distance between the two axles, ahead-offset included
    assert g.track_width_m == pytest.approx(math.hypot(0.05, 0.55), abs=1e-15)
    # the farthest reach: the left wheel (0.06 + |(0.05, 0.3)|) beats the right wheel (0.06 + 0.25)
    # and the chassis (0.2 + |(0.03, −0.04)| = 0.25)
    assert g.body_radius_m == pytest.approx(0.06 + math.hypot(0.05, 0.3), abs=1e-15)
    # the deck's top: base height + mount 0.08 + offset 0.004 + half its 0.012 thickness
    assert g.deck_height_m == pytest.approx(0.07 + 0.08 + 0.004 + 0.006, abs=1e-15)
    assert g.deck_radius_m == 0.11
    assert g.mass_kg == pytest.approx(sum(MASSES.values()), abs=1e-15)


def test_the_chassis_reach_counts_its_offset_when_it_is_the_farthest_part(tmp_path):
    near = _parts(left_wheel_joint=_joint("left_wheel_joint", "base_link", "left_wheel", (0, 0.1, -0.01)),
                  right_wheel_joint=_joint("right_wheel_joint", "base_link", "right_wheel", (0, -0.1, -0.01)))
    g = read_geometry(_write(tmp_path, near))
    assert g.body_radius_m == pytest.approx(0.2 + 0.05, abs=1e-15)      # 0.2 + |(0.03, −0.04)|
    assert g.track_width_m == pytest.approx(0.2, abs=1e-15)


def test_without_a_deck_the_plate_height_is_the_chassis_top_and_the_deck_radius_zero(tmp_path):
    parts = _parts(deck=None, deck_joint=None)
    g = read_geometry(_write(tmp_path, parts), RobotModel(Path("robot.urdf"), deck_joint=None))
    # base height 0.07 + the chassis's offset 0.01 + half its 0.1 length
    assert g.deck_height_m == pytest.approx(0.07 + 0.01 + 0.05, abs=1e-15)
    assert g.deck_radius_m == 0.0
    sphere = _parts(deck=None, deck_joint=None,
                    base_link=_link("base_link", '<sphere radius="0.2"/>', (0.03, -0.04, 0.01), mass=1.5))
    g = read_geometry(_write(tmp_path, sphere, "sphere.urdf"), RobotModel(Path("x"), deck_joint=None))
    assert g.deck_height_m == pytest.approx(0.07 + 0.01 + 0.2, abs=1e-15)   # a sphere's top: one radius up


def test_a_box_tops_out_at_half_its_height_and_other_shapes_have_no_known_height():
    box = ET.fromstring('<box size="0.3 0.2 0.08"/>')
    assert R._top(box, R._vector("0 0 0.02")) == pytest.approx(0.02 + 0.04, abs=1e-15)
    with pytest.raises(ValueError, match="mesh"):
        R._top(ET.fromstring('<mesh filename="a.stl"/>'), R._vector(None))
    assert list(R._vector(None)) == [0.0, 0.0, 0.0]


def test_the_parts_are_found_by_the_models_names(tmp_path):
    renamed = {key: part.replace("left_wheel_joint", "port_joint").replace("right_wheel_joint", "starboard_joint")
               .replace('"deck_joint"', '"turntable"').replace('"base_link"', '"chassis"') for key, part in _parts().items()}
    model = RobotModel(Path("x"), base_link="chassis", left_wheel_joint="port_joint",
                       right_wheel_joint="starboard_joint", deck_joint="turntable")
    assert read_geometry(_write(tmp_path, renamed), model) == read_geometry(_write(tmp_path, _parts(), "same.urdf"))


@pytest.mark.parametrize("change, message", [
    ({"right_wheel": _link("right_wheel", '<sphere radius="0.05"/>')},
     r"left and right wheel radii differ: \{'left_wheel': 0.06, 'right_wheel': 0.05\}"),
    ({"right_wheel_joint": _joint("right_wheel_joint", "base_link", "right_wheel", (0, -0.25, 0.0))},
     "different heights"),
    ({"right_wheel_joint": _joint("right_wheel_joint", "deck", "right_wheel", RIGHT_AXLE)}, "joint 'right_wheel_joint' must hang from 'base_link', not 'deck'"),
    ({"left_wheel": _link("left_wheel", '<sphere radius="0.06"/>', collisions=2)}, "link 'left_wheel' must have one <collision>, has 2"),
    ({"left_wheel": _link("left_wheel", '<box size="0.1 0.1 0.1"/>')}, "link 'left_wheel' collision must be a sphere or cylinder: box"),
    ({"base_link": _link("base_link", '<box size="0.3 0.2 0.1"/>', mass=1.5)},
     "link 'base_link' collision must be a sphere or cylinder: box"),
    ({"deck": _link("deck", '<sphere radius="0.1"/>')}, "link 'deck' collision must be a cylinder, is sphere"),
    ({"extra": _joint("left_wheel_joint", "base_link", "caster", LEFT_AXLE)}, "exactly one <joint name='left_wheel_joint'>, found 2"),
], ids=["wheel_radii", "axle_heights", "wheel_parent", "two_collisions", "box_wheel", "box_chassis", "sphere_deck", "twice_named"])
def test_a_robot_the_testbed_cannot_describe_is_refused_naming_the_part(tmp_path, change, message):
    with pytest.raises(ValueError, match=message):
        read_geometry(_write(tmp_path, _parts(**change)))


def test_a_joint_without_an_origin_is_at_its_parents_origin(tmp_path):
    centred = _parts(deck_joint=_joint("deck_joint", "base_link", "deck", None))
    g = read_geometry(_write(tmp_path, centred))
    assert g.deck_height_m == pytest.approx(0.07 + 0.004 + 0.006, abs=1e-15)


def test_the_shipped_robot_is_found_outside_an_installed_package(monkeypatch):
    """From a checkout without the package data, the path is the checkout's urdf/diff_drive.urdf."""
    def missing(name):
        raise ModuleNotFoundError(name)

    installed = R.robot_urdf_path()
    monkeypatch.setattr(R.importlib.resources, "files", missing)
    checkout = R.robot_urdf_path()
    assert checkout == Path(R.__file__).resolve().parents[2] / "urdf" / "diff_drive.urdf"
    assert checkout.read_text() == installed.read_text()


# -- the shipped robot (moved from tests/worlds/test_robot.py: no PyBullet needed) -----------------

GEOMETRY = read_geometry(robot_urdf_path())


def test_geometry_is_the_documented_robot():
    g = GEOMETRY
    assert (g.wheel_radius_m, g.track_width_m, g.body_radius_m) == pytest.approx((0.05, 0.20, 0.15))
    assert (g.base_height_m, g.deck_height_m, g.deck_radius_m) == pytest.approx((0.05, 0.12, 0.12))
    assert g.mass_kg == pytest.approx(2.8)
    # A plate on the decks must clear the wheel tops.
    assert g.deck_height_m > g.base_height_m + g.wheel_radius_m


def test_geometry_is_read_by_name_not_by_xml_order(tmp_path):
    tree = ET.parse(robot_urdf_path())
    root = tree.getroot()
    children = list(root)
    for child in children:
        root.remove(child)
    for child in reversed(children):  # every joint before every link, wheels swapped
        root.append(child)
    # An extra, unrelated joint with a wheel-like origin must not be mistaken for a wheel.
    ET.SubElement(root, "link", name="antenna")
    decoy = ET.SubElement(root, "joint", name="antenna_joint", type="fixed")
    ET.SubElement(decoy, "parent", link="base_link")
    ET.SubElement(decoy, "child", link="antenna")
    ET.SubElement(decoy, "origin", xyz="0 0.5 0")
    path = tmp_path / "reordered.urdf"
    tree.write(path)
    assert read_geometry(path) == GEOMETRY


def test_missing_wheel_joint_is_named(tmp_path):
    text = robot_urdf_path().read_text().replace(LEFT_WHEEL_JOINT, "port_wheel_joint")
    path = tmp_path / "renamed.urdf"
    path.write_text(text)
    with pytest.raises(ValueError, match=LEFT_WHEEL_JOINT):
        read_geometry(path)


def test_the_default_model_is_the_shipped_robot_by_its_documented_names():
    model = default_model()
    assert model.urdf == robot_urdf_path() and model.urdf.is_file()
    assert (model.base_link, model.left_wheel_joint, model.right_wheel_joint, model.deck_joint) == \
        ("base_link", "left_wheel_joint", "right_wheel_joint", "deck_joint")
    assert read_geometry(model.urdf, model) == GEOMETRY
