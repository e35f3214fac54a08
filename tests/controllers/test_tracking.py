"""The tracking layer: Algorithm III.1 (Theorem III.1), the ε-smoothed heading, and §IV.A avoidance."""

import numpy as np
import pytest

import controllers as C
from controllers.tracking import clearance, obstacle_avoidance
from testbed.loop import Simulation
from testbed.worlds import KinematicWorld, unicycle_step


def track_moving_point(tracker, *, speed, seconds, dt, start_pose):
    """Kinematic unicycle tracking a point moving along +x at constant speed; returns (t, commands)."""
    pose = np.array([start_pose], dtype=float)
    velocity = np.zeros((1, 2))
    t_log, commands = [], []
    for n in range(int(round(seconds / dt))):
        t = n * dt
        ref = np.array([[speed * t, 0.0]])
        cmd = tracker.command(pose, velocity, ref, np.array([[speed, 0.0]]))
        t_log.append(t)
        commands.append(cmd)
        velocity = cmd.v[:, None] * np.column_stack([np.cos(pose[:, 2]), np.sin(pose[:, 2])])
        pose = unicycle_step(pose, cmd.v, cmd.omega, dt)
    return np.array(t_log), commands


@pytest.mark.slow
def test_theorem_iii1_steady_state_error_falls_as_gamma_rises():
    speed = 0.3
    steady = []
    for gamma in (1.0, 2.0, 4.0, 8.0):
        tracker = C.Tracker(gamma=gamma, k=3.0, epsilon=0.05)
        _, commands = track_moving_point(tracker, speed=speed, seconds=20.0, dt=1 / 240, start_pose=[-1.0, 0.3, 0.5])
        rho = np.array([c.rho[0] for c in commands])
        steady.append(rho[-240:].mean())
        # on a straight line at steady state v = γρ equals the reference speed
        assert rho[-240:].max() - rho[-240:].min() <= 1e-3 * speed
        assert steady[-1] == pytest.approx(speed / gamma, rel=0.02)
    assert all(a > b for a, b in zip(steady, steady[1:]))


def test_theorem_iii1_heading_error_decays_like_exp_minus_kt():
    k = 3.0
    tracker = C.Tracker(gamma=1.0, k=k, epsilon=0.05)
    t, commands = track_moving_point(tracker, speed=0.2, seconds=1.5, dt=1 / 1000, start_pose=[-3.0, 0.0, 1.2])
    dphi = np.abs([c.delta_phi[0] for c in commands])
    assert dphi[0] == pytest.approx(1.2, abs=0.05)
    slope = np.polyfit(t, np.log(dphi), 1)[0]
    assert slope == pytest.approx(-k, rel=0.03)
    assert np.allclose(dphi, dphi[0] * np.exp(-k * t), rtol=0.05, atol=1e-4)


def test_commands_are_finite_with_the_robot_exactly_on_its_reference():
    tracker = C.Tracker(gamma=2.0, k=3.0, epsilon=0.05)
    pose = np.array([[1.0, 2.0, 0.3], [1.0, 2.0, -2.0], [0.0, 0.0, np.pi]])
    for ref_velocity in (np.zeros((3, 2)), np.array([[0.2, 0.1], [-0.3, 0.0], [0.0, 0.4]])):
        cmd = tracker.command(pose, np.zeros((3, 2)), pose[:, :2], ref_velocity)
        assert np.all(np.isfinite(cmd.v)) and np.all(np.isfinite(cmd.omega))
        assert np.all(cmd.v == 0.0) and np.all(cmd.rho == 0.0)
    # with a still reference the robot keeps its heading: nothing to turn towards
    cmd = tracker.command(pose, np.zeros((3, 2)), pose[:, :2], np.zeros((3, 2)))
    assert np.allclose(cmd.omega, 0.0)


def test_at_rho_zero_the_smoothed_heading_is_the_reference_heading():
    tracker = C.Tracker(gamma=2.0, k=3.0, epsilon=0.05)
    pose = np.array([[0.0, 0.0, 0.0]])
    cmd = tracker.command(pose, np.zeros((1, 2)), pose[:, :2], np.array([[0.0, 0.3]]))
    assert cmd.heading_ref[0] == pytest.approx(np.pi / 2)
    assert cmd.omega[0] == pytest.approx(3.0 * np.pi / 2)


