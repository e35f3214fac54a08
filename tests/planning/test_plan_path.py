"""``plan_path`` itself: what it refuses before any search, how it retries a plan that fails
verification, and small real plans with each planner (OMPL in-process; each problem is a disc
round one post, solved in well under a second on the 2-core machine).

tests/planning/test_planning.py plans the doorway and the corner cases (seconds each, outside
mutmut's selection); these are the cheap ones it can run per mutant.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from testbed.errors import ScenarioError
from testbed.planning import planner as P
from testbed.planning.dubins import dubins_segments, segments_length
from testbed.planning.footprint import Footprint, clearance

NO_DISCS = np.zeros((0, 3))
NO_BOXES = np.zeros((0, 5))
DISC = Footprint(np.array([[0.0, 0.0, 0.1]]), NO_BOXES, 0.02)
AHEAD = Footprint(np.array([[0.5, 0.0, 0.1]]), NO_BOXES, 0.02)        # one robot 0.5 m ahead of the leader
POST = np.array([[1.0, 0.0, 0.3]])
ROOM = (-0.5, -1.0, 2.5, 1.0)                                           # x low, y low, x high, y high


def _plan(**kwargs):
    args = dict(footprint=DISC, obstacle_discs=POST, obstacle_boxes=NO_BOXES, start=(0.0, 0.0, 0.0),
                goal=(2.0, 0.0, 0.0), frame="translating", planner="rrtconnect", time_limit_s=5.0, seed=0,
                turn_radius_m=0.3, bounds=ROOM)
    return P.plan_path(**(args | kwargs))


# -- refused before a search -------------------------------------------------------------------


def test_an_unknown_planner_and_a_two_way_planner_on_dubins_curves_are_refused_naming_the_planner():
    with pytest.raises(ScenarioError, match="rrtconnect | rrtstar | bitstar | prm") as error:
        _plan(planner="astar")
    assert error.value.field_path == "path.planner"
    for two_way in ("rrtconnect", "prm"):
        with pytest.raises(ScenarioError, match=f"{two_way} joins states in either direction.*rrtstar or bitstar") \
                as error:
            _plan(planner=two_way, frame="path")
        assert error.value.field_path == "path.planner"


def test_a_start_or_goal_overlapping_an_obstacle_is_refused_with_the_overlap():
    # the disc (0.1 m + 0.02 m margin) 0.35 m from the post's centre overlaps its 0.3 m rim by 0.07 m
    with pytest.raises(ScenarioError, match=r"margin 0\.02 m\) overlaps an obstacle there by 0\.07 m") as error:
        _plan(start=(0.65, 0.0, 0.0))
    assert error.value.field_path == "path.start"
    with pytest.raises(ScenarioError, match=r"by 0\.07 m") as error:
        _plan(goal=(1.0, 0.35, 0.0))
    assert error.value.field_path == "path.goal"


def test_in_the_translating_frame_the_goal_is_checked_at_the_start_heading(monkeypatch):
    """The robot ahead is at the goal + 0.5 m along the start heading (x): facing y at the goal would put
    it on the post at (2.0, 0.5), facing x puts it 0.5 m from the post, clear."""
    post = np.array([[2.0, 0.5, 0.1]])
    goal = (2.0, 0.0, 0.5 * math.pi)
    with pytest.raises(ScenarioError) as error:   # the path frame turns with the goal heading: on the post
        _plan(footprint=AHEAD, obstacle_discs=post, goal=goal, frame="path", planner="rrtstar", bounds=(-1, -1, 3, 2))
    assert error.value.field_path == "path.goal"
    checked = []

    class Stop(Exception):
        pass

    class Checker(P.ShapelyChecker):
        def free(self, x, y, heading):
            checked.append((x, y, heading))
            if len(checked) == 2:
                raise Stop
            return super().free(x, y, heading)

    monkeypatch.setattr(P, "ShapelyChecker", Checker)
    with pytest.raises(Stop):
        _plan(footprint=AHEAD, obstacle_discs=post, goal=goal, bounds=(-1, -1, 3, 2))
    assert checked == [(0.0, 0.0, 0.0), (2.0, 0.0, 0.0)]


@pytest.mark.parametrize("frame, planner, slack", [("translating", "rrtconnect", "0.0101"),
                                                   ("path", "rrtstar", "0.0121")], ids=["translating", "path"])
def test_a_start_inside_the_planners_allowance_is_refused_with_that_allowance(frame, planner, slack):
    """Clear of the post by 5 mm (clearance ≥ 0), but the planner's check adds half its 2 cm motion-check
    step, times 1 + reach / turning radius on Dubins curves (reach 0.1 m, radius 0.5 m: 1.2), + 0.1 mm."""
    with pytest.raises(ScenarioError, match=f"within margin \\+ {slack} m") as error:
        _plan(start=(1.0 - 0.3 - 0.12 - 0.005, 0.0, 0.0), frame=frame, planner=planner, turn_radius_m=0.5)
    assert error.value.field_path == "path.start"


def test_a_start_that_just_touches_an_obstacle_does_not_overlap_it_but_is_inside_the_allowance():
    """Clearance exactly 0 (binary-exact numbers) is collision-free, so the refusal is the allowance's."""
    touching = Footprint(np.array([[0.0, 0.0, 0.125]]), NO_BOXES, 0.0)
    post = np.array([[1.0, 0.375, 0.25]])
    assert clearance(touching, [(1.0, 0.0, 0.0)], post, NO_BOXES)[0] == 0.0
    with pytest.raises(ScenarioError, match="discretization allowance") as error:
        _plan(footprint=touching, obstacle_discs=post, start=(1.0, 0.0, 0.0))
    assert error.value.field_path == "path.start"


