"""A robot the scenario names that cannot be read (``testbed.build.robot_model``/``robot_geometry``):
a missing file, a file that is not XML, a joint the URDF does not have, and a carry without a
deck are each one refusal naming the field to fix (``robots.urdf`` or ``robots.joints``), with
the file's name and the reader's one line; a robot without a deck may push or go bare."""

import pytest

from testbed.build import prepare
from testbed.errors import ScenarioError
from testbed.scenario import load_scenario


def _refusal(overrides):
    with pytest.raises(ScenarioError) as caught:
        prepare(load_scenario("paper_fig2", overrides))
    return caught.value.field_path, caught.value.message


def test_a_robot_file_that_cannot_be_used_names_the_field_to_fix(tmp_path):
    missing = tmp_path / "nope.urdf"
    assert _refusal({"robots.urdf": str(missing)}) == ("robots.urdf", f"no such file: {missing}")
    broken = tmp_path / "broken.urdf"
    broken.write_text('<robot name="x"><link')
    assert _refusal({"robots.urdf": str(broken)}) == ("robots.urdf", "broken.urdf: unclosed token: line 1, column 16")
    assert _refusal({"robots.joints.left_wheel": "no_such_joint"}) == (
        "robots.joints", "diff_drive.urdf: URDF must have exactly one <joint name='no_such_joint'>, found 0")


def test_only_a_carry_needs_a_deck():
    assert _refusal({"robots.joints.deck": None, "payload.mode": "carry"}) == (
        "robots.joints.deck", "payload mode carry needs robots with a deck")
    assert prepare(load_scenario("paper_fig2", {"robots.joints.deck": None, "payload.mode": "none"})).robot.deck_joint \
        is None
