"""The baseline tracking laws and the eq. (1) obstacle term against their closed forms, computed
here independently (scalar ``math``, one robot at a time), with every term non-zero and every
branch reached: Kanayama's law with its held heading and ω_r difference, the proportional law,
the obstacle term (active and inactive obstacle, brake on and off, d at d_OA and just inside),
``from_context``, and the leader–follower and path contracts a closed-loop test would not see."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

import controllers as C
from controllers.avoidance import ObstacleTerm, from_context
from controllers.kanayama import V_STILL, Kanayama
from controllers.leader_follower import LeaderFollower
from controllers.proportional import Proportional


def wrap(a: float) -> float:
    """(−π, π], by hand."""
    a = math.fmod(a + math.pi, 2.0 * math.pi)
    if a <= 0.0:
        a += 2.0 * math.pi
    return a - math.pi


def kanayama_by_hand(pose, ref, ref_vel, k_x, k_y, k_theta, theta_r, omega_r):
    x, y, th = pose
    dx, dy = ref[0] - x, ref[1] - y
    e_x = math.cos(th) * dx + math.sin(th) * dy
    e_y = -math.sin(th) * dx + math.cos(th) * dy
    e_th = wrap(theta_r - th)
    v_r = math.hypot(*ref_vel)
    return v_r * math.cos(e_th) + k_x * e_x, omega_r + v_r * (k_y * e_y + k_theta * math.sin(e_th))


GAINS = dict(k_x=1.5, k_y=7.0, k_theta=2.5, control_dt=0.05)


# ---------------------------------------------------------------- Kanayama


def test_kanayama_matches_its_formula_with_every_term_non_zero():
    """Two robots, two calls: e_x, e_y, e_θ and (on the second call) ω_r = wrap(θ_r,k − θ_r,k−1)/dt
    all non-zero; the first call has ω_r = 0."""
    law = Kanayama(**GAINS)
    pose = np.array([[0.1, -0.2, 0.4], [1.0, 2.0, -2.9]])
    ref = np.array([[0.6, 0.3], [0.2, 1.1]])
    vel1 = np.array([[0.3, 0.1], [-0.2, -0.05]])
    vel2 = np.array([[0.25, 0.2], [-0.2, 0.07]])   # robot 1's reference heading crosses ±π
    v, w = law.command(pose, None, ref, vel1)
    for j in range(2):
        theta_r = math.atan2(vel1[j, 1], vel1[j, 0])
        ev, ew = kanayama_by_hand(pose[j], ref[j], vel1[j], 1.5, 7.0, 2.5, theta_r, 0.0)
        assert v[j] == pytest.approx(ev, rel=1e-12) and w[j] == pytest.approx(ew, rel=1e-12)
    v, w = law.command(pose, None, ref, vel2)
    for j in range(2):
        before, after = math.atan2(vel1[j, 1], vel1[j, 0]), math.atan2(vel2[j, 1], vel2[j, 0])
        omega_r = wrap(after - before) / 0.05
        assert 0.5 < abs(omega_r) < 0.5 * 2 * math.pi / 0.05   # the short way round (≈ 2π/dt off without the wrap)
        ev, ew = kanayama_by_hand(pose[j], ref[j], vel2[j], 1.5, 7.0, 2.5, after, omega_r)
        assert v[j] == pytest.approx(ev, rel=1e-12) and w[j] == pytest.approx(ew, rel=1e-12)


def test_kanayama_a_reference_at_v_still_has_no_heading_and_just_past_it_has_one():
    """v_r = V_STILL exactly: not moving, θ_r is the robot's heading on the first call (e_θ = 0:
    v = v_r + K_x e_x, ω = v_r K_y e_y). One ulp faster: θ_r = atan2 of the velocity."""
    pose = np.array([[0.0, 0.0, 1.0]])
    ref = np.array([[0.4, -0.3]])
    at = np.array([[V_STILL, 0.0]])
    assert math.hypot(*at[0]) == V_STILL
    v, w = Kanayama(**GAINS).command(pose, None, ref, at)
    ev, ew = kanayama_by_hand(pose[0], ref[0], at[0], 1.5, 7.0, 2.5, 1.0, 0.0)
    assert v[0] == pytest.approx(ev, rel=1e-12) and w[0] == pytest.approx(ew, rel=1e-12)
    past = np.array([[np.nextafter(V_STILL, 1.0), 0.0]])
    v, w = Kanayama(**GAINS).command(pose, None, ref, past)
    ev, ew = kanayama_by_hand(pose[0], ref[0], past[0], 1.5, 7.0, 2.5, 0.0, 0.0)
    assert v[0] == pytest.approx(ev, rel=1e-12) and w[0] == pytest.approx(ew, rel=1e-12)
    # the two θ_r differ by 1 rad: the commands tell them apart
    assert abs(w[0] - kanayama_by_hand(pose[0], ref[0], past[0], 1.5, 7.0, 2.5, 1.0, 0.0)[1]) > 1e-4


def test_kanayama_holds_the_last_reference_heading_while_the_reference_is_slow():
    """Call 1: the reference moves (θ_r = atan2). Call 2: it crawls below V_STILL and the robot
    has turned: θ_r is call 1's, not the robot's new heading; ω_r = 0 (it is not moving now).
    Call 3: it moves again in a new direction: ω_r = 0 (it was not moving on call 2)."""
    law = Kanayama(**GAINS)
    ref = np.array([[0.5, 0.5]])
    vel1 = np.array([[0.2, 0.2]])
    law.command(np.array([[0.0, 0.0, 0.0]]), None, ref, vel1)
    slow = np.array([[0.0, 0.0009]])         # heading π/2 if it counted; below V_STILL
    pose2 = np.array([[0.1, 0.0, -0.7]])
    v, w = law.command(pose2, None, ref, slow)
    ev, ew = kanayama_by_hand(pose2[0], ref[0], slow[0], 1.5, 7.0, 2.5, math.pi / 4, 0.0)
    assert v[0] == pytest.approx(ev, rel=1e-12) and w[0] == pytest.approx(ew, rel=1e-12)
    vel3 = np.array([[-0.3, 0.1]])
    v, w = law.command(pose2, None, ref, vel3)
    ev, ew = kanayama_by_hand(pose2[0], ref[0], vel3[0], 1.5, 7.0, 2.5, math.atan2(0.1, -0.3), 0.0)
    assert v[0] == pytest.approx(ev, rel=1e-12) and w[0] == pytest.approx(ew, rel=1e-12)


def test_kanayama_and_proportional_compute_float32_inputs_in_double_precision():
    """A float32 pose or reference velocity gives the commands of its exact float64 copy."""
    rng = np.random.default_rng(5)
    pose = rng.uniform(-2, 2, (6, 3)).astype(np.float32)
    ref = rng.uniform(-2, 2, (6, 2)).astype(np.float32)
    vel = rng.uniform(-0.5, 0.5, (6, 2)).astype(np.float32)
    for make in (lambda: Kanayama(**GAINS), lambda: Proportional(gain=1.3, lookahead=0.07)):
        a = make().command(pose, None, ref, vel)
        b = make().command(pose.astype(float), None, ref.astype(float), vel.astype(float))
        for x, y in zip(a, b):
            assert x.dtype == np.float64
            np.testing.assert_array_equal(x, y)


# ---------------------------------------------------------------- proportional


def test_proportional_matches_its_formula():
    law = Proportional(gain=1.3, lookahead=0.07)
    pose = np.array([[0.1, -0.2, 0.4], [1.0, 2.0, -2.9]])
    ref = np.array([[0.6, 0.3], [0.2, 1.1]])
    vel = np.array([[0.3, 0.1], [-0.2, -0.05]])
    v, w = law.command(pose, None, ref, vel)
    for j in range(2):
        ux = vel[j, 0] + 1.3 * (ref[j, 0] - pose[j, 0])
        uy = vel[j, 1] + 1.3 * (ref[j, 1] - pose[j, 1])
        c, s = math.cos(pose[j, 2]), math.sin(pose[j, 2])
        assert v[j] == pytest.approx(c * ux + s * uy, rel=1e-12)
        assert w[j] == pytest.approx((-s * ux + c * uy) / 0.07, rel=1e-12)


# ---------------------------------------------------------------- the eq. (1) term


def avoidance_by_hand(pose, v, d, bearing, d_oa, brake, d_floor=0.02):
    """(steer, factor) for one robot and one obstacle at rim distance d and bearing."""
    x, y, phi = pose
    if not d < d_oa:
        return 0.0, 1.0
    steer = wrap(math.pi + bearing - phi) / max(d, d_floor) ** 2
    if not brake or not v * math.cos(bearing - phi) > 0:
        return steer, 1.0
    d_min = min(d_floor, 0.5 * d_oa)
    return steer, min(max((d - d_min) / (d_oa - d_min), 0.0), 1.0)


def test_obstacle_term_steers_and_brakes_as_eq_1_says():
    """A disc 0.9 m ahead-left (rims 0.1 and 0.2 m: d = 0.6), d_OA = 1: ω += wrap(π + β − φ)/d²,
    and v (towards it) is scaled by (d − 0.02)/(1 − 0.02); a robot backing away is not slowed."""
    centre = (0.9 * math.cos(0.3), 0.9 * math.sin(0.3))
    term = ObstacleTerm([(centre[0], centre[1], 0.2)], obstacle_distance=1.0, robot_radius=0.1)
    pose = np.array([[0.0, 0.0, 0.5], [0.0, 0.0, 0.5]])
    v, w = np.array([0.4, -0.4]), np.array([0.1, -0.2])
    v2, w2 = term.apply(pose, v, w)
    for j in range(2):
        steer, factor = avoidance_by_hand(pose[j], v[j], 0.9 - 0.1 - 0.2, 0.3, 1.0, True)
        assert steer != 0.0
        assert w2[j] == pytest.approx(w[j] + steer, rel=1e-12)
        assert v2[j] == pytest.approx(v[j] * factor, rel=1e-12)
    assert v2[0] == pytest.approx(0.4 * (0.6 - 0.02) / 0.98, rel=1e-12) and v2[1] == -0.4


def test_obstacle_term_with_the_brake_off_only_steers():
    term = ObstacleTerm([(0.5, 0.0, 0.0)], obstacle_distance=1.0, brake=False)
    pose = np.array([[0.0, 0.0, 0.2]])
    v2, w2 = term.apply(pose, np.array([0.3]), np.array([0.0]))
    assert v2[0] == 0.3
    assert w2[0] == pytest.approx(wrap(math.pi - 0.2) / 0.25, rel=1e-12)
    assert term.brake is False


def test_obstacle_at_exactly_d_oa_is_ignored_and_just_inside_it_counts():
    """w_OA = 1/d² for d < d_OA only: at d = d_OA nothing changes; one ulp closer it steers
    with weight 1/d² and brakes to (d − d_min)/(d_OA − d_min)."""
    pose = np.array([[0.0, 0.0, -0.5]])
    v, w = np.array([0.3]), np.array([0.25])
    at = ObstacleTerm([(0.0, 0.5, 0.0)], obstacle_distance=0.5)      # d = 0.5 exactly, bearing π/2
    v2, w2 = at.apply(pose, v, w)
    assert v2[0] == 0.3 and w2[0] == 0.25
    inside = np.nextafter(0.5, 0.0)
    near = ObstacleTerm([(0.0, inside, 0.0)], obstacle_distance=0.5)
    v2, w2 = near.apply(pose, v, w)
    assert w2[0] == pytest.approx(0.25 + wrap(math.pi + math.pi / 2 + 0.5) / inside**2, rel=1e-12)
    assert v2[0] == 0.3       # heading −0.5 rad moves away from a bearing of π/2: no brake
    v2, _ = near.apply(np.array([[0.0, 0.0, 1.2]]), v, w)           # now heading towards it
    assert v2[0] == pytest.approx(0.3 * (inside - 0.02) / (0.5 - 0.02), rel=1e-12)


def test_obstacle_term_off_without_obstacles_or_with_zero_distance():
    pose, v, w = np.array([[0.0, 0.0, 0.0]]), np.array([0.3]), np.array([0.25])
    for term in (ObstacleTerm(), ObstacleTerm([(0.1, 0.0, 0.0)], obstacle_distance=0.0)):
        assert not term.active
        v2, w2 = term.apply(pose, v, w)
        assert v2 is v and w2 is w


def test_obstacle_term_defaults_are_d_oa_0_6_a_point_robot_and_the_brake_on():
    """Default d_OA = 0.6, robot radius 0, brake on: an obstacle 0.7 m away is ignored, one
    0.59 m ahead steers with 1/0.59² and brakes an approaching robot."""
    term = ObstacleTerm([(0.7, 0.0, 0.0)])
    assert (term.obstacle_distance, term.robot_radius, term.brake) == (0.6, 0.0, True)
    pose, v, w = np.array([[0.0, 0.0, 0.1]]), np.array([0.3]), np.array([0.0])
    v2, w2 = term.apply(pose, v, w)
    assert v2[0] == 0.3 and w2[0] == 0.0
    v2, w2 = ObstacleTerm([(0.59, 0.0, 0.0)]).apply(pose, v, w)
    assert w2[0] == pytest.approx(wrap(math.pi - 0.1) / 0.59**2, rel=1e-12)
    assert v2[0] == pytest.approx(0.3 * (0.59 - 0.02) / (0.6 - 0.02), rel=1e-12)


def test_obstacle_term_steers_off_a_box_face_from_its_nearest_point():
    """A 1 × 1 box centred 1 m ahead: its face is 0.5 m away (rim 0.1: d = 0.4), the bearing to
    the nearest point is 0: ω += wrap(π − φ)/0.4², v towards it scaled by (0.4 − 0.02)/(0.6 − 0.02)."""
    term = ObstacleTerm(boxes=[(1.0, 0.0, 1.0, 1.0, 0.0)], obstacle_distance=0.6, robot_radius=0.1)
    assert term.active and term.boxes.shape == (1, 5)
    pose = np.array([[0.0, 0.0, 0.3]])
    v2, w2 = term.apply(pose, np.array([0.2]), np.array([0.0]))
    steer, factor = avoidance_by_hand(pose[0], 0.2, 0.5 - 0.1, 0.0, 0.6, True)
    assert w2[0] == pytest.approx(steer, rel=1e-12) and v2[0] == pytest.approx(0.2 * factor, rel=1e-12)
    assert factor < 1.0


def test_from_context_carries_the_runs_obstacles_boxes_radius_and_brake():
    context = SimpleNamespace(obstacles=[(0.7, 0.0, 0.1)], robot_radius=0.15,
                              boxes=np.array([[0.0, 1.0, 1.0, 1.0, 0.0]]))
    term = from_context(context, 0.9, False)
    assert (term.obstacle_distance, term.robot_radius, term.brake) == (0.9, 0.15, False)
    np.testing.assert_array_equal(term.boxes, context.boxes)
    pose, v, w = np.array([[0.0, 0.0, 0.0]]), np.array([0.3]), np.array([0.0])
    v2, w2 = term.apply(pose, v, w)
    disc = avoidance_by_hand(pose[0], 0.3, 0.7 - 0.15 - 0.1, 0.0, 0.9, False)[0]
    box = avoidance_by_hand(pose[0], 0.3, 0.5 - 0.15, math.pi / 2, 0.9, False)[0]
    assert v2[0] == 0.3 and w2[0] == pytest.approx(disc + box, rel=1e-12)
    braked = from_context(context, 0.9, True)
    assert braked.brake is True and braked.apply(pose, v, w)[0][0] < 0.3
    # a context made by hand without boxes: discs only
    bare = from_context(SimpleNamespace(obstacles=[(0.7, 0.0, 0.1)], robot_radius=0.15), 0.9, False)
    assert bare.boxes.shape == (0, 5)
    assert bare.apply(pose, v, w)[1][0] == pytest.approx(disc, rel=1e-12)


def test_from_context_without_a_context_keeps_the_distance_and_brake_and_has_no_obstacles():
    for brake in (True, False):
        term = from_context(None, 0.7, brake)
        assert (term.obstacle_distance, term.brake, term.robot_radius) == (0.7, brake, 0.0)
        assert term.obstacles.shape == (0, 2) and term.boxes.shape == (0, 5) and not term.active
    with pytest.raises(ValueError, match="^obstacle_distance must be ≥ 0, got -0.1"):
        from_context(None, -0.1, True)


# ---------------------------------------------------------------- leader–follower


FIVE = np.array([[0.0, 0.0], [-0.5, 0.6], [-1.0, 0.0], [-0.5, -0.6], [-1.5, 0.3]])


def test_leader_follower_followers_of_robot_0_are_placed_from_its_measured_position():
    """Lead robot 0 (the default): every follower's reference is x_0 (measured) + R (o_j − o_0),
    the lead robot's own is p0 + R o_0, and its l and ψ relative to itself are 0."""
    path = C.arc([0.0, 1.5], 1.5, -np.pi / 2, np.pi)
    lf = LeaderFollower(C.from_offsets(FIVE), path, FIVE, frame="path", s0=0.7, chain=True)
    assert lf.chain is True and lf.leader_of.tolist() == [-1, 0, 1, 2, 3]
    point, heading = path.position(0.7), path.heading(0.7)
    c, s = math.cos(heading), math.sin(heading)
    rotation = np.array([[c, -s], [s, c]])
    measured = point + FIVE @ rotation.T + np.array([[0.1, -0.05]] * 5)
    lf.tracking_errors(measured)
    expected = [point + rotation @ FIVE[0]] + [measured[j - 1] + rotation @ (FIVE[j] - FIVE[j - 1]) for j in range(1, 5)]
    np.testing.assert_allclose(lf.positions(), np.array(expected), atol=1e-12)
    star = LeaderFollower(C.from_offsets(FIVE), path, FIVE, frame="path", s0=0.7, leader=0)
    assert star.chain is False
    assert star.relative[0].tolist() == [0.0, 0.0] and star.distance[0] == 0.0
    star.tracking_errors(measured)
    np.testing.assert_allclose(star.positions()[1:], measured[0] + (FIVE[1:] - FIVE[0]) @ rotation.T, atol=1e-12)


