"""The batched tracker's commands and the batched coordinator's rates, one step at a time, against
the unbatched ones on inputs the closed-loop comparisons in test_batched do not reach: commands
clipped by finite speed and turn-rate limits, and robots lagging their references (ρ > 0, where
the virtual vehicles slow by e^(−αρ) < 1)."""

import warnings

import numpy as np
import pytest

import controllers as C
from controllers.batched import BatchedCoordinator, BatchedFormation, BatchedTracker
from controllers.batched import descend as batched_descend
from controllers.batched import saturate as batched_saturate

FIELDS = ("v", "omega", "rho", "delta_phi", "heading_ref", "avoidance")


def random_tracking_inputs(rng, batch, m):
    pose = np.concatenate([rng.uniform(-2.0, 2.0, (batch, m, 2)), rng.uniform(-np.pi, np.pi, (batch, m, 1))], axis=2)
    velocity = rng.normal(0.0, 0.2, (batch, m, 2))
    ref = pose[..., :2] + rng.normal(0.0, 0.6, (batch, m, 2))
    ref_velocity = rng.normal(0.0, 0.3, (batch, m, 2))
    return pose, velocity, ref, ref_velocity


@pytest.mark.parametrize("max_speed, max_turn_rate", [(0.3, 1.0), (0.3, np.inf), (np.inf, 0.8)])
def test_the_batched_tracker_under_finite_limits_commands_what_the_tracker_does(max_speed, max_turn_rate):
    """Every field of the batched command equals the unbatched tracker's per environment, and the
    limits bind for several robots (so the scaling by one factor per robot is what is compared)."""
    tracker = C.Tracker(gamma=2.0, k=3.0, epsilon=0.05, max_speed=max_speed, max_turn_rate=max_turn_rate)
    batch, m = 3, 5
    pose, velocity, ref, ref_velocity = random_tracking_inputs(np.random.default_rng(7), batch, m)
    out = BatchedTracker(tracker, batch).command(pose, velocity, ref, ref_velocity)
    at_a_limit = 0
    for b in range(batch):
        one = tracker.command(pose[b], velocity[b], ref[b], ref_velocity[b])
        for name in FIELDS:
            np.testing.assert_allclose(getattr(out, name)[b], getattr(one, name), rtol=1e-12, atol=1e-12, err_msg=name)
        at_a_limit += int(np.sum(np.isclose(np.abs(one.v), max_speed) | np.isclose(np.abs(one.omega), max_turn_rate)))
    assert np.all(np.abs(out.v) <= max_speed * (1 + 1e-12)) and np.all(np.abs(out.omega) <= max_turn_rate * (1 + 1e-12))
    assert at_a_limit >= 3


def test_batched_saturation_of_a_zero_command_is_zero_and_silent():
    """v = 0 or ω = 0 divides a limit by zero inside the scaling: the factor is then set by the other
    component, the zero stays zero, and no RuntimeWarning reaches the user."""
    v, omega = np.array([[0.0, 0.0, 1.0, 0.2]]), np.array([[0.0, 3.0, 0.0, 0.5]])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        v_out, omega_out = batched_saturate(v, omega, 0.5, 1.0)
    np.testing.assert_array_equal(v_out, [[0.0, 0.0, 0.5, 0.2]])
    np.testing.assert_array_equal(omega_out, [[0.0, 1.0, 0.0, 0.5]])


def test_batched_rates_slow_each_virtual_vehicle_by_its_own_lag_as_the_coordinator_does():
    """ṡ_i = c e^(−α_i ρ_i) and the leader's ṡ0 = c0/‖∂p0/∂s0‖ e^(−α0 Σρ): per environment equal to
    Coordinator.rates, c exactly where ρ_i = 0, and smaller the more a robot lags."""
    coordinator = C.Coordinator(C.regular_polygon(3, 1.0), C.straight([0.0, 0.0], [5.0, 0.0]),
                                c=1.5, alpha=[1.0, 2.0, 4.0], c0=0.3, alpha0=2.0)
    batch = BatchedCoordinator(coordinator, 3)
    rho = np.array([[0.0, 0.0, 0.0], [0.1, 0.3, 0.5], [0.6, 0.2, 1.0]])
    s_dot, s0_dot = batch.rates(rho, extra_error=0.25)
    for b in range(3):
        one_s_dot, one_s0_dot = coordinator.rates(rho[b], extra_error=0.25)
        np.testing.assert_allclose(s_dot[b], one_s_dot, rtol=1e-14)
        assert s0_dot[b] == pytest.approx(one_s0_dot, rel=1e-14)
    np.testing.assert_array_equal(s_dot[0], [1.5, 1.5, 1.5])
    no_extra, one_no_extra = batch.rates(rho)[1], [coordinator.rates(r)[1] for r in rho]   # extra_error defaults to 0
    np.testing.assert_allclose(no_extra, one_no_extra, rtol=1e-14)
    np.testing.assert_allclose(s_dot[1], 1.5 * np.exp(-np.array([1.0, 2.0, 4.0]) * rho[1]), rtol=1e-15)
    assert np.all(s_dot[1:] < 1.5) and s0_dot[0] > s0_dot[1] > s0_dot[2] > 0.0


