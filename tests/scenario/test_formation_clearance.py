"""A formation whose slots are no farther apart than two robot radii is refused at validation
(issue 23, item 5), in one line giving the closest pair's distance and the two radii; the robot's
radius is its URDF's (``robots.urdf``), so a study that wants a tight formation uses a smaller
robot. The barrier safety filter guards every pair, formation pairs included (tests/controllers/
test_barrier.py), so such a formation could not form at all under it."""

import subprocess
import sys

import pytest
import yaml

from testbed.build import prepare, robot_geometry
from testbed.scenario import ScenarioError, load_scenario, scenario_library
from testbed.worlds.robot import robot_urdf_path


def _robot_of_radius(tmp_path, radius_m):
    """The shipped robot shrunk to a footprint of ``radius_m``: its chassis cylinders (visual and
    collision) of that radius, the wheels (radius 0.05 m) moved in to reach no farther, the casters
    inside the chassis."""
    text = robot_urdf_path().read_text()
    replace = {'<cylinder radius="0.15"': f'<cylinder radius="{radius_m}"',
               '<origin xyz="0 0.1 0"': f'<origin xyz="0 {radius_m - 0.05:g} 0"',
               '<origin xyz="0 -0.1 0"': f'<origin xyz="0 -{radius_m - 0.05:g} 0"',
               '<origin xyz="0.11 0 -0.03"': f'<origin xyz="{radius_m - 0.04:g} 0 -0.03"',
               '<origin xyz="-0.11 0 -0.03"': f'<origin xyz="-{radius_m - 0.04:g} 0 -0.03"'}
    for old, new in replace.items():
        assert old in text, old
        text = text.replace(old, new)
    path = tmp_path / f"robot_{radius_m}.urdf"
    path.write_text(text)
    return path


def _grid(spacing, urdf=None, **more):
    fields = {**more, "backend": "kinematic", "robots.count": 4, "formation": {"shape": "grid", "spacing": spacing},
              "robots.start": [[0, 0, 0], [0, 2, 0], [2, 0, 0], [2, 2, 0]]}   # starts far apart: the slots decide
    if urdf is not None:
        fields["robots.urdf"] = str(urdf)
    return load_scenario("carry_triangle", {**fields, "payload.mode": "none"})


def test_a_0_3_m_grid_is_refused_with_robots_of_radius_0_15_and_accepted_with_radius_0_1(tmp_path):
    assert robot_geometry().body_radius_m == pytest.approx(0.15)   # the shipped robot
    with pytest.raises(ScenarioError) as info:
        prepare(_grid(0.3))
    assert info.value.field_path == "formation.spacing"
    assert "are 0.3 m apart" in info.value.message and "2 × 0.15 = 0.3 m" in info.value.message
    small = _robot_of_radius(tmp_path, 0.1)
    setup = prepare(_grid(0.3, small))
    assert setup.geometry.body_radius_m == pytest.approx(0.1)


def test_with_the_barrier_filter_the_slots_also_keep_its_margin(tmp_path):
    """2 × 0.1 = 0.2 m < 0.21 m: accepted without a filter; with the barrier's margin 0.02 m the
    filter keeps 0.22 m between centres, more than the slots give: refused, the margin named.
    The safety helper's comparison shape (0.3 m grid, radius 0.1 m, filter on) is accepted."""
    small = _robot_of_radius(tmp_path, 0.1)
    prepare(_grid(0.21, small))
    with pytest.raises(ScenarioError) as info:
        prepare(_grid(0.21, small, safety={"type": "barrier"}))
    assert info.value.field_path == "formation.spacing"
    assert "2 × 0.1 + safety.margin 0.02 = 0.22 m" in info.value.message
    prepare(_grid(0.21, small, safety={"type": "barrier", "margin": 0.005}))
    prepare(_grid(0.3, small, safety={"type": "barrier"}))
    with pytest.raises(ScenarioError):
        prepare(_grid(0.3, safety={"type": "barrier"}))


def test_the_closest_pair_is_named_whatever_the_shape(tmp_path):
    offsets = [[0, 0], [1, 0], [1.0, 0.24], [0, 1]]
    with pytest.raises(ScenarioError) as info:
        prepare(load_scenario("paper_fig2", {"robots.count": 4, "formation": {"shape": "offsets", "offsets": offsets},
                                             "robots.start": [[0, 0, 0], [3, 0, 0], [3, 3, 0], [0, 3, 0]]}))
    assert info.value.field_path == "formation.offsets"
    assert info.value.message.startswith("formation slots 1 and 2 are 0.24 m apart")


def test_validate_refuses_a_tight_grid_in_one_line(tmp_path):
    path = tmp_path / "tight.yaml"
    path.write_text(yaml.safe_dump({"name": "tight", "backend": "kinematic", "robots": {
        "count": 4, "start": [[0, 0, 0], [0, 2, 0], [2, 0, 0], [2, 2, 0]]}, "formation": {"shape": "grid",
                                                                                          "spacing": 0.24}}))
    proc = subprocess.run([sys.executable, "-m", "testbed", "validate", str(path)], capture_output=True, text=True,
                          timeout=60)
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2 and len(lines) == 1, proc.stderr
    assert lines[0].startswith(f"error: {path}: formation.spacing: formation slots ") and "0.24 m apart" in lines[0]


@pytest.mark.parametrize("name", sorted(scenario_library()))
def test_every_shipped_scenario_keeps_its_slots_more_than_two_radii_apart(name):
    """swap's robots pass side by side closer than two radii on their way: its slots are far apart."""
    prepare(load_scenario(name))
