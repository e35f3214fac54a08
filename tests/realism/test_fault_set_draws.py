"""What one trial draws from a fault set (``testbed.realism.fault_sets.draw``): the values, in the
documented order from the trial's own Generator (so trial s is the same trial in every campaign),
each robot selector, which faults a backend drops, and a push's force from its magnitude and
direction on the path's first heading."""

import math

import numpy as np
import pytest

from testbed.realism.fault_sets import draw
from testbed.scenario import load_scenario

# carry_triangle with a first leg along (3, 4): heading atan2(4, 3), cos 0.6, sin 0.8, so that
# a push along or across the path has both components (every shipped path starts along +x)
SLANTED = {"path.points": [[0, 0], [3, 4], [7, 4]]}


def test_the_draws_come_from_the_trial_s_generator_in_the_documented_order():
    """Entries in order (robot, then the fields in the entry's order, then a push's side), then the
    sensing and communication fields: the same values as drawing them by hand."""
    scenario = load_scenario("carry_triangle")                     # pybullet, 3 robots, heading 0
    spec = {"faults": [{"type": "stall", "robot": "any", "at": [3.0, 20.0], "duration": [2.0, 5.0]},
                       {"type": "push", "at": [4.0, 6.0], "duration": 0.5, "force": [5.0, 15.0]}],
            "sensing": {"position_noise": [0.0, 0.01], "heading_noise": 0.02},
            "communication": {"loss": [0.0, 0.1]}}
    for seed in range(6):
        got = draw(spec, scenario, np.random.default_rng(seed))
        rng = np.random.default_rng(seed)
        robot = int(rng.integers(3))
        at, duration = rng.uniform(3.0, 20.0), rng.uniform(2.0, 5.0)
        push_at = rng.uniform(4.0, 6.0)
        magnitude = rng.uniform(5.0, 15.0)
        side = rng.choice([-1.0, 1.0])
        position_noise, loss = rng.uniform(0.0, 0.01), rng.uniform(0.0, 0.1)
        assert got == {"faults": [{"type": "stall", "robot": robot, "at": at, "duration": duration},
                                  {"type": "push", "at": push_at, "duration": 0.5,
                                   "force": [0.0 * side, side * magnitude, 0.0]}],
                       "sensing.position_noise": position_noise, "sensing.heading_noise": 0.02,
                       "communication.loss": loss}
        assert all(type(v) is float for v in (got["faults"][0]["at"], got["sensing.position_noise"]))
        assert type(got["faults"][0]["robot"]) is int


def test_each_robot_selector():
    scenario = load_scenario("carry_triangle", {"backend": "ideal"})
    rng = np.random.default_rng(3)
    each = draw({"faults": [{"type": "wheel_noise", "robot": "each", "std": 0.05, "bias": [-0.02, 0.02]}]},
                scenario, rng)["faults"]
    assert [f["robot"] for f in each] == [0, 1, 2] and len({f["bias"] for f in each}) == 3   # one draw per robot
    assert all(-0.02 <= f["bias"] <= 0.02 and f["std"] == 0.05 for f in each)
    (fixed,) = draw({"faults": [{"type": "stall", "robot": 2, "at": 3.0}]}, scenario, rng)["faults"]
    assert fixed == {"type": "stall", "robot": 2, "at": 3.0}
    anyone = {draw({"faults": [{"type": "stall", "robot": "any"}]}, scenario, np.random.default_rng(s))["faults"][0]
              ["robot"] for s in range(30)}
    assert anyone == {0, 1, 2}
    (bare,) = draw({"faults": [{"type": "sensor_dropout", "at": 2.0}]}, scenario, rng)["faults"]
    assert bare == {"type": "sensor_dropout", "at": 2.0}          # no robot given: none drawn or added


def test_the_faults_a_backend_cannot_apply_are_left_out_and_the_rest_kept():
    spec = {"faults": [{"type": "push", "at": 3.0, "force": 2.0}, {"type": "wheel_slip", "robot": 0, "wheel": "left"},
                       {"type": "motor_weak", "robot": 1}, {"type": "stall", "robot": 1, "at": 3.0}]}
    for backend in ("kinematic", "ideal"):
        scenario = load_scenario("carry_triangle", {"backend": backend})
        assert draw(spec, scenario, np.random.default_rng(0))["faults"] == [{"type": "stall", "robot": 1, "at": 3.0}]
    got = draw(spec, load_scenario("carry_triangle"), np.random.default_rng(0))["faults"]
    assert [f["type"] for f in got] == ["push", "wheel_slip", "motor_weak", "stall"]
    assert got[1] == {"type": "wheel_slip", "robot": 0, "wheel": "left"}          # the wheel as named
    assert "robot" not in got[0]                                                  # on the payload