# -- retried with a wider allowance ------------------------------------------------------------


def test_a_plan_that_fails_verification_is_searched_again_with_the_next_seed_and_twice_the_slack(monkeypatch):
    searched, checkers = [], []
    states = np.array([[0.0, 0.0], [2.0, 0.0]])

    class Checker(P.ShapelyChecker):
        def __init__(self, footprint, discs, boxes, slack_m):
            checkers.append(slack_m)
            super().__init__(footprint, discs, boxes, slack_m)

    def search(footprint, checker, start, goal, frame, planner, time_limit_s, seed, turn_radius_m, low, high, slack, t0):
        searched.append((seed, slack, checkers[-1], low.tolist(), high.tolist()))
        return states + len(searched)

    verified = iter([None, None, ("path", [(2.0, 0.0)], 0.15, 0.04)])
    monkeypatch.setattr(P, "ShapelyChecker", Checker)
    monkeypatch.setattr(P, "_search", search)
    monkeypatch.setattr(P, "_to_path", lambda *args: next(verified))
    plan = _plan(seed=7, start=(0, 0, 0.25), turn_radius_m=0.3)
    slack = 0.5 * 0.02 + 1e-4
    assert [s[:3] for s in searched] == [(7, slack, slack), (8, 2 * slack, 2 * slack), (9, 4 * slack, 4 * slack)]
    assert all(s[3:] == ([-0.5, -1.0], [2.5, 1.0]) for s in searched)       # the bounds given
    assert plan.seed == 7 and plan.frame == "translating" and plan.planner == "rrtconnect"
    assert np.array_equal(plan.waypoints, states + 3)                          # the third search's states
    assert (plan.path, plan.segments, plan.turn_radius_m, plan.min_clearance_m) == ("path", [(2.0, 0.0)], 0.15, 0.04)
    assert plan.start == (0.0, 0.0, 0.25) and plan.goal == (2.0, 0.0, 0.0) and plan.formation_heading_rad == 0.25
    assert all(type(v) is float for v in plan.start + plan.goal)
    assert plan.margin_m == 0.02 and plan.footprint is DISC and 0.0 <= plan.planning_time_s < 60.0

    searched.clear()
    verified = iter([None] * 3)
    with pytest.raises(ScenarioError, match="failed the clearance check") as error:
        _plan(bounds=None)
    assert error.value.field_path == "path.goal" and len(searched) == 3
    low, high = P._bounds(DISC, POST, NO_BOXES, (0.0, 0.0, 0.0), (2.0, 0.0, 0.0))   # without bounds: the scene's
    assert searched[0][3:] == (low.tolist(), high.tolist())


