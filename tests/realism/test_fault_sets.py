"""Fault sets (``campaign --faults NAME|FILE``, ``--set fault_set.TYPE.FIELD``): what a trial draws."""

import math

import numpy as np
import pytest

from testbed import campaign
from testbed.cli import main
from testbed.realism.fault_sets import STANDARD, draw, load_fault_set, with_parameters
from testbed.scenario import load_scenario

FILE = """\
faults:
  - {type: stall, robot: any, at: [3, 20], duration: [2, 5]}
  - {type: push, at: [4, 6], duration: 0.5, force: [5, 15]}
  - {type: wheel_noise, robot: each, std: 0.05, bias: [-0.02, 0.02]}
communication: {delay: [0.0, 0.2]}
"""


def _draws(spec, scenario, n=40):
    return [draw(spec, scenario, np.random.default_rng([campaign.DRAW_SEED, s])) for s in range(n)]


def test_a_file_s_ranges_are_drawn_inside_their_bounds_and_the_push_is_across_the_path(tmp_path):
    path = tmp_path / "faults.yaml"
    path.write_text(FILE)
    scenario = load_scenario("carry_triangle")            # its path starts along +x
    draws = _draws(load_fault_set(path), scenario)
    stalls = [d["faults"][0] for d in draws]
    pushes = [d["faults"][1] for d in draws]
    assert all(3 <= s["at"] <= 20 and 2 <= s["duration"] <= 5 and s["robot"] in (0, 1, 2) for s in stalls)
    assert {s["robot"] for s in stalls} == {0, 1, 2}
    for p in pushes:
        fx, fy, fz = p["force"]
        assert fx == 0 and fz == 0 and 5 <= abs(fy) <= 15 and 4 <= p["at"] <= 6 and "robot" not in p
    assert {math.copysign(1, p["force"][1]) for p in pushes} == {-1, 1}   # either side
    assert all([f["robot"] for f in d["faults"][2:]] == [0, 1, 2] for d in draws)
    assert all(0 <= d["communication.delay"] <= 0.2 for d in draws)


def test_the_standard_push_is_10_N_below_the_plates_friction_limit():
    scenario = load_scenario("carry_triangle")
    limit = scenario.payload.friction * scenario.payload.mass * 9.81
    for d in _draws(STANDARD, scenario, 10):
        (push,) = [f for f in d["faults"] if f["type"] == "push"]
        assert np.linalg.norm(push["force"]) == pytest.approx(10.0) and 10.0 < 0.7 * limit


def test_set_changes_a_parameter_of_every_entry_of_its_type_and_the_backend_drops_what_it_cannot_apply():
    scenario = load_scenario("carry_triangle")
    changed = with_parameters(STANDARD, {"fault_set.push.force": 25.0, "fault_set.communication.delay": 0.5})
    for d in _draws(changed, scenario, 5):
        (push,) = [f for f in d["faults"] if f["type"] == "push"]
        assert np.linalg.norm(push["force"]) == pytest.approx(25.0) and d["communication.delay"] == 0.5
    assert STANDARD["faults"][2]["force"] == 10.0                     # the named set is not changed
    kinematic = load_scenario("carry_triangle", backend="kinematic")
    assert not [f for d in _draws(changed, kinematic, 5) for f in d["faults"] if f["type"] == "push"]
    trials = campaign.plan_trials(scenario, 2, "standard", {"fault_set.push.force": 25.0, "duration": 30.0})
    assert all(t.scenario.duration == 30.0 and "fault_set.push.force" not in t.overrides for t in trials)


@pytest.mark.parametrize("text, where", [
    ("faults: [{type: push, force: [15, 5]}]\n", "faults.0.force: a range is [low, high]"),
    ("faults: [{type: stall, robot: some}]\n", "faults.0.robot: an index, any or each"),
    ("faults: [{type: stall, at: .nan}]\n", "faults.0.at: a finite number or a range"),
    ("communication: {delay: fast}\n", "communication.delay: a finite number or a range"),
    ("fualts: []\n", "fualts: unknown key"),
], ids=["range", "robot", "at_nan", "delay", "unknown_key"])
def test_a_bad_fault_set_file_is_one_line_naming_the_file_and_field(tmp_path, capsys, text, where):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    out = tmp_path / "out"
    assert main(["campaign", "push_line", "--draws", "1", "--faults", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err == f"error: {path}: {where}" + err.split(where, 1)[1] and err.count("\n") == 1
    assert not out.exists()


def test_a_parameter_of_no_entry_is_refused_naming_it(capsys):
    assert main(["campaign", "push_line", "--draws", "1", "--set", "fault_set.fail.at=3"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: standard: fault_set.fail.at: the fault set has no 'fail' entry")
