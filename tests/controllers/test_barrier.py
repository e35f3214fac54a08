"""The barrier-certificate safety filter (controllers.barrier): its one-step guarantee, its no-op and its brake."""

import numpy as np
import pytest

from controllers.barrier import _TIGHTEN, BarrierFilter, arena_clearance, disc_clearance, neighbour_pairs
from controllers.protocols import SafetyFilter
from testbed.worlds.kinematic import unicycle_step

R, V_MAX, W_MAX, DT = 0.15, 0.5, 2.0, 1 / 30
OBSTACLES = np.array([[0.0, 0.0, 0.3], [2.0, 1.0, 0.2]])
BOUNDARY = (-3.0, -3.0, 3.0, 3.0)


def make(**kw):
    kw = {"robot_radius": R, "max_speed": V_MAX, "max_turn_rate": W_MAX, "control_dt": DT, **kw}
    return BarrierFilter(**kw)


def look_ahead_points(f, pose):
    return pose[:, :2] + f.look_ahead * np.column_stack([np.cos(pose[:, 2]), np.sin(pose[:, 2])])


def safe_configuration(f, rng, m, box=2.6):
    """Random poses with every barrier h ≥ 0 (pairs, both discs, the arena), crowded enough to bind."""
    pose = np.empty((0, 3))
    while len(pose) < m:
        candidate = np.array([*rng.uniform(-box, box, 2), rng.uniform(-np.pi, np.pi)])
        p = look_ahead_points(f, candidate[None])[0]
        others = look_ahead_points(f, pose)
        if len(pose) and np.min(np.hypot(*(others - p).T)) < f.pair_distance:
            continue
        if np.min(np.hypot(*(OBSTACLES[:, :2] - p).T) - OBSTACLES[:, 2]) < f.obstacle_distance:
            continue
        if min(p[0] - BOUNDARY[0], p[1] - BOUNDARY[1], BOUNDARY[2] - p[0], BOUNDARY[3] - p[1]) < f.obstacle_distance:
            continue
        pose = np.vstack([pose, candidate])
    return pose


def random_commands(rng, m):
    return rng.uniform(-V_MAX, V_MAX, m), rng.uniform(-W_MAX, W_MAX, m)


def test_meets_the_safety_filter_protocol():
    assert isinstance(make(), SafetyFilter)