def test_a_push_with_nothing_to_carry_is_on_a_robot_drawn():
    scenario = load_scenario("paper_fig2", backend="pybullet")    # no payload
    robots = set()
    for s in range(30):
        (push,) = draw({"faults": [{"type": "push", "at": 3.0, "force": 2.0}]}, scenario,
                       np.random.default_rng(s))["faults"]
        robots.add(push["robot"])
        assert math.hypot(*push["force"][:2]) == pytest.approx(2.0)
    assert robots == {0, 1, 2}
    (on_one,) = draw({"faults": [{"type": "push", "robot": 1, "at": 3.0, "force": 2.0}]}, scenario,
                     np.random.default_rng(0))["faults"]
    assert on_one["robot"] == 1


def test_the_sections_and_the_faults_key_are_drawn_only_when_the_set_has_them():
    scenario = load_scenario("carry_triangle", {"backend": "ideal"})
    assert draw({}, scenario, np.random.default_rng(0)) == {}
    assert draw({"faults": []}, scenario, np.random.default_rng(0)) == {"faults": []}   # no faults, said so
    links = draw({"communication": {"delay": 0.05, "loss": [0.1, 0.1]}}, scenario, np.random.default_rng(0))
    assert links == {"communication.delay": 0.05, "communication.loss": 0.1}


def test_a_push_along_across_or_in_a_given_direction_on_a_slanted_path():
    scenario = load_scenario("carry_triangle", SLANTED)
    c, s = 0.6, 0.8

    def force(entry, seed=0):
        return draw({"faults": [{"type": "push", "at": 3.0, **entry}]}, scenario,
                    np.random.default_rng(seed))["faults"][0]["force"]

    assert force({"force": 5.0, "direction": "along"}) == pytest.approx([5 * c, 5 * s, 0.0])
    sides = set()
    for seed in range(20):
        fx, fy, fz = force({"force": 5.0}, seed)                  # across by default, the side drawn
        side = math.copysign(1.0, fy)
        sides.add(side)
        assert [fx, fy, fz] == pytest.approx([-side * 5 * s, side * 5 * c, 0.0])
        assert [fx, fy, fz] == pytest.approx(force({"force": 5.0, "direction": "across"}, seed))
    assert sides == {-1.0, 1.0}
    assert force({"force": 10.0, "direction": [3, 0, 4]}) == pytest.approx([6.0, 0.0, 8.0])   # made a unit vector
    assert force({"force": 10.0, "direction": [0, 0, 0]}) == [0.0, 0.0, 0.0]
    given = force({"force": [1, -2, 3]})                                            # as given, as floats
    assert given == [1.0, -2.0, 3.0] and all(type(f) is float for f in given)
    assert force({}) == [0.0, 0.0, 0.0]                                            # no force: none
    drawn = [math.hypot(*force({"force": [4.0, 6.0], "direction": "along"}, seed)) for seed in range(20)]
    assert all(4.0 <= f <= 6.0 for f in drawn) and max(drawn) - min(drawn) > 0.5


def test_a_planned_path_s_push_is_placed_on_the_path_its_seed_plans(monkeypatch):
    """The heading of a planned path is that of ``prepare`` (the plan), not of ``build_path``."""
    import testbed.build as build

    scenario = load_scenario("carry_triangle", SLANTED)
    seen = []

    class Prepared:
        path = build.build_path(scenario)

    monkeypatch.setattr(build, "prepare", lambda s: seen.append(s) or Prepared)
    planned = type("Planned", (), {"path": type("P", (), {"type": "planned"})(), "backend": "pybullet",
                                   "payload": scenario.payload, "robots": scenario.robots})()
    (push,) = draw({"faults": [{"type": "push", "at": 3.0, "force": 5.0, "direction": "along"}]}, planned,
                   np.random.default_rng(0))["faults"]
    assert seen == [planned] and push["force"] == pytest.approx([3.0, 4.0, 0.0])