def test_commands_are_continuous_across_rho_equal_epsilon():
    eps = 0.05
    tracker = C.Tracker(gamma=2.0, k=3.0, epsilon=eps)
    rng = np.random.default_rng(0)
    for _ in range(200):
        direction = rng.uniform(-np.pi, np.pi)
        heading = rng.uniform(-np.pi, np.pi)
        u = np.array([np.cos(direction), np.sin(direction)])
        pose = np.array([[0.0, 0.0, heading]] * 2)
        refs = np.array([u * eps * (1 - 1e-9), u * eps * (1 + 1e-9)])
        ref_vel = np.repeat(rng.normal(0, 0.3, size=(1, 2)), 2, axis=0)
        robot_vel = np.repeat(rng.normal(0, 0.3, size=(1, 2)), 2, axis=0)
        cmd = tracker.command(pose, robot_vel, refs, ref_vel)
        assert abs(cmd.v[0] - cmd.v[1]) <= 1e-6
        assert abs(cmd.omega[0] - cmd.omega[1]) <= 1e-6


def test_smoothed_heading_follows_the_papers_blend_formula():
    eps = 0.1
    tracker = C.Tracker(gamma=1.0, k=1.0, epsilon=eps)
    for rho in (0.0, 0.02, 0.05, 0.08, 0.1):
        phi_d, theta_r = 0.4, 1.1
        ref = rho * np.array([[np.cos(phi_d), np.sin(phi_d)]])
        cmd = tracker.command(np.zeros((1, 3)), np.zeros((1, 2)), ref, 0.3 * np.array([[np.cos(theta_r), np.sin(theta_r)]]))
        paper = (phi_d * (-2 * rho**3 + 3 * eps * rho**2) + theta_r * (-2 * (eps - rho) ** 3 + 3 * eps * (eps - rho) ** 2)) / eps**3
        assert cmd.heading_ref[0] == pytest.approx(paper, abs=1e-12)


def test_saturation_keeps_the_commanded_curvature():
    rng = np.random.default_rng(1)
    v, omega = rng.normal(0, 2, 500), rng.normal(0, 5, 500)
    vs, ws = C.saturate(v, omega, 0.5, 2.0)
    assert np.all(np.abs(vs) <= 0.5 + 1e-12) and np.all(np.abs(ws) <= 2.0 + 1e-12)
    assert np.allclose(vs * omega, ws * v)          # same ω/v
    inside = (np.abs(v) <= 0.5) & (np.abs(omega) <= 2.0)
    assert np.all(vs[inside] == v[inside])


def test_angles_wrap_to_half_open_interval():
    a = C.wrap_angle(np.array([-np.pi, np.pi, 3 * np.pi, -3 * np.pi, 0.5, 7.0]))
    assert np.all(a > -np.pi) and np.all(a <= np.pi)
    assert a[0] == pytest.approx(np.pi) and a[4] == pytest.approx(0.5)


def test_obstacle_term_is_eq1_and_only_inside_d_oa():
    tracker = C.Tracker(obstacle_distance=0.6, obstacles=[[1.0, 0.0]], obstacle_radius=0.2, robot_radius=0.15)
    # robot at the origin facing +y; obstacle rim-to-surface distance d = 1 − 0.35 = 0.65 > d_OA: inactive
    assert tracker.avoidance(np.array([[0.0, 0.0, np.pi / 2]]))[0] == 0.0
    # 0.1 m closer: d = 0.55, φ_OA = π + atan2(0, 0.9) = π, term = (1/d²)·wrap(π − π/2)
    got = tracker.avoidance(np.array([[0.1, 0.0, np.pi / 2]]))[0]
    assert got == pytest.approx(1 / 0.55**2 * (np.pi / 2))
    # point robot and point obstacle reduce to the paper's d = ‖x − x_ob‖
    point = C.Tracker(obstacle_distance=0.6, obstacles=[[1.0, 0.0]])
    assert point.avoidance(np.array([[0.5, 0.0, 0.0]]))[0] == pytest.approx(1 / 0.25 * np.pi)
    # several obstacles add up
    two = C.Tracker(obstacle_distance=0.6, obstacles=[[1.0, 0.0], [1.0, 0.0]])
    assert two.avoidance(np.array([[0.5, 0.0, 0.0]]))[0] == pytest.approx(2 / 0.25 * np.pi)