def test_leader_follower_float32_slots_give_the_references_of_their_float64_copy():
    """o_j − o_i is taken in double precision: float32 slots (whose differences float32 would
    round) place the references as their exact float64 copies do."""
    slots = np.array([[0.1, 1.7], [-1.3, 0.03], [2.9, -0.7]], dtype=np.float32)
    path = C.arc([0.0, 1.5], 1.5, -np.pi / 2, np.pi)
    measured = np.array([[0.3, 0.2], [-1.0, 0.4], [2.5, -0.2]])
    a = LeaderFollower(C.from_offsets(slots.astype(float)), path, slots, frame="path", s0=0.4)
    b = LeaderFollower(C.from_offsets(slots.astype(float)), path, slots.astype(float), frame="path", s0=0.4)
    np.testing.assert_array_equal(a.tracking_errors(measured), b.tracking_errors(measured))
    np.testing.assert_array_equal(a.positions(), b.positions())
    np.testing.assert_array_equal(a.distance, b.distance)


def test_leader_follower_messages_name_the_limits_and_reference_defaults():
    path = C.straight([0, 0], [4, 0])
    with pytest.raises(ValueError, match=r"^leader must be a robot index 0\.\.4, got 5"):
        LeaderFollower(C.from_offsets(FIVE), path, FIVE, leader=5)
    with pytest.raises(ValueError, match="^frame must be one of"):
        LeaderFollower(C.from_offsets(FIVE), path, FIVE, frame="world")
    lf = LeaderFollower(C.from_offsets(FIVE), path, FIVE)
    with pytest.raises(ValueError, match="^dt must be > 0, got 0"):
        lf.advance(np.zeros(5), 0.0)
    reference = lf.reference([0, 1, 2, 3, 4])
    assert reference.extra_error == 0.0
    assert reference.rho.dtype == np.float64 and reference.rho.tolist() == [0.0, 1.0, 2.0, 3.0, 4.0]


