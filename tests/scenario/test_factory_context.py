"""The run's facts that ``testbed.build.prepare`` hands every plug-in factory (``registry.Context``):
the robots' count, limits and radius, the control step, the obstacles split into discs and boxes,
the run's generator, the payload mode, and for the coordinator the formation, path, frame, slots
and where the virtual vehicles start (the slots turned to the path's start heading in the
translating frame, as they are in the path frame; from the robots when they are placed).
The tracker and the safety filter also get the robots' start poses."""

import math

import numpy as np
import pytest

from testbed import build, registry
from testbed.scenario import load_scenario

OBSTACLES = [{"at": [4.0, 3.0], "radius": 0.25}, {"box": {"center": [6.0, -3.0], "size": [1.0, 0.5], "yaw": 30.0}},
             {"at": [-4.0, 5.0], "radius": 0.5}]


def _contexts(monkeypatch, name, overrides, rng=None):
    seen = {}
    real = registry.build

    def build_and_keep(kind, section, context):
        seen[kind] = context
        return real(kind, section, context)

    monkeypatch.setattr(registry, "build", build_and_keep)
    setup = build.prepare(load_scenario(name, overrides), rng)
    return setup, seen


def test_every_factory_gets_the_robots_limits_the_scene_and_the_runs_generator(monkeypatch):
    rng = np.random.default_rng(11)
    setup, seen = _contexts(monkeypatch, "carry_triangle", {
        "backend": "kinematic", "rates.control_hz": 30, "robots.max_speed": 0.7, "robots.max_turn_rate": 1.9,
        "obstacles": OBSTACLES, "safety.type": "barrier"}, rng)
    assert set(seen) == {"coordinator", "tracker", "safety"}
    for kind, c in seen.items():
        assert (c.num_robots, c.max_speed, c.max_turn_rate, c.payload_mode) == (3, 0.7, 1.9, "carry"), kind
        assert c.control_dt == pytest.approx(1 / 30, rel=1e-15) and c.robot_radius == setup.geometry.body_radius_m
        assert c.obstacles == ((4.0, 3.0, 0.25), (-4.0, 5.0, 0.5)), kind
        assert c.boxes == ((6.0, -3.0, 1.0, 0.5, math.radians(30.0)),), kind
        assert c.rng is rng, kind
        assert c.formation is setup.formation and c.path is setup.path and c.frame == "translating", kind
    assert seen["coordinator"].start_pose is None            # the coordinator places the robots
    for kind in ("tracker", "safety"):
        np.testing.assert_array_equal(seen[kind].start_pose, setup.start_pose)


def test_without_a_generator_the_factories_get_one_seeded_with_the_scenarios_seed(monkeypatch):
    _, seen = _contexts(monkeypatch, "paper_fig2", {"seed": 1234})
    assert seen["tracker"].rng.random() == np.random.default_rng(1234).random()


@pytest.mark.parametrize("frame", ["translating", "path"])
def test_the_virtual_vehicles_start_at_the_slots_turned_to_the_start_heading_in_the_translating_frame(
        monkeypatch, frame):
    heading = math.atan2(3, 4)
    setup, seen = _contexts(monkeypatch, "carry_triangle", {
        "backend": "kinematic", "formation.frame": frame, "path": {"type": "line", "points": [[1, 2], [5, 5]]}})
    c = seen["coordinator"]
    np.testing.assert_array_equal(c.offsets, setup.formation.offsets)
    turn = np.array([[math.cos(heading), -math.sin(heading)], [math.sin(heading), math.cos(heading)]])
    want = c.offsets @ turn.T if frame == "translating" else c.offsets
    np.testing.assert_allclose(c.initial_offsets, want, atol=1e-12)
    # the robots start on their references, facing the path's start heading
    np.testing.assert_allclose(setup.start_pose[:, :2], [1, 2] + c.offsets @ turn.T, atol=1e-9)
    np.testing.assert_allclose(setup.start_pose[:, 2], heading, atol=1e-12)


@pytest.mark.parametrize("frame", ["translating", "path"])
def test_placed_robots_are_where_the_virtual_vehicles_start_in_the_coordinators_frame(monkeypatch, frame):
    heading = math.atan2(3, 4)
    start = [[0.0, 1.0, 90.0], [2.0, 1.5, -45.0], [1.0, 3.5, 180.0]]
    setup, seen = _contexts(monkeypatch, "carry_triangle", {
        "backend": "kinematic", "payload.mode": "none", "formation.frame": frame, "robots.start": start,
        "path": {"type": "line", "points": [[1, 2], [5, 5]]}})
    c = seen["coordinator"]
    np.testing.assert_allclose(c.start_pose, [[0, 1, math.pi / 2], [2, 1.5, -math.pi / 4], [1, 3.5, math.pi]],
                               atol=1e-15)
    from_leader = np.array(start)[:, :2] - [1, 2]
    turn = np.array([[math.cos(heading), -math.sin(heading)], [math.sin(heading), math.cos(heading)]])
    want = from_leader if frame == "translating" else from_leader @ turn    # into the path frame
    np.testing.assert_allclose(c.initial_offsets, want, atol=1e-12)
    np.testing.assert_array_equal(setup.start_pose, c.start_pose)