def paper_fig2(**tracker):
    """Example IV.1's triangle; the leader's path runs straight through a round obstacle (Fig. 2)."""
    formation = C.paper_triangle()
    obstacle, radius = np.array([1.5, 0.0]), 0.2
    coord = C.Coordinator(formation, C.straight([-2.0, 0.0], [6.0, 0.0]), c0=0.2)
    start = np.column_stack([coord.positions(), np.zeros(3)])
    tracker = C.Tracker(gamma=2.0, k=3.0, epsilon=0.05, max_speed=0.5, max_turn_rate=2.0, obstacle_distance=0.6,
                        obstacles=[obstacle], obstacle_radius=radius, robot_radius=0.15, **tracker)
    sim = Simulation(KinematicWorld(start, 1 / 48), coord, tracker, np.random.default_rng(0))
    steps = [sim.step() for _ in range(int(60 * 48))]
    return formation, obstacle, tracker, steps


@pytest.mark.slow
def test_fig2_robots_split_around_the_obstacle_and_the_formation_recovers():
    formation, obstacle, tracker, steps = paper_fig2()
    t = np.array([s.t for s in steps])
    pose = np.array([s.truth.pose for s in steps])
    leader = np.array([s.reference.leader for s in steps])
    clearance = np.array([tracker.clearance(p)[:, 0] for p in pose])
    assert clearance.min() > 0.0
    # the leader passes through the obstacle while the robots go round it, not all on the same side
    assert np.min(np.linalg.norm(leader - obstacle, axis=1)) < 1e-2
    side = [np.sign(pose[np.argmin(np.abs(pose[:, i, 0] - obstacle[0])), i, 1]) for i in range(3)]
    assert len(set(side)) == 2
    # F of the actual robots about the leader (F(x̃_d) itself never sees the obstacle): back to its
    # level before the obstacle (within 5 %) within 20 s of the leader passing the obstacle's centre
    F = np.array([formation.value(s.truth.position - s.reference.leader) for s in steps])
    far = clearance.min(axis=1) > tracker.obstacle_distance
    before = (leader[:, 0] < obstacle[0]) & far & (t > 5.0)
    pre_level = F[before].max()
    passed = t[np.argmax(leader[:, 0] >= obstacle[0])]
    recovered = t[(t > passed) & (F <= 1.05 * pre_level)]
    assert len(recovered) and recovered[0] - passed <= 20.0
    assert F[t > recovered[0] + 5].max() <= 1.5 * pre_level      # and it stays recovered


@pytest.mark.slow
def test_without_the_brake_the_paper_tracker_backs_into_a_close_obstacle():
    """Why the brake exists: with d_OA small, eq. (1) turns the robot away and v = γρ cos Δφ < 0 reverses it in."""
    formation = C.paper_triangle()
    coord = C.Coordinator(formation, C.straight([-2.0, 0.0], [6.0, 0.0]), c0=0.2)
    start = np.column_stack([coord.positions(), np.zeros(3)])
    results = {}
    for brake in (False, True):
        tracker = C.Tracker(gamma=2.0, k=3.0, epsilon=0.05, max_speed=0.5, max_turn_rate=2.0, obstacle_distance=0.3,
                            obstacles=[[1.5, 0.0]], obstacle_radius=0.2, robot_radius=0.15, obstacle_brake=brake)
        coord = C.Coordinator(formation, C.straight([-2.0, 0.0], [6.0, 0.0]), c0=0.2)
        sim = Simulation(KinematicWorld(start, 1 / 48), coord, tracker, np.random.default_rng(0))
        results[brake] = min(tracker.clearance(sim.step().truth.position).min() for _ in range(30 * 48))
    assert results[False] < 0.0 < results[True]


