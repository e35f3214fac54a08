"""testbed.planning: planned paths are collision-free for the inflated footprint (checked here at
1 cm spacing with controllers.geometry, not the planner's shapely checker), tangent-continuous,
deterministic for a seed, and the errors name path.start / path.goal."""

import math

import numpy as np
import pytest
from ompl import base as ob

from controllers.geometry import box_box_distance, disc_box_distance, disc_disc_distance
from testbed.errors import ScenarioError
from testbed.planning import Footprint, plan_path
from testbed.planning.dubins import dubins_segments

# three robots in a column under a 1.5 × 0.4 m plate; a wall at y = 2 with a 0.8 m doorway at x = 4,
# a floor and a ceiling wall: the plate (1.5 m along) only passes the door turned across the wall
COLUMN = Footprint(np.array([[0.6, 0, 0.15], [0, 0, 0.15], [-0.6, 0, 0.15]]), np.array([[0, 0, 1.5, 0.4, 0]]), 0.05)
DOORWAY = np.array([[1.1, 2.0, 5.0, 0.2, 0], [6.9, 2.0, 5.0, 0.2, 0], [3.5, -0.6, 10.0, 0.2, 0],
                    [3.5, 5.5, 10.0, 0.2, 0]])
NO_DISCS = np.zeros((0, 3))


def _independent_clearance(footprint, poses, discs, boxes):
    """Least signed distance minus margin over poses (N, 3): each footprint part placed by its own
    rotation here (not Footprint.placed) and measured against every obstacle."""
    x, y, th = poses[:, 0], poses[:, 1], poses[:, 2]
    c, s = np.cos(th), np.sin(th)
    worst = np.inf
    for px, py, r in footprint.discs:
        part = np.column_stack([x + c * px - s * py, y + s * px + c * py, np.full(len(x), r)])
        if len(discs):
            worst = min(worst, disc_disc_distance(part, discs).min())
        if len(boxes):
            worst = min(worst, disc_box_distance(part, boxes).min())
    for bx, by, lx, ly, yaw in footprint.boxes:
        part = np.column_stack([x + c * bx - s * by, y + s * bx + c * by, np.full(len(x), lx), np.full(len(x), ly),
                                th + yaw])
        if len(discs):
            worst = min(worst, disc_box_distance(discs, part).min())
        if len(boxes):
            worst = min(worst, box_box_distance(part, boxes).min())
    return worst - footprint.margin


def _poses_every_cm(plan):
    s = np.arange(0.0, plan.path.length, 0.01)
    s = np.append(s, plan.path.length)
    xy = plan.path.position(s)
    heading = plan.path.heading(s) if plan.frame == "path" else np.full(len(s), plan.formation_heading_rad)
    return np.column_stack([xy, heading]), s


def test_doorway_plan_turns_the_formation_and_is_collision_free_at_every_centimetre():
    plan = plan_path(footprint=COLUMN, obstacle_discs=NO_DISCS, obstacle_boxes=DOORWAY, start=(0, 0.8, 0),
                     goal=(7, 3.6, 0), frame="path", planner="rrtstar", time_limit_s=20, seed=0, turn_radius_m=0.8)
    poses, s = _poses_every_cm(plan)
    # on arcs the footprint's ends (0.79 m out) move 1 + 0.79/0.8 times as fast as p0: check there too
    dense = plan.poses(0.005)
    assert _independent_clearance(COLUMN, np.concatenate([poses, dense]), NO_DISCS, DOORWAY) >= 0
    # it passes the doorway: crosses y = 2 between the door posts, heading within 25° of +y there
    crossing = np.argmax(poses[:, 1] > 2.0)
    assert 3.6 < poses[crossing, 0] < 4.4 and abs(poses[crossing, 2] - math.pi / 2) % (2 * math.pi) < math.radians(25)
    # ends at the goal pose; tangent-continuous, unit speed in s (‖∂p0/∂s‖ = 1)
    np.testing.assert_allclose(plan.path.position(plan.path.length), [7, 3.6], atol=1e-6)
    assert abs(math.remainder(float(plan.path.heading(plan.path.length)), 2 * math.pi)) < 1e-6
    step = np.linalg.norm(np.diff(plan.path.position(s), axis=0), axis=1)
    np.testing.assert_allclose(step[:-1], 0.01, rtol=1e-5)   # chords of 1 cm arcs
    assert np.max(np.abs(np.diff(plan.path.heading(s)))) <= 0.01 / 0.8 + 1e-9
    assert plan.length_m >= plan.straight_line_m


