"""The leader's path p0(s) from the scenario (``testbed.build.build_path``): each type from its own
fields (angles in degrees, a circle's direction from the sign of its ±360° sweep), and a path the
builder refuses is one line naming the field its message is about."""

import math

import numpy as np
import pytest

from testbed.build import _path_field, build_path
from testbed.errors import ScenarioError
from testbed.scenario import load_scenario


def _path(**path):
    return build_path(load_scenario("paper_fig2", {"path": path}))


def test_each_path_type_is_built_from_its_own_fields():
    arc = _path(type="arc", center=[1, 2], radius=2, start_angle=30, sweep=90)
    np.testing.assert_allclose(arc.position(0.0), [1 + math.sqrt(3), 3], atol=1e-12)
    assert arc.length == pytest.approx(math.pi) and arc.heading(0.0) == pytest.approx(math.radians(120))
    for sweep, heading in ((360, 120), (-360, -60)):        # left round, or right round
        circle = _path(type="circle", center=[1, 2], radius=2, start_angle=30, sweep=sweep)
        np.testing.assert_allclose(circle.position(0.0), [1 + math.sqrt(3), 3], atol=1e-12)
        assert circle.length == pytest.approx(4 * math.pi) and circle.heading(0.0) == pytest.approx(math.radians(heading))
    line = _path(type="line", points=[[1, 1], [4, 5]])
    assert line.length == pytest.approx(5.0) and line.heading(0.0) == pytest.approx(math.atan2(4, 3))
    np.testing.assert_allclose(line.position(5.0), [4, 5], atol=1e-12)
    corner = _path(type="polyline", points=[[0, 0], [2, 0], [2, 2]], corner_radius=0.5)
    assert corner.length == pytest.approx(4 - 2 * 0.5 + 0.5 * math.pi * 0.5)   # two legs cut by r, a quarter arc


@pytest.mark.parametrize("path, field, message", [
    ({"type": "polyline", "points": [[0, 0], [1, 0], [1, 1]], "corner_radius": 5}, "path.corner_radius",
     "corner_radius 5 m is too large for the leg from point 0 to 1 (1 m long)"),
    ({"type": "polyline", "points": [[0, 0], [1, 0], [0, 0]]}, "path.points", "polyline turns back on itself at point 1"),
    ({"type": "line", "points": [[0, 0], [1, 0], [2, 0]]}, "path.points",
     "a line takes exactly 2 points [start, end], got 3"),
    ({"type": "line", "points": [[1, 1], [1, 1]]}, "path.points", "line start and end are the same point"),
    ({"type": "arc", "sweep": 0}, "path.sweep", "arc sweep must not be 0"),
    ({"type": "circle", "sweep": 359.0}, "path.sweep", "a circle sweeps ±360°, got 359"),
], ids=["corner_too_large", "turns_back", "line_of_three", "line_of_one_point", "arc_without_sweep", "circle_short"])
def test_a_path_the_builder_refuses_is_one_line_naming_its_field(path, field, message):
    with pytest.raises(ScenarioError) as caught:
        _path(**path)
    assert (caught.value.field_path, caught.value.message) == (field, message)


def test_a_refusals_field_is_the_one_its_message_is_about():
    assert _path_field("polyline", "corner_radius must be > 0, got 0") == "path.corner_radius"
    assert _path_field("arc", "arc radius must be > 0, got 0") == "path.radius"
    assert _path_field("circle", "arc sweep must not be 0") == "path.sweep"
    assert _path_field("line", "x must be finite") == "path.points"
    assert _path_field("polyline", "x must be finite") == "path.points"
    assert _path_field("arc", "x must be finite") == "path.center"
    assert _path_field("circle", "x must be finite") == "path.center"


def test_a_planned_path_needs_the_formations_footprint():
    scenario = load_scenario("paper_fig2", {"path": {"type": "planned", "start": [0, 0, 0], "goal": [3, 0, 0]}})
    with pytest.raises(ValueError, match="footprint"):
        build_path(scenario)