@pytest.mark.parametrize("n", [30, 400])
def test_neighbour_pairs_are_exactly_the_pairs_closer_than_the_radius(n):
    rng = np.random.default_rng(n)
    points = rng.uniform(0, 12, size=(n, 2))
    points[: n // 4] = np.round(points[: n // 4])   # points on cell edges, and duplicates
    for radius in (0.5, 1.0, 3.7):
        i, j = neighbour_pairs(points, radius)
        d = np.hypot(*(points[:, None] - points[None]).transpose(2, 0, 1))
        bi, bj = np.nonzero(np.triu(d < radius, 1))
        assert sorted(zip(i.tolist(), j.tolist())) == sorted(zip(bi.tolist(), bj.tolist()))


def test_the_verlet_list_finds_exactly_the_pairs_a_fresh_search_finds():
    """Along a run the filter's kept list (rebuilt only after half the skin of motion) always yields
    the pairs a cell-grid search from scratch yields."""
    f = make()
    rng = np.random.default_rng(5)
    pose = np.column_stack([rng.uniform(0, 8, (120, 2)), rng.uniform(-np.pi, np.pi, 120)])
    v, omega = rng.uniform(-V_MAX, V_MAX, 120), rng.uniform(-W_MAX, W_MAX, 120)
    rebuilt = 0
    for step in range(90):
        before = f._verlet_points
        found = f._pairs_within_sensing_radius(look_ahead_points(f, pose))
        rebuilt += f._verlet_points is not before
        fresh = neighbour_pairs(look_ahead_points(f, pose), f.sensing_radius)
        assert sorted(zip(*map(np.ndarray.tolist, found))) == sorted(zip(*map(np.ndarray.tolist, fresh)))
        pose = unicycle_step(pose, v, omega, DT)
    assert 3 <= rebuilt < 45


def test_the_motion_bound_keeps_a_list_only_where_the_exact_test_keeps_it():
    """``_unmoved`` (|Δx| + l |Δφ|, no trigonometry) says "unmoved" only where every look-ahead point is
    within half the skin of where it was at the last search: then the exact test would keep the list too.
    Motions spread over both sides of the threshold, headings turned by up to a few radians."""
    from controllers.barrier import VERLET_SKIN

    f = make()
    rng = np.random.default_rng(8)
    kept = refused = 0
    for trial in range(400):
        m = int(rng.integers(1, 40))
        # a metre or more apart: the search finds no pair (only then is the bound used)
        start = np.column_stack([3.0 * np.arange(m) + rng.uniform(-1, 1, m), rng.uniform(-50, 50, m),
                                 rng.uniform(-np.pi, np.pi, m)])
        f._verlet(look_ahead_points(f, start) @ [1, 1j], start)   # a search from these poses
        assert f._verlet_pose is not None
        step = np.column_stack([rng.normal(0, 0.04, (m, 2)), rng.normal(0, 0.4, m) * rng.integers(0, 2, m)])
        pose = start + step * rng.uniform(0, 2)
        moved = np.hypot(*(look_ahead_points(f, pose) - look_ahead_points(f, start)).T).max()
        if f._unmoved(pose):
            kept += 1
            assert moved <= 0.5 * VERLET_SKIN - 1e-7
        else:
            refused += 1
            assert f._verlet_pose is None   # the exact test decides until the next search
    assert kept >= 50 and refused >= 50


def test_the_motion_bound_changes_no_command():
    """The same run with the bound switched off (every step through the exact test) gives bitwise the same
    commands: robots crossing in pairs, so the list fills and empties, and the QP acts."""
    from testbed.shapes import swap_layout

    fast, exact = make(), make()
    exact._unmoved = lambda pose: False
    kept = []
    fast._unmoved = lambda pose, unmoved=fast._unmoved: kept.append(unmoved(pose)) or kept[-1]
    slots, pose = swap_layout(12, spacing=3.0)
    acted = 0
    for step in range(300):
        v = np.clip(2.0 * np.hypot(*(slots - pose[:, :2]).T), 0, V_MAX)
        heading = np.arctan2(*(slots - pose[:, :2]).T[::-1])
        omega = np.clip(4.0 * np.angle(np.exp(1j * (heading - pose[:, 2]))), -W_MAX, W_MAX)
        a, b = fast.filter(pose, None, v, omega), exact.filter(pose, None, v, omega)
        acted += a.active
        assert np.array_equal(a.v, b.v) and np.array_equal(a.omega, b.omega)
        assert (a.active, a.infeasible, a.correction) == (b.active, b.infeasible, b.correction)
        pose = unicycle_step(pose, a.v, a.omega, DT)
    assert sum(kept) >= 50 and acted >= 15


@pytest.mark.parametrize("solver", ["daqp", "osqp", "clarabel"])
def test_after_one_step_every_barrier_still_holds(solver):
    """From any configuration with h ≥ 0, one exactly integrated step under the filtered commands keeps
    h ≥ 0 (look-ahead points D − 2ε apart), hence centres 2r + margin apart and margin off obstacles."""
    f = make(obstacles=OBSTACLES, boundary=BOUNDARY, solver=solver)
    rng = np.random.default_rng(7)
    acted = 0
    for trial in range(40):
        m = int(rng.integers(2, 25))
        pose = safe_configuration(f, rng, m)
        v, omega = random_commands(rng, m)
        result = f.filter(pose, np.zeros((m, 2)), v, omega)
        acted += result.active
        assert not result.infeasible     # standing still meets every row when every h ≥ 0
        assert np.all(np.abs(result.v) <= V_MAX + 1e-9) and np.all(np.abs(result.omega) <= W_MAX + 1e-9)
        after = unicycle_step(pose, result.v, result.omega, DT)
        p = look_ahead_points(f, after)
        i, j = np.triu_indices(m, 1)
        assert np.hypot(*(p[i] - p[j]).T).min() >= f.pair_distance - 2 * f.arc_error - 1e-7
        centres = np.hypot(*(after[i, :2] - after[j, :2]).T)
        assert centres.min() >= 2 * R + f.margin - 1e-7
        to_obstacle = np.hypot(*(after[:, None, :2] - OBSTACLES[None, :, :2]).transpose(2, 0, 1)) - OBSTACLES[:, 2]
        assert to_obstacle.min() >= R + f.margin - 1e-7
        assert np.all(after[:, :2] >= np.array(BOUNDARY[:2]) + R + f.margin - 1e-7)
        assert np.all(after[:, :2] <= np.array(BOUNDARY[2:]) - R - f.margin + 1e-7)
    assert acted >= 10, "the random configurations hardly ever needed the filter: they test nothing"


def test_the_three_solvers_find_the_same_minimally_invasive_command():
    rng = np.random.default_rng(3)
    filters = {s: make(obstacles=OBSTACLES, solver=s) for s in ("daqp", "osqp", "clarabel")}
    compared = 0
    for trial in range(20):
        pose = safe_configuration(filters["daqp"], rng, 12, box=2.0)
        v, omega = random_commands(rng, 12)
        results = {s: f.filter(pose, None, v, omega) for s, f in filters.items()}
        if not results["daqp"].active:
            continue
        compared += 1
        for s in ("osqp", "clarabel"):
            np.testing.assert_allclose(results[s].v, results["daqp"].v, atol=2e-4)
            np.testing.assert_allclose(results[s].omega, results["daqp"].omega, atol=2e-4 / filters["daqp"].look_ahead)
            assert results[s].correction == pytest.approx(results["daqp"].correction, abs=2e-4)
    assert compared >= 5


def test_all_slack_returns_the_nominal_arrays_themselves():
    """Inactive ⇒ bitwise the nominal: the very input arrays, with neighbours in range but moving apart."""
    f = make(obstacles=OBSTACLES, boundary=BOUNDARY)
    rng = np.random.default_rng(11)
    for trial in range(20):
        m = 8
        pose = safe_configuration(f, rng, m)
        pose[:, 2] = np.arctan2(pose[:, 1], pose[:, 0])   # facing out from the middle
        v = np.full(m, 1e-3)     # creeping: every row slack
        omega = rng.uniform(-1e-3, 1e-3, m)
        result = f.filter(pose, None, v, omega)
        assert not result.active and not result.infeasible and result.correction == 0.0
        assert result.v is v and result.omega is omega


def test_components_far_apart_are_filtered_independently():
    """The QP is separable over groups of robots in each other's range: adding a far group changes
    nothing for the first (and robots in no group with a violated row keep their commands bitwise)."""
    f = make()
    head_on = np.array([[0.0, 0.05, 0.0], [0.6, 0.0, np.pi]])
    v = np.full(2, V_MAX)
    omega = np.zeros(2)
    alone = f.filter(head_on, None, v, omega)
    assert alone.active
    far = np.array([[20.0, 0.0, 0.0], [25.0, 0.0, 0.0]])
    both = make().filter(np.vstack([head_on, far]), None, np.full(4, V_MAX), np.array([0.0, 0.0, 0.3, -0.3]))
    np.testing.assert_allclose(both.v[:2], alone.v, atol=1e-6)
    np.testing.assert_allclose(both.omega[:2], alone.omega, atol=1e-6 / f.look_ahead)
    assert both.v[2:].tolist() == [V_MAX, V_MAX] and both.omega[2:].tolist() == [0.3, -0.3]


def test_an_overlapping_pair_is_pushed_apart_not_braked():
    """Two robots already overlapping deep inside D cannot open the gap at γ·|h| within the limits: the
    filter separates them as fast as the limits allow (the row is soft) instead of braking, says not
    infeasible, and a far robot keeps its command."""
    f = make(gamma=30.0)
    pose = np.array([[0.0, 0.0, 0.0], [0.2, 0.0, np.pi / 2], [10.0, 0.0, 0.0]])
    v, omega = np.array([0.3, 0.2, 0.4]), np.array([0.5, -0.5, 0.1])
    result = f.filter(pose, None, v, omega)
    assert result.active and not result.infeasible
    assert result.v[2] == 0.4 and result.omega[2] == 0.1
    before, after = look_ahead_points(f, pose), look_ahead_points(f, unicycle_step(pose, result.v, result.omega, DT))
    assert np.hypot(*(after[0] - after[1])) > np.hypot(*(before[0] - before[1]))
    assert result.correction > 0


def test_a_pair_side_by_side_closer_than_the_barrier_distance_is_guarded():
    """No pair is exempt: side by side at 0.4 m < D, turning towards each other, the filter acts."""
    pose = np.array([[0.0, 0.0, 0.0], [0.0, 0.4, 0.0]])
    v, omega = np.full(2, 0.3), np.array([0.2, -0.2])
    result = make().filter(pose, None, v, omega)
    assert result.active and not result.infeasible


def test_clearance_functions_give_distance_to_the_surface_and_its_outward_normal():
    points = np.array([[1.0, 0.0], [0.0, -2.0]])
    distance, normal = disc_clearance(np.array([[0.0, 0.0, 0.5]]))(points)
    np.testing.assert_allclose(distance[:, 0], [0.5, 1.5])
    np.testing.assert_allclose(normal[:, 0], [[1, 0], [0, -1]])
    distance, normal = arena_clearance((-1, -3, 2, 1))(points)
    np.testing.assert_allclose(distance, [[2, 3, 1, 1], [1, 1, 2, 3]])
    # the normal is the gradient of the distance, by finite differences
    eps = 1e-6
    for clearance in (disc_clearance(np.array([[0.3, 0.1, 0.5]])), arena_clearance((-1, -3, 2, 1))):
        d0, n0 = clearance(points)
        for axis in range(2):
            step = np.zeros(2)
            step[axis] = eps
            np.testing.assert_allclose((clearance(points + step)[0] - d0) / eps, n0[..., axis], atol=1e-5)


@pytest.mark.parametrize("kw, word", [({"sensing_radius": 0.3}, "sensing_radius"), ({"gamma": 0.0}, "gamma"),
                                      ({"margin": -0.1}, "margin"), ({"solver": "cvxopt"}, "solver"),
                                      ({"boundary": (1, 0, 0, 1)}, "boundary"), ({"max_speed": np.inf}, "max_speed")])
def test_bad_parameters_name_themselves(kw, word):
    with pytest.raises(ValueError, match=f"^{word} "):
        make(**kw)


def test_disc_clearance_at_a_centre_and_at_unit_distance():
    """At a disc's centre any unit vector is a gradient: (1, 0) is given; one metre from a centre
    the normal is the true direction (the centre case must not catch other distances)."""
    distance, normal = disc_clearance(np.array([[1.0, 2.0, 0.4]]))(np.array([[1.0, 2.0], [1.0, 3.0], [1.6, 1.2]]))
    np.testing.assert_allclose(distance[:, 0], [-0.4, 0.6, 1.0 - 0.4])
    np.testing.assert_array_equal(normal[0, 0], [1.0, 0.0])
    np.testing.assert_allclose(normal[1, 0], [0.0, 1.0])
    np.testing.assert_allclose(normal[2, 0], [0.6, -0.8])


def _robot_before_a_disc(look_ahead, gap=0.02, bearing=0.5):
    """One robot (heading 0.2 rad) whose look-ahead point is ``gap`` m inside the barrier's reach
    of a 0.3 m disc ``bearing`` rad off its heading: a disc (K, 3), the pose (1, 3), its filter."""
    f = make(look_ahead=look_ahead)
    pose = np.array([[0.0, 0.0, 0.2]])
    p = look_ahead_points(f, pose)[0]
    centre = p + (0.3 + f.obstacle_distance + gap) * np.array([np.cos(0.2 + bearing), np.sin(0.2 + bearing)])
    return np.array([[*centre, 0.3]]), pose


@pytest.mark.parametrize("solver", ["daqp", "osqp", "clarabel"])
def test_one_binding_barrier_is_met_by_the_nearest_look_ahead_velocity(solver):
    """One robot driving at a disc, one barrier active: the QP's metric is ‖ṗ − ṗ_nominal‖ of the
    look-ahead point (Δv² + l² Δω²), so the filtered ṗ is the Euclidean projection of the nominal
    one onto the half-plane n·ṗ ≥ −γ h: the change is along n, and the barrier holds with equality."""
    disc, pose = _robot_before_a_disc(0.1)
    f = make(obstacles=disc, solver=solver, look_ahead=0.1)
    v, omega = np.array([0.4]), np.array([-0.3])
    result = f.filter(pose, None, v, omega)
    assert result.active and not result.infeasible

    def p_dot(v, omega, phi=0.2, l=f.look_ahead):
        return np.array([v * np.cos(phi) - l * omega * np.sin(phi), v * np.sin(phi) + l * omega * np.cos(phi)])

    p = look_ahead_points(f, pose)[0]
    away = p - disc[0, :2]
    n = away / np.linalg.norm(away)
    h = np.linalg.norm(away) - 0.3 - f.obstacle_distance
    nominal, filtered = p_dot(v[0], omega[0]), p_dot(result.v[0], result.omega[0])
    change = filtered - nominal
    assert n @ nominal < -f.gamma * h - 0.05                           # the nominal breaks the barrier
    # the filtered meets it exactly (the rows are tightened by _TIGHTEN against solver tolerance)
    assert n @ filtered == pytest.approx(-f.gamma * h + _TIGHTEN, abs=2e-6)
    assert abs(change[0] * n[1] - change[1] * n[0]) < 2e-6             # ... by a change along n
    assert result.correction == pytest.approx(np.linalg.norm(change), abs=2e-6)


@pytest.mark.parametrize("solver", ["daqp", "osqp", "clarabel"])
def test_the_filter_prints_nothing(solver, capfd):
    disc, pose = _robot_before_a_disc(0.05)
    f = make(obstacles=disc, solver=solver)
    assert f.filter(pose, None, np.array([0.4]), np.array([-0.3])).active
    out, err = capfd.readouterr()
    assert out == "" and err == ""


# -- a bad start, boxes and walls, failed robots, the deadlock rule (issue 28) ---------------------

def _run_filter(f, pose, nominal, seconds, failed=None):
    """Step the kinematic plant under the filter for ``seconds``; ``nominal(pose) -> (v, ω)``; robots in
    ``failed`` do not move (the loop's actuation). The poses (T + 1, m, 3) and the results."""
    poses, results = [pose], []
    for _ in range(int(round(seconds / DT))):
        v, omega = nominal(pose)
        result = f.filter(pose, None, v, omega)
        v, omega = np.array(result.v, dtype=float), np.array(result.omega, dtype=float)
        if failed is not None:
            v[failed] = omega[failed] = 0.0
        pose = unicycle_step(pose, v, omega, DT)
        poses.append(pose)
        results.append(result)
    return np.array(poses), results


def _pair_h(f, poses):
    p = poses[:, :, :2] + f.look_ahead * np.stack([np.cos(poses[:, :, 2]), np.sin(poses[:, :, 2])], axis=-1)
    return np.hypot(*(p[:, 0] - p[:, 1]).T) - f.pair_distance


def test_two_robots_started_inside_the_barrier_distance_separate_at_the_rate_the_barrier_asks():
    """Head-on, look-ahead points 0.05 m inside D, nominal commands zero: each step the gap opens at
    ḣ ≥ −γ h (to the recovery slack's ~1e-4), no step is infeasible, nobody brakes while h < 0, and after
    3 s the barrier holds again."""
    f = make()
    start = f.pair_distance - 0.05 + 2 * f.look_ahead   # centres: look-ahead points between them
    pose = np.array([[0.0, 0.0, 0.0], [start, 0.0, np.pi]])
    still = lambda pose: (np.zeros(2), np.zeros(2))   # noqa: E731
    poses, results = _run_filter(f, pose, still, 3.0)
    h = _pair_h(f, poses)
    assert h[0] == pytest.approx(-0.05, abs=1e-12)
    assert not any(r.infeasible for r in results)
    recovering = h[:-1] < 0
    # head-on the robots back straight apart: h moves linearly over a step, by dt ḣ
    assert np.all((h[1:] - h[:-1])[recovering] >= -f.gamma * h[:-1][recovering] * DT * (1 - 1e-3))
    assert all(abs(r.v[0]) > 0 and abs(r.v[1]) > 0 for r, rec in zip(results, recovering) if rec)   # no park
    assert h[-1] >= 0


def test_two_robots_started_side_by_side_inside_the_barrier_distance_separate_without_an_infeasible_step():
    """Side by side, both heading +x, look-ahead points 0.05 m inside D: the asked rate γ|h| = 0.2 m/s is
    exactly the fastest the two look-ahead points can move apart sideways (2 l ω_max), so the soft row
    takes what the limits give: the gap opens every step, no step is infeasible, the barrier holds within 3 s."""
    f = make()
    pose = np.array([[0.0, 0.0, 0.0], [0.0, f.pair_distance - 0.05, 0.0]])
    still = lambda pose: (np.zeros(2), np.zeros(2))   # noqa: E731
    poses, results = _run_filter(f, pose, still, 3.0)
    h = _pair_h(f, poses)
    assert not any(r.infeasible for r in results)
    assert np.all(np.diff(h)[h[:-1] < 0] > 0)
    assert h[-1] >= 0
    centres = np.hypot(*(poses[:, 0, :2] - poses[:, 1, :2]).T)
    assert centres.min() >= 2 * R   # never closer than two radii on the way


def _box_clearance_of_centres(poses, box):
    from controllers.geometry import box_distance

    return box_distance(poses[:, 0, :2], np.asarray(box, dtype=float)[None]).distance[:, 0]


@pytest.mark.parametrize("where, box, heading", [
    ("wall", (1.5, 0.0, 0.1, 4.0, 0.0), 0.0),                      # a wall across the way, face on
    ("corner", (1.5, 1.5, 1.0, 1.0, 0.0), np.pi / 4),              # straight at a box's corner (1, 1)
    ("turned corner", (1.6, 0.0, 0.8, 0.8, np.pi / 4), 0.0),       # a box turned 45°: its corner first
])
def test_a_robot_driven_at_a_wall_or_a_box_corner_stops_short_of_it(where, box, heading):
    """Full speed straight at a box obstacle, no deadlock rule: the centre stays r + margin off the box (the
    barrier on the signed distance to the oriented box) every step after driving up to it; face on it comes
    to rest there, at a corner it may slide round (the normal there turns); without the box the same run
    goes through it."""
    pose = np.array([[0.0, 0.0, heading]])
    ahead = lambda pose: (np.full(1, V_MAX), np.zeros(1))   # noqa: E731
    poses, results = _run_filter(make(boxes=[box], deadlock_s=None), pose, ahead, 6.0)
    clearance = _box_clearance_of_centres(poses, box)
    assert clearance.min() >= R + make().margin - 1e-9
    f = make()
    assert clearance.min() < f.obstacle_distance + f.look_ahead + 0.02   # it went up to the box (its look-ahead point)
    if where == "wall":
        assert abs(results[-1].v[0]) < 1e-3                   # and stopped there
    free, _ = _run_filter(make(deadlock_s=None), pose, ahead, 6.0)
    assert _box_clearance_of_centres(free, box).min() < 0


def test_a_robot_at_a_wall_under_the_deadlock_rule_slides_along_it_without_touching():
    f = make(boxes=[(1.5, 0.0, 0.1, 4.0, 0.0)])
    ahead = lambda pose: (np.full(1, V_MAX), np.zeros(1))   # noqa: E731
    poses, results = _run_filter(f, np.array([[0.0, 0.0, 0.0]]), ahead, 8.0)
    assert _box_clearance_of_centres(poses, (1.5, 0.0, 0.1, 4.0, 0.0)).min() >= R + f.margin - 1e-9
    assert poses[-1, 0, 1] < -0.5   # it turned right (−y) and moved along the wall


@pytest.mark.parametrize("told", [True, False])
def test_a_robot_driven_at_a_failed_robot_stops_short_only_if_the_filter_knows_it_failed(told):
    """Robot 1 has failed one metre ahead of robot 0; its tracker still asks it to drive on (away), but its
    wheels are held. Told (``set_failed``), the filter keeps robot 0 two radii plus the margin off it;
    not told, it trusts robot 1 to move away and robot 0 runs into it."""
    f = make(deadlock_s=None)
    if told:
        f.set_failed(np.array([False, True]))
    pose = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    ahead = lambda pose: (np.full(2, V_MAX), np.zeros(2))   # noqa: E731
    poses, results = _run_filter(f, pose, ahead, 6.0, failed=np.array([False, True]))
    centres = np.hypot(*(poses[:, 0, :2] - poses[:, 1, :2]).T)
    if told:
        assert centres.min() >= 2 * R + f.margin - 1e-9
        assert abs(results[-1].v[0]) < 1e-3
        assert all(r.v[1] == V_MAX for r in results)   # the failed robot's own command is left alone
    else:
        assert centres.min() < 2 * R


def test_a_failed_robot_is_a_fixed_point_of_its_pairs_and_leaves_the_qp():
    """Pair rows with a failed end become rows of the other robot alone; between two failed robots, and
    between a failed robot and an obstacle, there is no row at all."""
    f = make(obstacles=np.array([[0.0, 1.0, 0.2]]))
    pose = np.array([[0.0, 0.0, 0.0], [0.3, 0.0, 0.0], [0.3, 0.3, 0.0], [0.0, 0.6, 0.0]])
    f.set_failed(np.array([False, True, True, True]))
    ri, rj, ci, cj, rhs, keys = f._rows(pose)
    assert set(ri.tolist()) == {0} and np.all(rj == -1) and np.all(cj == 0)
    f.set_failed(np.zeros(4, bool))
    ri, rj, *_ = f._rows(pose)
    assert {(int(a), int(b)) for a, b in zip(ri, rj) if b >= 0} >= {(1, 2), (0, 1)} and 3 in ri


def _through_a_disc(f, goal=(3.0, 0.0), disc=(1.5, 0.0, 0.3), seconds=20.0):
    """A robot steering straight at a goal behind a disc (v = v_max cos e, ω = 2 e, e the bearing error),
    all on the x axis: the disc's row takes exactly the nominal's whole progress and leaves ω at 0."""
    goal = np.asarray(goal)

    def nominal(pose):
        to = goal - pose[:, :2]
        bearing = np.arctan2(to[:, 1], to[:, 0]) - pose[:, 2]
        e = np.arctan2(np.sin(bearing), np.cos(bearing))
        near = np.hypot(*to.T) < 0.02
        return np.where(near, 0.0, V_MAX * np.cos(e)), np.where(near, 0.0, np.clip(2 * e, -W_MAX, W_MAX))

    poses, results = _run_filter(f, np.array([[0.0, 0.0, 0.0]]), nominal, seconds)
    return poses, np.hypot(*(poses[:, 0, :2] - np.asarray(disc[:2])).T) - disc[2]


@pytest.mark.slow
def test_the_deadlock_rule_takes_a_robot_held_at_an_obstacle_round_it():
    """Without the rule the robot stands before the disc for good; with it (held 1 s, then turned right
    for 1 s) it goes round the disc on its right and reaches the goal, never closer than r + margin."""
    disc = np.array([[1.5, 0.0, 0.3]])
    stuck, _ = _through_a_disc(make(obstacles=disc, deadlock_s=None))
    assert stuck[-1, 0, 0] < 1.5 - 0.3 and np.hypot(*(stuck[-1, 0, :2] - stuck[-31, 0, :2])) < 1e-3
    f = make(obstacles=disc)
    passed, clearance = _through_a_disc(f)
    assert np.hypot(*(passed[-1, 0, :2] - (3.0, 0.0))) < 0.05
    assert clearance.min() >= R + f.margin - 1e-9
    assert passed[:, 0, 1].min() < -0.3 and passed[:, 0, 1].max() < 0.05   # round its right-hand side (−y)


# -- every row of the QP has a key of its own -------------------------------------------------------
# The barrier filter's row keys (controllers.barrier): the warm start looks each row's multiplier of
# the last step up by its key, so no two rows of a step may share one. Checked where every kind of
# row is present at once: robot pairs, and robots against obstacles from all three sources (discs,
# the arena's four walls, an extra clearance function), with more robots than obstacle columns.


def test_every_barrier_row_has_a_key_of_its_own():
    m = 12
    rng = np.random.default_rng(4)
    pose = np.column_stack([rng.uniform(-3.0, 3.0, (m, 2)), rng.uniform(-np.pi, np.pi, m)])
    f = BarrierFilter(robot_radius=0.15, max_speed=0.5, max_turn_rate=2.0, control_dt=1 / 30,
                      sensing_radius=100.0,   # every pair and every robot–obstacle row is in range
                      obstacles=[[8.0, 0.0, 0.5], [-8.0, 1.0, 0.3]], boundary=[-10.0, -10.0, 10.0, 10.0],
                      clearances=[disc_clearance([[0.0, 8.0, 0.4], [0.0, -8.0, 0.4], [5.0, 5.0, 0.2]])])
    robot_i, robot_j, _, _, _, keys = f._rows(pose)
    columns = 2 + 4 + 3
    pairs = robot_j >= 0
    assert pairs.sum() == m * (m - 1) // 2 and (~pairs).sum() == m * columns   # all rows present
    assert len(np.unique(keys)) == len(keys)
    # and a robot's rows against obstacles are one per obstacle column
    assert np.bincount(robot_i[~pairs], minlength=m).tolist() == [columns] * m
