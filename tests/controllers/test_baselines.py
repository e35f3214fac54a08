"""The baseline controllers (Kanayama, proportional + feed-forward, leader–follower) do what their
sources say, on simulator-free unicycles (testbed.worlds.unicycle_step), before any scenario.
They are made by their registered factories (testbed.factories), at the defaults a scenario gets."""

from types import SimpleNamespace

import numpy as np
import pytest

import controllers as C
from controllers.leader_follower import LeaderFollower
from controllers.protocols import CoordinatorLaw, TrackerLaw
from testbed.factories import kanayama_tracker, leader_follower_coordinator, proportional_tracker
from testbed.worlds import unicycle_step

DT = 1.0 / 48.0          # the testbed's default control period, s
V_MAX, W_MAX = 0.5, 2.0  # the testbed's default robot limits (it saturates every tracker's command)
CONTEXT = SimpleNamespace(num_robots=1, control_dt=DT, max_speed=V_MAX, max_turn_rate=W_MAX, robot_radius=0.12,
                          obstacles=(), rng=None)


def straight(t):
    """A point moving along +x at 0.2 m/s (position (1, 2), velocity (1, 2))."""
    return np.array([[0.2 * t, 0.0]]), np.array([[0.2, 0.0]])


def circle(t, radius=1.5, speed=0.2):
    """A point on a circle of radius 1.5 m (curvature of the scenarios' corners) at 0.2 m/s."""
    a = speed / radius * t
    return (np.array([[radius * np.sin(a), radius * (1 - np.cos(a))]]),
            np.array([[speed * np.cos(a), speed * np.sin(a)]]))


def track(tracker, reference, seconds, pose=(-0.3, 0.3, 0.5)):
    """Distance to the moving reference after each control step, the robot starting off it."""
    pose = np.array([pose], dtype=float)
    errors = []
    for k in range(int(round(seconds / DT))):
        position, velocity = reference(k * DT)
        v, omega = tracker.command(pose, None, position, velocity)
        v, omega = C.saturate(v, omega, V_MAX, W_MAX)
        pose = unicycle_step(pose, v, omega, DT)
        errors.append(float(np.hypot(*(pose[0, :2] - reference((k + 1) * DT)[0][0]))))
    return np.array(errors)


@pytest.mark.parametrize("reference", [straight, circle])
def test_kanayama_converges_onto_a_moving_reference(reference):
    # from 0.42 m and 0.5 rad off: the default gains put the linearized lateral poles at −4/s
    # (critically damped at 0.2 m/s), so 20 s leave e^(−80)-small errors; 1 mm is generous
    errors = track(kanayama_tracker(context=CONTEXT), reference, 20.0)
    assert errors[0] > 0.3
    assert errors[-int(5 / DT):].max() < 1e-3


@pytest.mark.parametrize("reference", [straight, circle])
def test_proportional_converges_onto_a_moving_reference(reference):
    tracker = proportional_tracker(context=CONTEXT)
    errors = track(tracker, reference, 20.0)
    # the centre moves with u = ẋ_r + K e once the heading is on u, so e decays as e^(−K t);
    # on the circle the heading lags u by asin(b κ), leaving a residual below the look-ahead b
    bound = 1e-3 if reference is straight else tracker.lookahead
    assert errors[0] > 0.3
    assert errors[-int(5 / DT):].max() < bound


def test_kanayama_on_its_reference_commands_the_reference_velocity_and_turn_rate():
    """e = 0 ⇒ v = v_r cos 0 + 0 = v_r and ω = ω_r + v_r·0 = ω_r, ω_r the reference's heading rate."""
    rng = np.random.default_rng(3)
    m = 6
    tracker = kanayama_tracker(context=CONTEXT)
    speed = rng.uniform(0.05, 0.5, m)
    heading = rng.uniform(-np.pi, np.pi, m)
    turn = rng.uniform(-1.0, 1.0, m)                     # rad/s
    for k in range(2):
        theta = C.wrap_angle(heading + turn * k * DT)
        pose = np.column_stack([rng.normal(size=(m, 2)), theta])
        ref_velocity = speed[:, None] * np.column_stack([np.cos(theta), np.sin(theta)])
        v, omega = tracker.command(pose, None, pose[:, :2], ref_velocity)
    np.testing.assert_allclose(v, speed, rtol=1e-12)
    np.testing.assert_allclose(omega, turn, rtol=1e-9)