# ---------------------------------------------------------------- paths


def test_circle_turns_left_by_default_and_right_when_clockwise():
    left = C.circle([0.0, 0.0], 2.0)
    right = C.circle([0.0, 0.0], 2.0, clockwise=True)
    assert left.curvature(1.0) == pytest.approx(0.5) and right.curvature(1.0) == pytest.approx(-0.5)
    assert left.length == pytest.approx(4 * math.pi)
    np.testing.assert_allclose(left.position(math.pi), [2.0, 0.0], atol=1e-12)    # a quarter turn from (0, −2)
    np.testing.assert_allclose(right.position(math.pi), [-2.0, 0.0], atol=1e-12)


def test_path_derivative_has_shape_s_shape_plus_2_and_sample_spacing_defaults_to_5_cm():
    path = C.arc([0.0, 1.0], 1.0, -np.pi / 2, np.pi)     # length π
    s = np.array([[0.1, 0.5, 1.0], [2.0, 2.5, 3.0]])
    d = path.derivative(s)
    assert d.shape == (2, 3, 2)
    np.testing.assert_allclose(d[..., 0], np.cos(s), atol=1e-12)      # heading = s on this arc
    np.testing.assert_allclose(d[..., 1], np.sin(s), atol=1e-12)
    points = path.sample()
    assert len(points) == math.ceil(math.pi / 0.05) + 1
    step = math.pi / math.ceil(math.pi / 0.05)           # equal arc-length steps on the unit circle
    np.testing.assert_allclose(np.hypot(*np.diff(points, axis=0).T), 2 * math.sin(step / 2), rtol=1e-12)
    np.testing.assert_allclose(points[[0, -1]], [[0.0, 0.0], [0.0, 2.0]], atol=1e-12)