def test_on_dubins_curves_the_slack_grows_with_the_footprints_reach_over_the_turning_radius(monkeypatch):
    searched = []

    def search(*args):
        searched.append(args[11])
        return np.array([[0.0, 0.0, 0.0], [2.0, 0.0, 0.0]])

    monkeypatch.setattr(P, "_search", search)
    monkeypatch.setattr(P, "_to_path", lambda *args: ("path", [], 0.4, 0.1))
    _plan(footprint=AHEAD, obstacle_discs=np.array([[1.0, 1.0, 0.1]]), frame="path", planner="bitstar",
          turn_radius_m=0.4, bounds=(-1, -1, 3, 2))
    assert searched == [pytest.approx(0.5 * 0.02 * (1.0 + 0.6 / 0.4) + 1e-4, rel=1e-12)]


# -- small real plans --------------------------------------------------------------------------


def _ends(plan):
    path = plan.path
    return (path.position(0.0), float(path.heading(0.0)), path.position(path.length), float(path.heading(path.length)))


@pytest.mark.parametrize("planner", ["rrtconnect", "prm"])
def test_a_translating_plan_goes_round_the_post_from_start_to_goal_and_is_verified(planner):
    plan = _plan(planner=planner, start=(0.0, 0.0, 0.4))
    start_xy, _, end_xy, _ = _ends(plan)
    np.testing.assert_allclose(start_xy, [0.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(end_xy, [2.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(plan.waypoints[[0, -1]], [[0.0, 0.0], [2.0, 0.0]], atol=1e-9)
    assert plan.waypoints.shape[1] == 2 and len(plan.waypoints) >= 3     # not straight through the post
    poses = plan.poses()
    assert np.all(poses[:, 2] == 0.4)                                     # the start heading, kept
    assert plan.min_clearance_m == pytest.approx(clearance(DISC, poses, POST, NO_BOXES).min(), abs=1e-15)
    assert plan.min_clearance_m >= 0.0
    # the search stays inside the bounds given: every waypoint, grown by nothing, inside the room
    assert np.all(plan.waypoints >= [-0.5, -1.0]) and np.all(plan.waypoints <= [2.5, 1.0])
    assert plan.length_m > 2.0 * math.hypot(1.0, 0.42) - 1e-9            # round the post's inflated rim


@pytest.mark.parametrize("planner", ["rrtstar", "bitstar"])
def test_a_dubins_plan_starts_and_ends_on_the_poses_with_their_headings_on_curves_of_the_radius(planner):
    plan = _plan(planner=planner, frame="path", start=(0.0, -0.6, 0.0), goal=(2.0, 0.6, 0.5 * math.pi),
                 turn_radius_m=0.3)
    start_xy, start_heading, end_xy, end_heading = _ends(plan)
    np.testing.assert_allclose(start_xy, [0.0, -0.6], atol=1e-6)
    np.testing.assert_allclose(end_xy, [2.0, 0.6], atol=1e-6)
    assert abs(math.remainder(start_heading, 2 * math.pi)) < 1e-6
    assert abs(math.remainder(end_heading - 0.5 * math.pi, 2 * math.pi)) < 1e-6
    assert {k for _, k in plan.segments} <= {0.0, 1 / 0.3, -1 / 0.3} and plan.turn_radius_m == 0.3
    assert plan.waypoints.shape[1] == 3
    assert plan.length_m >= segments_length(dubins_segments((0.0, -0.6, 0.0), (2.0, 0.6, 0.5 * math.pi), 0.3)) - 1e-9
    poses = plan.poses()
    assert plan.min_clearance_m == pytest.approx(clearance(DISC, poses, POST, NO_BOXES).min(), abs=1e-15)
    assert plan.min_clearance_m >= 0.0


def test_the_same_seed_gives_the_same_plan_and_an_unreachable_goal_is_refused_within_the_time_limit():
    for seed in (0, 1, 3):      # OMPL ignores a seed of 0: none of these may reach it as 0
        first, again = _plan(seed=seed), _plan(seed=seed)
        assert np.array_equal(first.waypoints, again.waypoints) and first.segments == again.segments
    # a goal walled in by four posts: nothing reaches it, and the search stops at its time limit
    walls = np.array([[1.0, 1.0, 0.45], [2.4, 1.0, 0.45], [1.7, 0.3, 0.45], [1.7, 1.7, 0.45]])
    for planner in ("rrtconnect", "prm"):
        with pytest.raises(ScenarioError, match=rf"path.time_limit \(0.3 s, planner {planner}\)") as error:
            _plan(obstacle_discs=walls, goal=(1.7, 1.0, 0.0), bounds=(-0.5, -0.5, 3.0, 2.5), time_limit_s=0.3,
                  planner=planner)
        assert error.value.field_path == "path.goal"


def test_an_optimizing_planner_stops_after_a_count_of_checks_so_the_same_seed_gives_the_same_plan():
    """RRT* refines for a fixed number of validity checks past its first solution, not for a time: two
    plans of one seed are the same, to the bit, however loaded the machine is."""
    kwargs = dict(planner="rrtstar", frame="path", start=(0.0, -0.6, 0.0), goal=(2.0, 0.6, 0.5 * math.pi), seed=1)
    first, again = _plan(**kwargs), _plan(**kwargs)
    assert np.array_equal(first.waypoints, again.waypoints) and first.segments == again.segments


@pytest.mark.parametrize("planner, frame, solves", [("rrtconnect", "translating", 1), ("rrtstar", "path", 3),
                                                    ("bitstar", "path", 3)], ids=["rrtconnect", "rrtstar", "bitstar"])
def test_the_search_runs_in_chunks_of_checks_and_refines_for_two_chunks_past_its_first_solution(
        monkeypatch, planner, frame, solves):
    """An easy problem, solved within the first chunk of 2,000 validity checks: RRT-Connect stops there,
    the optimizing planners run REFINE_CHUNKS = 2 more chunks. Each chunk stops once its checks are used
    (counted here where they reach the shapely checker: a state outside the bounds is refused before it,
    and the planner finishes the iteration in hand, so a chunk is within 10 % of 2,000); the last one may
    end sooner, when the planner has nothing left to improve (BIT* after other plans in the process)."""
    checks, chunks = [0], []
    real_free, real_make = P.ShapelyChecker.free, P._make_planner

    def free(self, x, y, heading):
        checks[0] += 1
        return real_free(self, x, y, heading)

    class Counted:
        def __init__(self, algo):
            self.algo = algo

        def __getattr__(self, name):
            return getattr(self.algo, name)

        def solve(self, condition):
            before = checks[0]
            solved = self.algo.solve(condition)
            chunks.append(checks[0] - before)
            return solved

    monkeypatch.setattr(P.ShapelyChecker, "free", free)
    monkeypatch.setattr(P, "_make_planner", lambda og, ob, name, si: Counted(real_make(og, ob, name, si)))
    _plan(planner=planner, frame=frame, start=(0.0, -0.6, 0.0), goal=(2.0, 0.6, 0.5 * math.pi), seed=1)
    assert len(chunks) == solves
    if solves > 1:
        assert all(0.9 * P.CHUNK_CHECKS <= n <= 1.1 * P.CHUNK_CHECKS for n in chunks[:-1]), chunks
        assert chunks[-1] <= 1.1 * P.CHUNK_CHECKS, chunks