def test_kanayama_feed_forward_starts_at_zero_and_ignores_a_reference_that_stands_still():
    tracker = kanayama_tracker(context=CONTEXT)
    pose = np.array([[0.0, 0.0, 0.3]])
    _, omega = tracker.command(pose, None, pose[:, :2], np.array([[0.2, 0.0]]))
    assert omega[0] == pytest.approx(0.2 * tracker.k_theta * np.sin(-0.3))   # no ω_r on the first call: no previous θ_r
    v, omega = tracker.command(pose, None, pose[:, :2], np.zeros((1, 2)))
    assert v[0] == 0.0 and omega[0] == 0.0                       # standing still: v_r = 0, ω_r = 0, e = 0


def test_proportional_on_its_reference_and_heading_commands_the_reference_velocity():
    tracker = proportional_tracker(context=CONTEXT)
    pose = np.array([[1.0, 2.0, 0.7]])
    v, omega = tracker.command(pose, None, pose[:, :2], 0.3 * np.array([[np.cos(0.7), np.sin(0.7)]]))
    assert v[0] == pytest.approx(0.3) and omega[0] == pytest.approx(0.0, abs=1e-12)


def test_baselines_avoid_obstacles_with_the_papers_term():
    """An obstacle straight ahead within d_OA turns both baselines away and slows the approach,
    the same steering and brake as the paper's tracker (one implementation: controllers.avoidance)."""
    context = SimpleNamespace(**{**vars(CONTEXT), "obstacles": ((1.0, 0.05, 0.2),)})
    pose = np.array([[0.5, 0.0, 0.0]])
    reference, velocity = np.array([[0.6, 0.0]]), np.array([[0.2, 0.0]])
    for make in (kanayama_tracker, proportional_tracker):
        free_v, free_omega = make(context=CONTEXT).command(pose, None, reference, velocity)
        v, omega = make(context=context).command(pose, None, reference, velocity)
        assert omega[0] < free_omega[0]   # obstacle to the left: steer right
        assert 0 <= v[0] < free_v[0]
        off_v, off_omega = make(obstacle_distance=0.0, context=context).command(pose, None, reference, velocity)
        assert (off_v[0], off_omega[0]) == (free_v[0], free_omega[0])


@pytest.mark.parametrize("make, name", [(kanayama_tracker, "k_x"), (kanayama_tracker, "k_theta"),
                                        (proportional_tracker, "gain"), (proportional_tracker, "lookahead")])
def test_a_non_positive_gain_is_refused_naming_it(make, name):
    # the registry maps a ValueError that starts with a parameter's name to that field
    with pytest.raises(ValueError, match=f"^{name} must be"):
        make(**{name: 0.0}, context=CONTEXT)


def test_baselines_meet_the_contracts():
    assert isinstance(kanayama_tracker(context=CONTEXT), TrackerLaw)
    assert isinstance(proportional_tracker(context=CONTEXT), TrackerLaw)
    assert isinstance(_leader_follower(C.straight([0, 0], [4, 0]), "path"), CoordinatorLaw)


# -- leader–follower ------------------------------------------------------------------------------

SLOTS = C.formation.polygon_offsets(3, 1.0)   # vertex 0 ahead: the lead robot


def _leader_follower(path, frame, **kw):
    context = SimpleNamespace(formation=C.from_offsets(SLOTS), path=path, frame=frame, offsets=SLOTS)
    return leader_follower_coordinator(context=context, **kw)


def _rotation(theta):
    return np.array([[np.cos(theta), -np.sin(theta)], [np.sin(theta), np.cos(theta)]])


def drive(coordinator, seconds, start):
    """The testbed's step order on unicycles: ρ → reference → Kanayama → saturate → advance → move."""
    tracker = kanayama_tracker(context=CONTEXT)
    pose = np.array(start, dtype=float)
    for _ in range(int(round(seconds / DT))):
        rho = coordinator.tracking_errors(pose[:, :2])
        reference = coordinator.reference(rho)
        v, omega = C.saturate(*tracker.command(pose, None, reference.position, reference.velocity), V_MAX, W_MAX)
        coordinator.advance(rho, DT, reference=reference)
        pose = unicycle_step(pose, v, omega, DT)
    return pose, rho