def test_translating_plan_with_rounded_corners_is_collision_free_at_every_centimetre():
    # an L: along a corridor y ∈ [−0.6, 0.6] to x = 4, then up a corridor x ∈ [3.4, 4.6]; a pillar in the bend
    walls = np.array([[1.7, 0.8, 3.4, 0.2, 0], [2.3, -0.8, 4.6, 0.2, 0], [3.3, 3.1, 0.2, 4.6, 0],
                      [4.7, 2.35, 0.2, 6.1, 0]])
    pillar = np.array([[4.55, -0.55, 0.1]])
    square = Footprint(np.array([[0.25, 0.25, 0.15], [0.25, -0.25, 0.15], [-0.25, -0.25, 0.15],
                                 [-0.25, 0.25, 0.15]]), np.zeros((0, 5)), 0.03)
    plan = plan_path(footprint=square, obstacle_discs=pillar, obstacle_boxes=walls, start=(0, 0, 0), goal=(4, 4, 0),
                     frame="translating", planner="rrtconnect", time_limit_s=20, seed=3, turn_radius_m=1.0)
    poses, _ = _poses_every_cm(plan)
    assert _independent_clearance(square, poses, pillar, walls) >= 0
    np.testing.assert_allclose(plan.path.position(plan.path.length), [4, 4], atol=1e-6)
    assert np.all(poses[:, 2] == 0.0)   # translating: the formation keeps the start heading


@pytest.mark.slow
def test_same_seed_gives_the_identical_plan():
    kwargs = dict(footprint=COLUMN, obstacle_discs=NO_DISCS, obstacle_boxes=DOORWAY, start=(0, 0.8, 0),
                  goal=(7, 3.6, 0), frame="path", planner="bitstar", time_limit_s=20, turn_radius_m=0.8)
    a, b = plan_path(seed=5, **kwargs), plan_path(seed=5, **kwargs)
    assert np.array_equal(a.waypoints, b.waypoints) and a.segments == b.segments
    assert a.to_json()["samples_xy"] == b.to_json()["samples_xy"]


def test_start_or_goal_in_collision_and_unreachable_goal_name_the_field():
    kwargs = dict(footprint=COLUMN, obstacle_discs=NO_DISCS, obstacle_boxes=DOORWAY, frame="path",
                  planner="rrtstar", seed=0, turn_radius_m=0.8)
    with pytest.raises(ScenarioError) as err:
        plan_path(start=(4.0, 2.0, 0.0), goal=(7, 3.6, 0), time_limit_s=5, **kwargs)
    assert err.value.field_path == "path.start"
    with pytest.raises(ScenarioError) as err:
        plan_path(start=(0, 0.8, 0), goal=(1.0, 5.4, 0), time_limit_s=5, **kwargs)
    assert err.value.field_path == "path.goal" and "overlaps" in err.value.message
    # the doorway closed, and the room's open ends walled off too (the dividing wall alone
    # leaves a way round its ends, which a fast enough search finds): no path exists
    closed = np.vstack([DOORWAY, [[4.0, 2.0, 1.0, 0.2, 0], [-1.6, 2.45, 0.2, 6.5, 0], [9.5, 2.45, 0.2, 6.5, 0]]])
    with pytest.raises(ScenarioError) as err:
        plan_path(start=(0, 0.8, 0), goal=(7, 3.6, 0), time_limit_s=0.5, **{**kwargs, "obstacle_boxes": closed})
    assert err.value.field_path == "path.goal" and "time_limit" in err.value.message


def test_dubins_segments_reach_the_goal_and_are_as_short_as_omplss():
    radius = 0.7
    space = ob.DubinsStateSpace(radius)
    a, b = space.allocState(), space.allocState()
    rng = np.random.default_rng(0)
    for _ in range(500):
        s, g = rng.uniform(-3, 3, 3), rng.uniform(-3, 3, 3)
        for state, pose in ((a, s), (b, g)):
            state.setX(pose[0])
            state.setY(pose[1])
            state.setYaw(pose[2])
        segments = dubins_segments(s, g, radius)
        assert sum(length for length, _ in segments) == pytest.approx(space.distance(a, b), abs=1e-6)
        assert all(kappa in (0.0, 1 / radius, -1 / radius) for _, kappa in segments)