def test_the_batched_objects_keep_the_unbatched_ones_they_were_built_from():
    """And a batched coordinator starts with the robot count and no substeps taken, counted as integers."""
    formation = C.regular_polygon(3, 1.0)
    coordinator = C.Coordinator(formation, C.straight([0.0, 0.0], [5.0, 0.0]))
    tracker = C.Tracker()
    assert BatchedFormation(formation).formation is formation
    batch = BatchedCoordinator(coordinator, 2)
    assert batch.template is coordinator and batch.num_robots == 3
    assert batch.substeps_last.dtype.kind == "i" and batch.substeps_last.tolist() == [0, 0]
    assert BatchedTracker(tracker, 2).template is tracker


def test_a_batched_coordinator_refuses_a_step_of_no_time():
    batch = BatchedCoordinator(C.Coordinator(C.regular_polygon(3, 1.0), C.straight([0.0, 0.0], [5.0, 0.0])), 2)
    with pytest.raises(ValueError, match="dt must be > 0, got 0"):
        batch.advance(batch.reference(np.zeros((2, 3))), 0.0)


@pytest.mark.parametrize("gains, message", [
    (dict(gamma=[1.0, 0.0]), "gamma must be > 0 in every environment"),
    (dict(k=[-1.0, 2.0]), "k must be > 0 in every environment"),
])
def test_batched_gains_must_be_positive_in_every_environment(gains, message):
    with pytest.raises(ValueError, match=message):
        BatchedTracker(C.Tracker(), 2, **gains)


def test_batched_gains_below_one_are_taken():
    batch = BatchedTracker(C.Tracker(), 2, gamma=[0.5, 0.25], k=0.5)
    assert batch.gamma.ravel().tolist() == [0.5, 0.25] and batch.k.ravel().tolist() == [0.5, 0.5]


def test_the_batched_tracker_refuses_box_obstacles_saying_so():
    with pytest.raises(ValueError, match="box obstacles are not supported by the batched tracker"):
        BatchedTracker(C.Tracker(boxes=[[1.0, 1.0, 0.5, 0.5, 0.0]]), 2)


def test_an_obstacle_distance_of_zero_turns_avoidance_off_even_inside_an_obstacle():
    """With d_OA = 0 no obstacle steers or brakes, also for a robot overlapping one (d < 0): as unbatched."""
    tracker = C.Tracker(obstacles=[[0.0, 0.0]], obstacle_radius=[0.5], obstacle_distance=0.0)
    pose = np.array([[[0.1, 0.0, 0.3], [3.0, 0.0, 0.0]]])
    ref, zero = np.array([[[1.0, 1.0], [4.0, 0.5]]]), np.zeros((1, 2, 2))
    out = BatchedTracker(tracker, 1).command(pose, zero, ref, zero)
    one = tracker.command(pose[0], zero[0], ref[0], zero[0])
    assert not out.avoidance.any() and not one.avoidance.any()
    np.testing.assert_allclose(out.v[0], one.v, rtol=1e-15)
    np.testing.assert_allclose(out.omega[0], one.omega, rtol=1e-15)


# Formations whose descent refuses a substep (F did not decrease) and goes on: rare under the
# curvature bound, found by seeded random searches of some thousands of formations. In the second,
# the halved substep's cap changes where the descent ends (by 1e-4 m, without the cap).
HALVING_CASES = {
    "leader_and_anchor_terms": (
        dict(num_robots=2, edges=[[0, 1]], edge_weight=[0.0], edge_sq_length=[3.824568178828452],
             leader_weight=[0.9455654031512682, 2.1587370739694043],
             leader_sq_distance=[0.15094727511707307, 0.15333538120428017],
             anchor_weight=[2.6053344997735537, 1.001197318982955],
             anchor=[[-1.1034191420608488, -1.0978828448490014], [-1.2587547951934233, -7.0976099419958745]]),
        [[-0.03658185107858805, -0.00974914805463994], [0.00525346773500269, -0.0105940495726461]],
        [3.0535552755507025, 2.9753134058354833], 1.4094229614473277),
    "one_light_pair_and_slow_robots": (
        dict(num_robots=3, edges=[[0, 1], [0, 2], [1, 2]], edge_weight=[0.0641969317525728, 0.0, 0.0],
             edge_sq_length=[1.1909344179573493, 1.835753787562582, 1.2468515750823248],
             leader_weight=[2.0692485832693754, 2.5122739463568964, 0.5479867930132291],
             leader_sq_distance=[0.749726599405911, 0.7465401522548667, 3.321277973830971],
             anchor_weight=[1.3427074046211147, 0.4367133421816054, 0.9958539324190167],
             anchor=[[2.6305871989459066, 2.11822448168267], [1.6729921642296945, 0.8257157252085966],
                     [-0.4039442907775981, -2.172426240097955]]),
        [[0.01026100642042192, -0.004583969598397], [0.00181709972281551, -0.01407259791403091],
         [0.00441823535764169, 0.01404475935542372]],
        [0.8793179582079776, 0.00342277526363809, 0.00470627194372397], 0.2517649191705788),
}