@pytest.mark.parametrize("frame", ["translating", "path"])
def test_leader_follower_keeps_distance_and_bearing_to_the_leader(frame):
    """At the end of a path with a 90° bend, each follower sits at l_ij and ψ_ij from the lead
    robot (ψ in the formation frame: the path's end heading in the path frame, the start heading
    in the translating frame), and the lead robot on its slot at the path's end."""
    path = C.polyline([[0, 0], [3, 0], [3, 3]], 1.0)
    start = np.column_stack([SLOTS + [0.1, -0.15], np.full(3, 0.2)])   # off the slots, heading off
    coordinator = _leader_follower(path, frame)
    pose, rho = drive(coordinator, path.length / 0.2 + 15.0, start)
    assert coordinator.at_end and rho.max() < 1e-3
    turn = _rotation(np.pi / 2 if frame == "path" else 0.0)
    lead = pose[0, :2]
    np.testing.assert_allclose(lead, path.position(path.length) + turn @ SLOTS[0], atol=1e-3)
    relative = (pose[1:, :2] - lead) @ turn          # follower offsets in the formation frame
    np.testing.assert_allclose(np.hypot(relative[:, 0], relative[:, 1]), coordinator.distance[1:], atol=1e-3)
    np.testing.assert_allclose(np.arctan2(relative[:, 1], relative[:, 0]), coordinator.bearing[1:], atol=2e-3)
    assert coordinator.distance[1] == pytest.approx(1.0)   # the triangle's side


def test_leader_follower_reference_velocity_is_the_rate_of_its_references():
    """With every robot on its slot of the moving formation, X_j(s0) = p0(s0) + R(s0) o_j, the
    references are those slots and ẋ_jd is dX_j/dt (central difference), on a bend in the path
    frame, for a star and a chain; and the lead robot never waits: s0 grows by c0 dt whatever ρ is."""
    path = C.arc([0.0, 1.5], 1.5, -np.pi / 2, np.pi)

    def slots(s0):
        return path.position(s0) + SLOTS @ _rotation(path.heading(s0)).T

    for chain in (False, True):
        coordinator = _leader_follower(path, "path", chain=chain)
        assert coordinator.leader_of.tolist() == ([-1, 0, 1] if chain else [-1, 0, 0])
        for _ in range(50):
            s0 = coordinator.s0
            rho = coordinator.tracking_errors(slots(s0))
            reference = coordinator.reference(rho + 5.0)   # large errors: the paper's leader would crawl
            np.testing.assert_allclose(reference.position, slots(s0), atol=1e-12)
            h = 1e-4
            back = min(s0, 0.2 * h)                        # one-sided at the path's start
            rate = (slots(s0 + 0.2 * h) - slots(s0 - back)) / (h + back / 0.2)
            np.testing.assert_allclose(reference.velocity, rate, atol=1e-5)
            coordinator.advance(rho + 5.0, DT, reference=reference)
            assert coordinator.s0 == pytest.approx(s0 + 0.2 * DT)


def test_leader_follower_refuses_a_bad_leader_and_speed():
    path = C.straight([0, 0], [4, 0])
    with pytest.raises(ValueError, match="^leader must be"):
        _leader_follower(path, "path", leader=3)
    with pytest.raises(ValueError, match="^c0 must be"):
        _leader_follower(path, "path", c0=0.0)
    assert isinstance(_leader_follower(path, "path"), LeaderFollower)


FIVE = np.array([[0.0, 0.0], [-0.5, 0.6], [-1.0, 0.0], [-0.5, -0.6], [-1.5, 0.3]])   # five slots, any shape


def _five(path, frame="path", **kw):
    return LeaderFollower(C.from_offsets(FIVE), path, FIVE, frame=frame, **kw)


@pytest.mark.parametrize("chain", [False, True])
def test_leader_follower_places_each_follower_from_its_leaders_measured_position(chain):
    """Lead robot 2 of 5 on a bend, robots off their slots: the lead robot's reference is
    p0 + R o_L, each follower's x_i (measured) + R (o_j − o_i), with i the lead robot (star) or
    the neighbour towards it (chain), and ρ_j the distance to it."""
    path = C.arc([0.0, 1.5], 1.5, -np.pi / 2, np.pi)
    coordinator = _five(path, leader=2, chain=chain, s0=0.7)
    assert coordinator.leader_of.tolist() == ([1, 2, -1, 2, 3] if chain else [2, 2, -1, 2, 2])
    rng = np.random.default_rng(3)
    point, rotation = path.position(0.7), _rotation(path.heading(0.7))
    measured = point + FIVE @ rotation.T + rng.normal(0.0, 0.2, size=(5, 2))
    rho = coordinator.tracking_errors(measured)
    expected = np.empty((5, 2))
    for j, i in enumerate(coordinator.leader_of):
        expected[j] = point + rotation @ FIVE[j] if i < 0 else measured[i] + rotation @ (FIVE[j] - FIVE[i])
    np.testing.assert_allclose(coordinator.positions(), expected, atol=1e-12)
    np.testing.assert_allclose(rho, np.linalg.norm(measured - expected, axis=1), atol=1e-12)
    assert coordinator.leader_of[2] == -1 and rho[2] == pytest.approx(np.linalg.norm(measured[2] - expected[2]))