def test_the_trackers_clearance_is_the_rim_to_surface_distance_to_discs_then_boxes():
    """Against shapely's exact distances: discs first, then boxes (a rotated one included), from
    full poses (x, y, heading: the heading must not matter); equal to the module's clearance()."""
    from shapely.geometry import Point, Polygon

    discs = np.array([[2.0, 0.0, 0.5], [-1.0, 3.0, 0.25]])
    boxes = np.array([[0.0, -3.0, 2.0, 1.0, 0.0], [4.0, 4.0, 1.0, 3.0, np.pi / 6]])
    radius = 0.15
    tracker = C.Tracker(obstacles=discs[:, :2], obstacle_radius=discs[:, 2], robot_radius=radius, boxes=boxes,
                        obstacle_distance=1.0)
    poses = np.array([[0.0, 0.0, 0.3], [3.9, 1.0, -2.0], [0.5, -2.9, 1.0], [4.0, 4.0, 0.0]])
    got = tracker.clearance(poses)

    def box_polygon(x, y, lx, ly, yaw):
        corners = np.array([[-lx, -ly], [lx, -ly], [lx, ly], [-lx, ly]]) / 2
        c, s = np.cos(yaw), np.sin(yaw)
        return Polygon(corners @ np.array([[c, s], [-s, c]]) + (x, y))

    for i, (x, y, _) in enumerate(poses):
        for k, (ox, oy, r) in enumerate(discs):
            assert got[i, k] == pytest.approx(np.hypot(ox - x, oy - y) - r - radius, abs=1e-12)
        for b, box in enumerate(boxes):
            polygon = box_polygon(*box)
            inside = polygon.contains(Point(x, y))
            surface = polygon.exterior.distance(Point(x, y))
            assert got[i, len(discs) + b] == pytest.approx((-surface if inside else surface) - radius, abs=1e-9)
    np.testing.assert_array_equal(got, C.clearance(poses[:, :2], discs, radius, boxes))
    assert tracker.clearance(poses[:, :2]).shape == (4, 4)
    only_discs = C.Tracker(obstacles=discs[:, :2], obstacle_radius=discs[:, 2], robot_radius=radius,
                           obstacle_distance=1.0)
    np.testing.assert_array_equal(only_discs.clearance(poses), got[:, :2])


# -- avoidance and clearances per robot -------------------------------------------------------------
# The eq. (1) avoidance term and the clearances (controllers.tracking) are per robot: for a group of
# robots near discs and boxes, each robot's row is what it gets alone, and a pose (x, y, φ) may be
# given wherever a position is read.


DISCS = np.array([[1.0, 0.0], [0.0, 2.0]])


RADII = np.array([0.3, 0.2])


BOXES = np.array([[2.0, 1.5, 1.0, 0.4, 0.3], [-1.0, -1.0, 0.5, 2.0, 0.0]])


POSE = np.array([[0.4, 0.2, 0.1], [1.4, 1.0, 2.0], [-0.4, -0.8, -1.2], [0.1, 1.4, 0.7]])


V = np.array([0.3, 0.2, -0.1, 0.4])


def test_a_group_s_avoidance_is_each_robot_s_own():
    kw = dict(robot_radius=0.15, obstacle_distance=0.8, min_obstacle_distance=0.02, brake=True, boxes=BOXES)
    steer, brake = obstacle_avoidance(POSE, V, DISCS, RADII, **kw)
    assert np.count_nonzero(steer) >= 3 and np.any(brake < 1.0)   # the obstacles act on most robots
    for i in range(len(POSE)):
        alone_steer, alone_brake = obstacle_avoidance(POSE[i:i + 1], V[i:i + 1], DISCS, RADII, **kw)
        assert steer[i] == alone_steer[0] and brake[i] == alone_brake[0]


def test_clearance_reads_the_positions_of_poses():
    obstacles = np.column_stack([DISCS, RADII])
    from_poses = clearance(POSE, obstacles, 0.15, boxes=BOXES)
    assert from_poses.shape == (4, 4)
    np.testing.assert_array_equal(from_poses, clearance(POSE[:, :2], obstacles, 0.15, boxes=BOXES))