@pytest.mark.parametrize("case", HALVING_CASES)
def test_a_batched_descent_that_must_halve_its_substep_equals_the_unbatched_one(case):
    """The environment halves its substep, keeps the halved length as its cap, and lands where the
    unbatched descent lands, after as many substeps (counted as integers); an environment given no
    time stays where it is, with no substep."""
    kw, x, s_dot, duration = HALVING_CASES[case]
    kw = dict(kw)
    f = C.FormationConstraint(kw.pop("num_robots"), **kw)
    x, s_dot = np.array(x), np.array(s_dot)
    trials = []
    evaluate = f.evaluate
    f.evaluate = lambda y: trials.append(1) or evaluate(y)
    one, one_ev, one_steps = C.descend(f, x, s_dot, duration)
    del f.evaluate
    assert len(trials) - 1 - one_steps >= 1      # a substep tried and refused
    batched = BatchedFormation(f)
    xs, rates = np.stack([x, 2.0 * x]), np.stack([s_dot, s_dot])
    out, ev, steps = batched_descend(batched, xs, rates, duration, batched.evaluate(xs))
    assert steps.dtype.kind == "i" and steps[0] == one_steps
    np.testing.assert_allclose(out[0], one, rtol=0, atol=1e-12)
    still, _, none = batched_descend(batched, xs, rates, 0.0, batched.evaluate(xs))
    np.testing.assert_array_equal(still, xs)
    assert not none.any()


def test_a_batched_descent_with_every_robot_held_stays_put_silently():
    """ṡ = 0 everywhere: the substep bound 1.5 / max ṡL divides by zero, which must neither warn nor move x̃."""
    formation = C.regular_polygon(3, 1.0)
    batched = BatchedFormation(formation)
    x = formation.offsets[None] * 1.5
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        out, _, _ = batched_descend(batched, x, np.zeros((1, 3)), 0.5, batched.evaluate(x))
    np.testing.assert_array_equal(out, x)


REFERENCE_FIELDS = ("position", "velocity", "leader", "leader_velocity", "s0", "s0_dot", "s_dot",
                    "formation_value", "rho", "extra_error")


@pytest.mark.parametrize("frame, path", [("translating", C.straight([-1.0, 0.5], [6.0, 2.0])),
                                         ("path", C.arc([0.0, 0.0], 3.0, -0.5 * np.pi, 0.75 * np.pi))],
                         ids=["translating", "path"])
def test_a_batched_coordinator_off_its_shape_steps_as_its_unbatched_copies(frame, path):
    """Started off its shape (F > 0, so the virtual vehicles' rates move the references) and fed
    each its own tracking errors, including lagging robots and an extra error, every environment's
    references, rates and state after each step equal those of an unbatched coordinator fed the same,
    through the leader's stop at the path end."""
    formation = C.regular_polygon(4, 1.0)
    rng = np.random.default_rng(5)
    start = formation.offsets + rng.normal(0.0, 0.25, (4, 2))
    kw = dict(c=1.2, alpha=[1.0, 2.0, 0.5, 3.0], c0=1.5, alpha0=0.7, frame=frame, initial_offsets=start, s0=0.4)
    batch = BatchedCoordinator(C.Coordinator(formation, path, **kw), 3)
    ones = [C.Coordinator(formation, path, **kw) for _ in range(3)]
    dt = 0.1
    for step in range(120):
        rho = rng.uniform(0.0, 0.4, (3, 4)) * (step % 3 != 0)   # every third step no lag at all
        extra = np.array([0.0, 0.2, 0.05 * (step % 2)])
        reference = batch.reference(rho, extra)
        for b, one in enumerate(ones):
            expected = one.reference(rho[b], float(extra[b]))
            for name in REFERENCE_FIELDS:
                np.testing.assert_allclose(getattr(reference, name)[b], getattr(expected, name), rtol=1e-11,
                                           atol=1e-11, err_msg=f"{name}, env {b}, step {step}")
            one.advance(rho[b], dt, float(extra[b]), reference=expected)
        batch.advance(reference, dt)
        for b, one in enumerate(ones):
            np.testing.assert_allclose(batch.offsets[b], one.offsets, rtol=0, atol=1e-11)
            assert batch.s0[b] == pytest.approx(one.s0, rel=1e-13, abs=1e-13)
            assert batch.at_end[b] == one.at_end
            np.testing.assert_allclose(batch.positions()[b], one.positions(), rtol=0, atol=1e-11)
            np.testing.assert_allclose(batch.tracking_errors(one.positions()[None] + 0.1)[b],
                                       one.tracking_errors(one.positions() + 0.1), rtol=1e-12)
    assert all(one.at_end for one in ones)                  # the leader reached the end and stopped
    assert formation.value(start) > 100 * max(one.formation_value for one in ones) > 0.0