@pytest.mark.parametrize("bad", [dict(center=[np.nan, 0.0]), dict(radius=np.nan), dict(start_angle_rad=np.inf),
                                 dict(sweep_rad=np.inf), dict(sweep_rad=np.nan)])
def test_arc_names_itself_when_any_of_its_numbers_is_not_finite(bad):
    """Each of centre, radius, start angle and sweep is checked by the arc (not later, by the
    path, under another name)."""
    arguments = dict(center=[0.0, 0.0], radius=1.0, start_angle_rad=0.0, sweep_rad=1.0) | bad
    with pytest.raises(C.PathError, match="^arc must be finite$"):
        C.arc(**arguments)


def test_arc_takes_its_centre_as_any_two_numbers():
    """The centre is reshaped to a point: a column [[x], [y]] is the point (x, y)."""
    np.testing.assert_array_equal(C.arc([[0.5], [1.0]], 1.0, 0.0, 1.0).position(0.7),
                                  C.arc([0.5, 1.0], 1.0, 0.0, 1.0).position(0.7))


def test_polyline_refuses_a_leg_of_exactly_1e_9_naming_its_points_and_takes_one_just_longer():
    with pytest.raises(C.PathError, match="^polyline points 1 and 2 are the same point$"):
        C.polyline([[0.0, 0.0], [1.0, 0.0], [1.0, 1e-9]], 0.1)    # the last leg is 1e-9 m exactly
    with pytest.raises(C.PathError, match="^polyline points 0 and 1 are the same point$"):
        C.polyline([[0.0, 0.0], [1e-9, 0.0]], 0.1)
    longer = np.nextafter(1e-9, 1.0)
    assert C.polyline([[0.0, 0.0], [longer, 0.0]], 0.1).length == longer


