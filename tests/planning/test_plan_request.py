"""What ``testbed.build.plan_for`` asks the planner for (``testbed.planning.plan_path`` replaced by a
stand-in that keeps its arguments and answers a straight path): the scenario's start and goal with
headings turned to radians, the obstacles split into discs and boxes, the frame, planner, time
limit, corner radius and bounds, OMPL's seed (``path.seed``, else the scenario's); one plan per
request (cached), and ``prepare`` starting the formation at the plan's heading."""

import math

import numpy as np
import pytest

import controllers as C
import testbed.planning as planning
from testbed import build
from testbed.scenario import load_scenario

OBSTACLES = [{"at": [2.0, 1.5], "radius": 0.3}, {"box": {"center": [4.0, -1.0], "size": [1.0, 0.4], "yaw": 90.0}}]


@pytest.fixture
def asked(monkeypatch):
    calls = []

    def plan_path(**kwargs):
        calls.append(kwargs)
        start, goal = kwargs["start"], kwargs["goal"]
        return planning.Plan(path=C.straight(start[:2], goal[:2]), frame=kwargs["frame"], planner=kwargs["planner"],
                             seed=kwargs["seed"], start=start, goal=goal, waypoints=np.zeros((2, 2)), segments=[],
                             turn_radius_m=kwargs["turn_radius_m"], formation_heading_rad=0.25, planning_time_s=0.0,
                             min_clearance_m=1.0, margin_m=0.05, footprint=kwargs["footprint"])

    monkeypatch.setattr(planning, "plan_path", plan_path)
    monkeypatch.setattr(build, "_PLANS", {})
    return calls


def _scenario(**path):
    return load_scenario("carry_triangle", {
        "backend": "kinematic", "payload.mode": "none", "formation.frame": "translating", "seed": 7, "obstacles": OBSTACLES,
        "path": {"type": "planned", "start": [0.5, -0.5, 90.0], "goal": [6.0, 0.5, -30.0], "planner": "rrtconnect",
                 "time_limit": 3.5, "corner_radius": 0.6, **path}})


def test_the_planner_is_asked_for_the_scenarios_request_with_headings_in_radians(asked):
    scenario = _scenario(bounds=[-1, -3, 8, 3])
    setup = build.prepare(scenario)
    (kwargs,) = asked
    assert kwargs["start"] == pytest.approx((0.5, -0.5, math.pi / 2)) and kwargs["goal"] == pytest.approx(
        (6.0, 0.5, -math.pi / 6))
    np.testing.assert_array_equal(kwargs["obstacle_discs"], [[2.0, 1.5, 0.3]])
    np.testing.assert_allclose(kwargs["obstacle_boxes"], [[4.0, -1.0, 1.0, 0.4, math.pi / 2]], atol=1e-15)
    assert (kwargs["frame"], kwargs["planner"], kwargs["time_limit_s"], kwargs["turn_radius_m"], kwargs["seed"]) == (
        "translating", "rrtconnect", 3.5, 0.6, 7)
    assert kwargs["bounds"] == (-1.0, -3.0, 8.0, 3.0)
    footprint = kwargs["footprint"]
    np.testing.assert_array_equal(footprint.discs[:, :2], setup.formation.offsets)
    assert setup.plan is not None and setup.path is setup.plan.path
    np.testing.assert_allclose(setup.start_pose[:, 2], 0.25)          # the plan's formation heading, not the path's
    turn = np.array([[math.cos(0.25), -math.sin(0.25)], [math.sin(0.25), math.cos(0.25)]])
    np.testing.assert_allclose(setup.start_pose[:, :2], [0.5, -0.5] + setup.formation.offsets @ turn.T, atol=1e-9)


def test_a_path_seed_overrides_the_scenarios_and_a_request_is_planned_once(asked):
    scenario = _scenario(seed=3)
    footprint = build.footprint_of(scenario, np.array([[0.0, 0.5], [0.0, -0.5]]), build.robot_geometry())
    first = build.plan_for(scenario, footprint)
    assert build.plan_for(scenario, footprint) is first and len(asked) == 1 and asked[0]["seed"] == 3
    wider = build.footprint_of(scenario, np.array([[0.0, 0.6], [0.0, -0.6]]), build.robot_geometry())
    assert build.plan_for(scenario, wider) is not first and len(asked) == 2     # another footprint: planned anew
    other = _scenario(seed=4)
    build.plan_for(other, footprint)
    assert len(asked) == 3 and asked[2]["seed"] == 4


def test_the_cache_keeps_the_last_sixteen_plans(asked):
    scenario = _scenario()
    footprints = [build.footprint_of(scenario, np.array([[0.0, w], [0.0, -w]]), build.robot_geometry())
                  for w in np.linspace(0.4, 1.0, 17)]
    plans = [build.plan_for(scenario, f) for f in footprints]
    assert len(build._PLANS) == 16 and len(asked) == 17
    assert build.plan_for(scenario, footprints[-1]) is plans[-1] and len(asked) == 17    # kept
    assert build.plan_for(scenario, footprints[1]) is plans[1] and len(asked) == 17
    build.plan_for(scenario, footprints[0])                                               # the oldest was dropped
    assert len(asked) == 18
