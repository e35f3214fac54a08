"""The batched tracker's commands and the batched coordinator's rates, one step at a time, against
the unbatched ones on inputs the closed-loop comparisons in test_batched do not reach: commands
clipped by finite speed and turn-rate limits, and robots lagging their references (ρ > 0, where
the virtual vehicles slow by e^(−αρ) < 1)."""

import warnings

import numpy as np
import pytest

import controllers as C
from controllers.batched import BatchedCoordinator, BatchedFormation, BatchedTracker, descend as batched_descend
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
    np.testing.assert_allclose(s_dot[1], 1.5 * np.exp(-np.array([1.0, 2.0, 4.0]) * rho[1]), rtol=1e-15)
    assert np.all(s_dot[1:] < 1.5) and s0_dot[0] > s0_dot[1] > s0_dot[2] > 0.0


def test_the_batched_objects_keep_the_unbatched_ones_they_were_built_from():
    formation = C.regular_polygon(3, 1.0)
    coordinator = C.Coordinator(formation, C.straight([0.0, 0.0], [5.0, 0.0]))
    tracker = C.Tracker()
    assert BatchedFormation(formation).formation is formation
    assert BatchedCoordinator(coordinator, 2).template is coordinator
    assert BatchedTracker(tracker, 2).template is tracker


def test_a_batched_descent_that_must_halve_its_substep_equals_the_unbatched_one():
    """The curvature bound makes a substep that fails to decrease F rare: this case (leader and
    anchor terms only, found by a seeded random search of 6,000 formations) has one, in the middle
    of the descent. The environment halves its substep, keeps the halved length as its cap, and
    lands where the unbatched descent lands, after as many substeps; an environment given no time
    stays where it is, with no substep."""
    f = C.FormationConstraint(
        2, edges=[[0, 1]], edge_weight=[0.0], edge_sq_length=[3.824568178828452],
        leader_weight=[0.9455654031512682, 2.1587370739694043],
        leader_sq_distance=[0.15094727511707307, 0.15333538120428017],
        anchor_weight=[2.6053344997735537, 1.001197318982955],
        anchor=[[-1.1034191420608488, -1.0978828448490014], [-1.2587547951934233, -7.0976099419958745]])
    x = np.array([[-0.03658185107858805, -0.00974914805463994], [0.00525346773500269, -0.0105940495726461]])
    s_dot = np.array([3.0535552755507025, 2.9753134058354833])
    duration = 1.4094229614473277
    trials = []
    evaluate = f.evaluate
    f.evaluate = lambda y: trials.append(1) or evaluate(y)
    one, one_ev, one_steps = C.descend(f, x, s_dot, duration)
    del f.evaluate
    assert len(trials) - 1 - one_steps >= 2      # two substeps tried and refused, one of them halved
    batched = BatchedFormation(f)
    xs, rates = np.stack([x, 2.0 * x]), np.stack([s_dot, s_dot])
    out, ev, steps = batched_descend(batched, xs, rates, duration, batched.evaluate(xs))
    assert steps[0] == one_steps
    np.testing.assert_allclose(out[0], one, rtol=0, atol=1e-12)
    still, _, none = batched_descend(batched, xs, rates, 0.0, batched.evaluate(xs))
    np.testing.assert_array_equal(still, xs)
    assert not none.any()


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