def test_polyline_names_non_finite_points_and_corner_radius():
    with pytest.raises(C.PathError, match="^polyline points must be finite$"):
        C.polyline([[0.0, 0.0], [1.0, np.nan], [2.0, 0.0]], 0.1)
    with pytest.raises(C.PathError, match="^corner_radius must be finite$"):
        C.polyline([[0.0, 0.0], [1.0, 1.0], [2.0, 0.0]], np.nan)
    with pytest.raises(C.PathError, match="^corner_radius must be finite$"):
        C.polyline([[0.0, 0.0], [1.0, 1.0]], np.inf)     # checked even where no corner needs it


def test_polyline_takes_a_150_degree_corner_and_names_the_point_where_it_turns_back():
    """The turn-back limit is π − 1e-6: a 150° corner is a path (rounded by an arc of 150° · r);
    a reversal at point 2 after that corner is named as point 2."""
    a = math.radians(150.0)
    p2 = (1.0 + 2.0 * math.cos(a), 2.0 * math.sin(a))
    sharp = C.polyline([[0.0, 0.0], [1.0, 0.0], p2], 0.2)
    cut = 0.2 * math.tan(0.5 * a)
    assert sharp.length == pytest.approx(1.0 - cut + 0.2 * a + 2.0 - cut, rel=1e-12)
    back = (1.0 + math.cos(a), math.sin(a))       # from p2 straight back towards point 1
    with pytest.raises(C.PathError, match="^polyline turns back on itself at point 2$"):
        C.polyline([[0.0, 0.0], [1.0, 0.0], p2, back], 0.2)