@pytest.mark.parametrize("chain", [False, True])
def test_leader_follower_before_any_measurement_places_everyone_on_the_slots(chain):
    """Before tracking_errors has been given positions, followers are placed from their leader's
    reference: every reference is then its slot p0 + R o_j (this needs each leader placed first)."""
    path = C.arc([0.0, 1.5], 1.5, -np.pi / 2, np.pi)
    coordinator = _five(path, leader=2, chain=chain, s0=1.1)
    slots = path.position(1.1) + FIVE @ _rotation(path.heading(1.1)).T
    np.testing.assert_allclose(coordinator.positions(), slots, atol=1e-12)
    assert coordinator.formation_value == pytest.approx(0.0, abs=1e-20)


def test_leader_follower_translating_frame_keeps_the_start_heading():
    path = C.arc([0.0, 1.5], 1.5, -np.pi / 2, np.pi)     # starts heading +x
    coordinator = _five(path, frame="translating", s0=2.0)
    np.testing.assert_allclose(coordinator.positions(), path.position(2.0) + FIVE, atol=1e-12)
    reference = coordinator.reference(np.zeros(5))
    tangent = path.derivative(2.0)
    np.testing.assert_allclose(reference.velocity, np.broadcast_to(0.2 * tangent, (5, 2)), atol=1e-12)


def test_leader_follower_reference_fields():
    path = C.arc([0.0, 1.5], 1.5, -np.pi / 2, np.pi)
    coordinator = _five(path, leader=1, c0=0.3, s0=0.5)
    rho = np.arange(5) / 10.0
    measured = coordinator.positions() + 0.1
    coordinator.tracking_errors(measured)
    reference = coordinator.reference(rho, extra_error=0.4)
    point, rotation = path.position(0.5), _rotation(path.heading(0.5))
    np.testing.assert_array_equal(reference.leader, point)
    np.testing.assert_array_equal(coordinator.leader(), point)
    np.testing.assert_allclose(reference.leader_velocity, 0.3 * path.derivative(0.5), atol=1e-12)
    assert reference.s0 == 0.5 and reference.s0_dot == 0.3 and reference.extra_error == 0.4
    np.testing.assert_array_equal(reference.s_dot, np.zeros(5))
    np.testing.assert_array_equal(reference.rho, rho)
    f = C.from_offsets(FIVE)
    assert reference.formation_value == pytest.approx(f.value((coordinator.positions() - point) @ rotation), rel=1e-12)
    assert reference.formation_value > 0          # placed from the measured positions: not the slots


def test_leader_follower_construction_and_the_path_end():
    path = C.straight([0, 0], [4, 0])
    default = _five(path)
    assert (default.c0, default.leader_index, default.chain, default.s0, default.frame) == (0.2, 0, False, 0.0, "path")
    assert _five(path, leader=4).leader_index == 4
    for bad in (5, -1, 1.5):
        with pytest.raises(ValueError):
            _five(path, leader=bad)
    for bad in (0.0, -0.1, np.inf, np.nan):
        with pytest.raises(ValueError):
            _five(path, c0=bad)
    with pytest.raises(ValueError):
        _five(path, frame="world")
    assert _five(path, s0=-1.0).s0 == 0.0 and _five(path, s0=9.0).s0 == 4.0
    coordinator = _five(path, s0=3.95, c0=1.0)
    with pytest.raises(ValueError):
        coordinator.advance(np.zeros(5), 0.0)
    coordinator.advance(np.zeros(5), 0.03, extra_error=100.0)     # nobody waits: extra_error ignored
    assert coordinator.s0 == pytest.approx(3.98) and not coordinator.at_end
    coordinator.advance(np.zeros(5), 0.1)
    assert coordinator.s0 == 4.0 and coordinator.at_end
    assert coordinator.reference(np.zeros(5)).s0_dot == 0.0
    coordinator.advance(np.zeros(5), 0.1)
    assert coordinator.s0 == 4.0