def test_tracker_treats_each_robot_alone():
    """Robots inside the ε-ball, obstacles, saturation or a NaN elsewhere in the batch change nothing
    for a robot: the batch command equals the one-robot commands bitwise."""
    rng = np.random.default_rng(4)
    m = 12
    pose = np.column_stack([rng.uniform(-1, 1, (m, 2)), rng.uniform(-np.pi, np.pi, m)])
    ref = pose[:, :2] + rng.normal(0.0, 0.2, (m, 2))
    ref[:4] = pose[:4, :2] + rng.normal(0.0, 0.01, (4, 2))   # inside the ε-ball
    ref[4] = pose[4, :2]                                        # exactly on the reference
    ref[11] = np.nan                                            # a broken measurement
    velocity, ref_velocity = rng.normal(0, 0.2, (m, 2)), rng.normal(0, 0.2, (m, 2))
    for kwargs in ({}, dict(max_speed=0.2, max_turn_rate=1.5),
                   dict(obstacle_distance=0.5, obstacles=[[0.0, 0.0], [0.5, 0.5]], obstacle_radius=0.1)):
        tracker = C.Tracker(gamma=2.0, k=3.0, epsilon=0.05, **kwargs)
        batch = tracker.command(pose, velocity, ref, ref_velocity)
        for i in range(m):
            one = tracker.command(pose[i:i + 1], velocity[i:i + 1], ref[i:i + 1], ref_velocity[i:i + 1])
            for field in ("v", "omega", "rho", "delta_phi", "heading_ref", "avoidance"):
                assert np.array_equal(getattr(one, field)[0], getattr(batch, field)[i], equal_nan=True)


def test_tracker_without_limits_is_the_unsaturated_law():
    tracker = C.Tracker(gamma=2.0, k=3.0, epsilon=0.05)
    pose = np.array([[0.0, 0.0, 0.3], [1.0, 1.0, -2.5]])
    ref = np.array([[1.0, 0.5], [0.0, 3.0]])
    cmd = tracker.command(pose, np.zeros((2, 2)), ref, np.zeros((2, 2)))
    assert np.array_equal(cmd.v, 2.0 * cmd.rho * np.cos(cmd.delta_phi))
    assert np.all(np.abs(cmd.delta_phi) <= np.pi)


def test_saturate_scales_a_short_batch_as_a_long_one():
    """Up to 64 robots the no-scaling test runs on a Python list: a NaN anywhere in it still takes
    the scaling branch (that robot's v and ω both NaN), as numpy's max would."""
    for v, omega in (([np.nan, 0.1, 0.1], [0.5, 0.5, 0.5]), ([0.1, np.nan, 0.1], [0.5, 0.5, 3.0]),
                     ([0.1, 0.2, 0.3], [0.5, np.inf, 0.5]), ([0.1, 0.2, 0.3], [0.5, 0.5, 0.5])):
        v, omega = np.array(v), np.array(omega)
        for limits in ((0.2, 1.0), (np.inf, np.inf)):
            with np.errstate(invalid="ignore"):   # inf / inf, NaN · 0
                short = C.saturate(v, omega, *limits)
                long = C.saturate(np.tile(v, 30), np.tile(omega, 30), *limits)
            for a, b in zip(short, long):
                assert np.array_equal(a, b[:3], equal_nan=True)


def test_a_few_robots_get_the_array_laws_commands_bitwise():
    """Up to 8 robots outside the ε-ball the law runs on Python floats (``Tracker._few``): the
    same operations in the same order, so every field equals the array law's bit for bit, also
    with angles to wrap, a NaN or an infinite reference velocity (those fall back or propagate
    alike); a robot inside the ε-ball hands the whole batch to the array law."""
    rng = np.random.default_rng(7)
    tracker = C.Tracker(gamma=2.0, k=3.0, epsilon=0.05)
    taken = 0
    for _ in range(400):
        m = int(rng.integers(1, 9))
        pose = np.column_stack([rng.uniform(-1, 1, (m, 2)), rng.uniform(-4, 4, m)])   # some turns to wrap
        ref = pose[:, :2] + rng.normal(0.0, 10.0 ** rng.integers(-2, 1), (m, 2))
        velocity, ref_velocity = rng.normal(0, 0.3, (m, 2)), rng.normal(0, 0.3, (m, 2))
        if rng.random() < 0.1:
            ref_velocity[rng.integers(m)] = np.inf
        if rng.random() < 0.1:
            ref[rng.integers(m)] = np.nan
        with np.errstate(all="ignore"):
            few = tracker._few(pose, velocity, ref, ref_velocity)
            law = tracker._law(pose, velocity, ref, ref_velocity)
        if few is None:
            assert not np.all(law[2] > 0.05)   # some ρ inside the ε-ball or NaN
            continue
        taken += 1
        for a, b in zip(few, law):
            assert np.array_equal(a, b, equal_nan=True)
    assert taken > 100   # the few-robot path was what the comparison exercised