def test_polyline_names_the_leg_too_short_for_its_corners():
    """Two 90° corners of radius 1 cut 1 m (r tan 45°) off each end of the 1.5 m middle leg: the
    leg from point 1 to 2 is named, though the first leg is cut to (almost exactly) nothing too."""
    with pytest.raises(C.PathError, match=r"^corner_radius 1 m is too large for the leg from point 1 to 2 \(1\.5 m long\)$"):
        C.polyline([[0.0, 0.0], [1.0, 0.0], [1.0, 1.5], [-5.0, 1.5]], 1.0)


def test_polyline_float32_points_give_the_path_of_their_float64_copy():
    """Legs are differences in double precision: float32 waypoints give their float64 copy's path."""
    pts = np.array([[0.1, 0.3], [1.7, 0.2], [2.3, 1.9]], dtype=np.float32)
    a, b = C.polyline(pts, 0.3), C.polyline(pts.astype(float), 0.3)
    assert a.length == b.length
    np.testing.assert_array_equal(a.sample(0.1), b.sample(0.1))


# ---------------------------------------------------------------- batched eq. (1)


@pytest.mark.parametrize("d_oa", [0.03125, 0.5])
def test_batched_obstacle_term_equals_the_trackers_at_and_inside_d_oa(d_oa):
    """BatchedTracker's eq. (1) term and brake against Tracker's, robot by robot: robots between
    two obstacles (both terms summed), approaching and backing away, one exactly d_OA from an
    obstacle (inactive) and one just inside; d_OA = 1/32 puts d_min at 0.5 d_OA = 1/64, below
    the 0.02 floor, d_OA = 0.5 at the floor."""
    from controllers.batched import BatchedTracker
    obstacles = np.array([[9.0, -9.0], [0.0, 0.0], [1.5 * d_oa, 0.0], [4.0, 4.0]])   # the first one near nobody
    tracker = C.Tracker(obstacle_distance=d_oa, obstacles=obstacles, obstacle_radius=0.0,
                        robot_radius=0.0)
    rng = np.random.default_rng(11)
    b, m = 3, 6
    pose = np.empty((b, m, 3))
    pose[..., 0] = rng.uniform(-0.3 * d_oa, 2.3 * d_oa, (b, m))
    pose[..., 1] = rng.uniform(-0.6 * d_oa, 0.6 * d_oa, (b, m))
    pose[..., 2] = rng.uniform(-np.pi, np.pi, (b, m))
    pose[0, 0] = [4.0, 4.0 + d_oa, 0.3]              # d = d_OA exactly (dyadic numbers)
    pose[0, 1] = [4.0, np.nextafter(4.0 + d_oa, 0.0), -1.7]    # one ulp inside
    pose[1, 0] = [0.75 * d_oa, 0.1 * d_oa, 0.4]      # within d_OA of both near discs
    ref = pose[..., :2] + rng.normal(0.0, 1.0, (b, m, 2))   # far: v of either sign, well off zero
    velocity, ref_velocity = rng.normal(0.0, 0.2, (b, m, 2)), rng.normal(0.0, 0.2, (b, m, 2))
    batched = BatchedTracker(tracker, b).command(pose, velocity, ref, ref_velocity)
    clear = C.Tracker(obstacle_distance=0.0)
    for e in range(b):
        single = tracker.command(pose[e], velocity[e], ref[e], ref_velocity[e])
        np.testing.assert_allclose(batched.v[e], single.v, rtol=1e-13, atol=1e-15)
        np.testing.assert_allclose(batched.omega[e], single.omega, rtol=1e-13, atol=1e-15)
        bare = clear.command(pose[e], velocity[e], ref[e], ref_velocity[e])
        if e == 0:
            assert single.omega[0] == bare.omega[0] and single.v[0] == bare.v[0]      # at d_OA: off
            assert single.omega[1] != bare.omega[1]                                 # inside: on
        assert (single.v != bare.v).any() and (single.v * bare.v >= 0).all()         # braked, never reversed


def test_the_trackers_avoidance_steers_off_a_box_and_brakes_towards_it():
    """Tracker's own eq. (1) term with a box only (no discs): the same 1 × 1 box face 0.5 m ahead,
    rim 0.1 m: avoidance = wrap(π − φ)/0.4², v towards it braked by (0.4 − 0.02)/(0.6 − 0.02)."""
    tracker = C.Tracker(obstacle_distance=0.6, robot_radius=0.1, boxes=[(1.0, 0.0, 1.0, 1.0, 0.0)])
    pose = np.array([[0.0, 0.0, 0.3]])
    steer, factor = avoidance_by_hand(pose[0], 1.0, 0.4, 0.0, 0.6, True)
    assert tracker.avoidance(pose)[0] == pytest.approx(steer, rel=1e-12)
    free = C.Tracker(obstacle_distance=0.0)
    ref, vel = np.array([[2.0, 0.5]]), np.array([[0.1, 0.0]])
    cmd, bare = tracker.command(pose, np.zeros((1, 2)), ref, vel), free.command(pose, np.zeros((1, 2)), ref, vel)
    assert bare.v[0] > 0
    assert cmd.avoidance[0] == pytest.approx(steer, rel=1e-12)
    assert cmd.omega[0] == pytest.approx(bare.omega[0] + steer, rel=1e-12)
    assert cmd.v[0] == pytest.approx(bare.v[0] * factor, rel=1e-12)
