"""Unit tests of the sensing and communication code, in-process and fast (issue 18).

What the controllers see (``testbed.realism.estimators``: the noisy model, the dropout hold, the EKF
wrapper and its draw order), the filter itself (``controllers.estimation.PoseEKF``: the
prediction against the unicycle model and Jacobians taken by finite differences, the update
against the Kalman gain by hand) and the channel (``controllers.communication``: exact
reconstruction of delay / loss / hold / age, Gilbert–Elliott against a scalar chain, the loss
rate and burst length against their expectations with tolerances from the standard deviation,
the range cut-off on both sides of the boundary, the ``Links`` pair). The closed-loop
behaviour is in tests/controllers/test_estimation_communication.py and tests/realism/test_faults.py.
"""

from fractions import Fraction
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from controllers.communication import Channel, Links, delay_steps
from controllers.estimation import PoseEKF
from testbed.realism.estimators import Ekf, Held, Sensing, make_estimator
from testbed.scenario import Sensing as SensingSection
from testbed.worlds import RobotStates

SEED = 11


def _truth(m=3, shift=0.0):
    pose = np.column_stack([np.arange(m) + 0.5 + shift, -np.arange(m) * 0.25 + shift, np.linspace(-2.0, 2.5, m)])
    velocity = np.column_stack([np.linspace(0.1, 0.3, m), np.linspace(-0.2, 0.1, m)]) + shift
    omega = np.linspace(-0.4, 0.6, m) + shift
    return RobotStates(pose, velocity, omega)


def _same_state(a: np.random.Generator, b: np.random.Generator) -> bool:
    return a.bit_generator.state == b.bit_generator.state


# ---------------------------------------------------------------- the noisy model (Sensing)


def test_the_noisy_model_without_noise_returns_the_truth_itself_and_draws_nothing():
    truth, rng = _truth(), np.random.default_rng(SEED)
    assert Sensing().measure(truth, rng) is truth
    assert Sensing(0.0, 0.0).measure(truth, rng) is truth
    assert _same_state(rng, np.random.default_rng(SEED))


def test_the_noisy_pose_is_the_truth_plus_position_then_heading_draws_of_the_run_generator():
    truth, rng, check = _truth(4), np.random.default_rng(SEED), np.random.default_rng(SEED)
    before = truth.pose.copy()
    got = Sensing(position_noise=0.3, heading_noise=0.2).measure(truth, rng)
    # the docstring's order: (m, 2) position draws, then m heading draws, σ times standard normals
    position = check.standard_normal((4, 2)) * 0.3
    heading = check.standard_normal(4) * 0.2
    assert np.array_equal(got.pose[:, :2], before[:, :2] + position)
    assert np.array_equal(got.pose[:, 2], before[:, 2] + heading)
    assert got.velocity is truth.velocity and got.omega is truth.omega      # only the pose is measured
    assert np.array_equal(truth.pose, before)                                # the truth is left alone
    assert _same_state(rng, check)


def test_position_noise_alone_leaves_the_heading_exact_and_draws_only_positions():
    truth, rng, check = _truth(3), np.random.default_rng(SEED), np.random.default_rng(SEED)
    got = Sensing(position_noise=0.4).measure(truth, rng)
    assert got is not truth
    assert np.array_equal(got.pose[:, :2], truth.pose[:, :2] + check.standard_normal((3, 2)) * 0.4)
    assert np.array_equal(got.pose[:, 2], truth.pose[:, 2])
    assert _same_state(rng, check)


def test_heading_noise_alone_leaves_the_position_exact_and_draws_only_headings():
    truth, rng, check = _truth(3), np.random.default_rng(SEED), np.random.default_rng(SEED)
    got = Sensing(heading_noise=0.25).measure(truth, rng)
    assert np.array_equal(got.pose[:, :2], truth.pose[:, :2])
    assert np.array_equal(got.pose[:, 2], truth.pose[:, 2] + check.standard_normal(3) * 0.25)
    assert _same_state(rng, check)


# ---------------------------------------------------------------- the dropout hold (Held)


def test_held_truth_without_dropout_is_the_truth_every_step():
    held, rng = Held(lambda truth, rng: truth), np.random.default_rng(SEED)
    for k in range(3):
        truth = _truth(shift=k)
        assert held(truth, None, rng, k, None) is truth
        assert held(truth, None, rng, k, np.zeros(3, dtype=bool)).pose.tolist() == truth.pose.tolist()


def test_a_dropout_before_any_measurement_passes_the_measurement_on():
    """Nothing to hold yet: the first value is the measurement even for a dropped robot."""
    held = Held(lambda truth, rng: truth)
    truth = _truth()
    got = held(truth, None, None, 0, np.array([True, False, True]))
    assert np.array_equal(got.pose, truth.pose) and np.array_equal(got.omega, truth.omega)


def test_a_dropped_robot_keeps_its_last_pose_velocity_and_yaw_rate_while_the_others_update():
    held = Held(lambda truth, rng: truth)
    first = _truth(shift=0.0)
    held(first, None, None, 0, None)
    drop = np.array([False, True, False])
    for k in (1, 2, 3):      # held over several steps: the value before the dropout, not a dropped step's
        truth = _truth(shift=float(k))
        got = held(truth, None, None, k, drop)
        for now, then, field in ((got.pose, first.pose, "pose"), (got.velocity, first.velocity, "velocity"),
                                 (got.omega, first.omega, "omega")):
            assert np.array_equal(now[1], then[1]), field
            assert np.array_equal(now[[0, 2]], getattr(truth, field)[[0, 2]]), field
    got = held(_truth(shift=9.0), None, None, 4, np.zeros(3, dtype=bool))        # back: the new value
    assert np.array_equal(got.pose, _truth(shift=9.0).pose)


def test_the_noisy_model_under_a_dropout_still_draws_every_step():
    """The run's draws do not depend on who is dropped (the order stays fixed)."""
    held = Held(Sensing(position_noise=0.1).measure)
    rng, check = np.random.default_rng(SEED), np.random.default_rng(SEED)
    first = held(_truth(), None, rng, 0, None)
    check.standard_normal((3, 2))
    got = held(_truth(shift=1.0), None, rng, 1, np.array([True, False, False]))
    fresh = _truth(shift=1.0).pose[:, :2] + check.standard_normal((3, 2)) * 0.1
    assert np.array_equal(got.pose[0], first.pose[0])
    assert np.array_equal(got.pose[1:, :2], fresh[1:])
    assert _same_state(rng, check)


# ---------------------------------------------------------------- make_estimator and the EKF wrapper


def _scenario(control_hz=48, **sensing):
    return SimpleNamespace(sensing=SensingSection(**sensing), rates=SimpleNamespace(control_hz=control_hz))


def test_make_estimator_truth_passes_the_truth_on_and_draws_nothing():
    est, rng = make_estimator(_scenario(estimator="truth", position_noise=0.5), np.zeros((3, 3))), np.random.default_rng(SEED)
    assert isinstance(est, Held)
    truth = _truth()
    assert est(truth, None, rng, 0, None) is truth
    assert _same_state(rng, np.random.default_rng(SEED))


def test_make_estimator_noisy_uses_the_scenario_position_and_heading_noise_in_that_order():
    est = make_estimator(_scenario(estimator="noisy", position_noise=0.5, heading_noise=0.02), np.zeros((3, 3)))
    truth, rng, check = _truth(), np.random.default_rng(SEED), np.random.default_rng(SEED)
    got = est(truth, None, rng, 0, None)
    assert np.array_equal(got.pose[:, :2], truth.pose[:, :2] + check.standard_normal((3, 2)) * 0.5)
    assert np.array_equal(got.pose[:, 2], truth.pose[:, 2] + check.standard_normal(3) * 0.02)


def test_make_estimator_ekf_sets_the_filter_from_the_sensing_section_and_the_control_rate():
    start = np.array([[0.0, 1.0, 0.5], [2.0, -1.0, -3.0]])
    est = make_estimator(_scenario(control_hz=40, estimator="ekf", fix_rate=8.0, odometry_noise=0.07,
                                   gyro_noise=0.03, fix_noise=0.2, fix_heading_noise=0.1), start)
    assert isinstance(est, Ekf)
    assert est.dt == 1.0 / 40 and est.fixes_per_step == 8.0 / 40
    f = est.filter
    assert np.array_equal(f.pose, start)
    assert f.speed_noise == 0.07 and f.gyro_noise == 0.03
    assert np.array_equal(f.fix_covariance, np.diag([0.2 ** 2, 0.2 ** 2, 0.1 ** 2]))
    # the rest at PoseEKF's own defaults
    assert f.speed_noise_floor == 0.005 and np.array_equal(f.covariance, np.tile(np.diag([1e-4] * 3), (2, 1, 1)))


def test_the_ekf_filter_noises_have_floors_when_the_sensing_noise_is_zero():
    """A zero noise would make the filter trust a sensor infinitely (a singular S): floored."""
    est = Ekf(SensingSection(estimator="ekf", odometry_noise=0.0, gyro_noise=0.0, fix_noise=0.0, fix_heading_noise=0.0),
              np.zeros((2, 3)), 48)
    assert est.filter.speed_noise == 1e-3 and est.filter.gyro_noise == 1e-4
    assert np.array_equal(est.filter.fix_covariance, np.diag([1e-8, 1e-8, 1e-8]))


class _Odometry:
    """A world that only reports its encoder speeds."""

    def __init__(self, speeds):
        self.speeds = np.asarray(speeds, dtype=float)

    def odometry_speed(self):
        return self.speeds.copy()


def _fix_steps(control_hz, fix_rate, steps):
    """The first control step of each 1/fix_rate s (exact arithmetic): k ≥ j·control_hz/fix_rate."""
    out, j = [], 0
    while True:
        k = -(-Fraction(j) * control_hz // Fraction(fix_rate))      # ceil
        if k >= steps:
            return out
        out.append(int(k))
        j += 1


def _reference_run(sensing, control_hz, start, truths, speeds, dropouts, seed):
    """The EKF estimator rebuilt from the module docstring: a PoseEKF with the sensing noises,
    per step a gyro draw (m), from the second step an odometry draw (m) and a prediction, at a
    fix step the fixes (m, 3) and with fix_loss m uniforms, dropped robots fusing nothing."""
    rng = np.random.default_rng(seed)
    f = PoseEKF(start, speed_noise=sensing.odometry_noise, gyro_noise=sensing.gyro_noise,
                fix_position_std=sensing.fix_noise, fix_heading_std=sensing.fix_heading_noise)
    fixes = set(_fix_steps(control_hz, sensing.fix_rate, len(truths)))
    m, out = len(start), []
    for k, (truth, dropout) in enumerate(zip(truths, dropouts)):
        gyro = truth.omega + sensing.gyro_noise * rng.standard_normal(m)
        speed = np.zeros(m)
        if k:
            speed = speeds * (1.0 + sensing.odometry_noise * rng.standard_normal(m))
            f.predict(speed, gyro, 1.0 / control_hz)
        if k in fixes:
            fix = truth.pose + rng.standard_normal((m, 3)) * [sensing.fix_noise, sensing.fix_noise,
                                                             sensing.fix_heading_noise]
            arrived = rng.random(m) >= sensing.fix_loss if sensing.fix_loss > 0 else np.ones(m, dtype=bool)
            if dropout is not None:
                arrived = arrived & ~dropout
            f.update(fix, arrived)
        out.append((f.pose.copy(), f.covariance.copy(), speed, gyro))
    return out, rng


@pytest.mark.parametrize("fix_loss, with_dropout", [(0.0, False), (0.0, True), (0.4, True)])
def test_the_ekf_estimate_is_the_filter_fed_in_the_documented_draw_order(fix_loss, with_dropout):
    control_hz, steps, m = 20, 25, 3
    sensing = SensingSection(estimator="ekf", fix_rate=3.0, fix_noise=0.08, fix_heading_noise=0.03, fix_loss=fix_loss,
                             odometry_noise=0.05, gyro_noise=0.02)
    start = _truth(m).pose
    speeds = np.array([0.3, -0.2, 0.5])
    truths = [_truth(m, shift=0.01 * k) for k in range(steps)]
    dropouts = [None] * steps
    if with_dropout:
        dropouts = [np.array([False, k >= 6, k in (0, 14, 20)]) for k in range(steps)]
    est = Ekf(sensing, start, control_hz)
    rng = np.random.default_rng(SEED)
    world = _Odometry(speeds)
    reference, check = _reference_run(sensing, control_hz, start, truths, speeds, dropouts, SEED)
    for k, (truth, dropout, (pose, covariance, speed, gyro)) in enumerate(zip(truths, dropouts, reference)):
        got = est(truth, world, rng, k, dropout)
        assert np.array_equal(got.pose, pose), k
        assert np.array_equal(est.filter.covariance, covariance), k
        assert np.array_equal(got.omega, gyro), k
        # the velocity handed on: the odometry speed along the *estimated* heading (zero at step 0)
        assert np.array_equal(got.velocity, speed[:, None] * np.column_stack([np.cos(pose[:, 2]), np.sin(pose[:, 2])]))
    assert _same_state(rng, check)
    if with_dropout:     # robot 1 fused nothing from step 6 on: its covariance only grew since
        grown = [c[1, 0, 0] for _, c, _, _ in reference[6:]]
        assert all(b > a for a, b in zip(grown, grown[1:]))


def test_the_ekf_fixes_come_at_the_first_control_step_of_each_fix_period():
    """Which steps fuse a fix, seen through the filter's update calls."""
    for control_hz, fix_rate in ((48, 5.0), (30, 30.0), (20, 3.0), (48, 7.0), (10, 7.0), (15, 11.0)):
        est = Ekf(SensingSection(estimator="ekf", fix_rate=fix_rate), np.zeros((2, 3)), control_hz)
        calls = []
        est.filter.update = lambda fix, arrived: calls.append(k)
        rng = np.random.default_rng(SEED)
        steps = 100      # past the first exact coincidences: 7 Hz at 10 Hz at step 90, 11 Hz at 15 Hz at 75
        for k in range(steps):
            est(_truth(2), _Odometry([0.1, 0.1]), rng, k, None)
        assert calls == _fix_steps(control_hz, fix_rate, steps), (control_hz, fix_rate)


def test_the_ekf_hands_on_a_copy_of_its_pose():
    est = Ekf(SensingSection(estimator="ekf"), np.zeros((2, 3)), 48)
    got = est(_truth(2), _Odometry([0.1, 0.2]), np.random.default_rng(SEED), 0, None)
    kept = est.filter.pose.copy()
    got.pose[:] = 99.0
    assert np.array_equal(est.filter.pose, kept)


# ---------------------------------------------------------------- PoseEKF: the prediction


def _motion(state, control, dt):
    """The docstring's unicycle step for one robot: state (x, y, θ), control (v, ω)."""
    x, y, th = state
    v, w = control
    mid = th + 0.5 * w * dt
    return np.array([x + v * dt * np.cos(mid), y + v * dt * np.sin(mid), th + w * dt])


def _jacobian(fun, at, h=1e-6):
    at = np.asarray(at, dtype=float)
    columns = []
    for i in range(len(at)):
        e = np.zeros_like(at)
        e[i] = h
        columns.append((fun(at + e) - fun(at - e)) / (2 * h))
    return np.column_stack(columns)


@pytest.mark.parametrize("v, omega, dt", [(0.8, 1.3, 0.4), (-0.6, -2.0, 0.25), (0.0, 0.7, 0.5)])
def test_the_prediction_is_the_unicycle_step_and_its_covariance_the_linearised_propagation(v, omega, dt):
    pose = np.array([[1.0, -2.0, 0.6], [0.5, 0.5, -1.2]])
    P0 = np.array([[0.04, 0.01, -0.005], [0.01, 0.09, 0.02], [-0.005, 0.02, 0.03]])
    ekf = PoseEKF(pose, speed_noise=0.1, speed_noise_floor=0.02, gyro_noise=0.05)
    ekf.covariance = np.stack([P0, 2.0 * P0])
    old = ekf.pose
    v2, w2 = 0.3, -0.4                           # robot 1 moves differently: the batch keeps robots apart
    got = ekf.predict(np.array([v, v2]), np.array([omega, w2]), dt)
    assert got is ekf.pose
    assert np.array_equal(old, pose)            # the previous pose array is not written over
    for i, (P, (vi, wi)) in enumerate(((P0, (v, omega)), (2.0 * P0, (v2, w2)))):
        expected = _motion(pose[i], (vi, wi), dt)
        assert ekf.pose[i] == pytest.approx(expected, abs=1e-15)
        F = _jacobian(lambda s: _motion(s, (vi, wi), dt), pose[i])
        G = _jacobian(lambda u: _motion(pose[i], u, dt), [vi, wi])
        M = np.diag([(0.1 * abs(vi) + 0.02) ** 2, 0.05 ** 2])   # odometry noise in proportion to |v|, plus the floor
        assert np.allclose(ekf.covariance[i], F @ P @ F.T + G @ M @ G.T, rtol=1e-8, atol=1e-14)


def test_the_predicted_heading_is_wrapped_to_minus_pi_pi():
    ekf = PoseEKF(np.array([[0.0, 0.0, 3.0], [0.0, 0.0, -3.0]]))
    ekf.predict(np.zeros(2), np.array([2.0, -2.0]), 0.25)
    assert ekf.pose[:, 2] == pytest.approx([3.5 - 2 * np.pi, -3.5 + 2 * np.pi], abs=1e-15)


@given(st.floats(-2.0, 2.0), st.floats(-3.0, 3.0), st.floats(0.005, 0.5), st.floats(-np.pi, np.pi),
       st.floats(1e-3, 0.5))
def test_prediction_keeps_the_covariance_symmetric_psd_and_never_shrinks_it(v, omega, dt, heading, std):
    ekf = PoseEKF(np.array([[0.0, 0.0, heading]]), initial_std=(std, 2 * std, std / 2))
    P = ekf.covariance[0].copy()
    ekf.predict(np.array([v]), np.array([omega]), dt)
    Q = ekf.covariance[0]
    assert np.allclose(Q, Q.T, rtol=0, atol=1e-15)
    assert np.linalg.eigvalsh(Q).min() > 0
    F = _jacobian(lambda s: _motion(s, (v, omega), dt), [0.0, 0.0, heading])
    # what it added to F P Fᵀ is the process noise: positive semidefinite, with the heading's dt² σ_ω²
    # (to the finite difference's error, relative to P)
    added = Q - F @ P @ F.T
    assert np.linalg.eigvalsh(added).min() > -1e-9 * P.max()
    assert added[2, 2] == pytest.approx(dt ** 2 * 0.02 ** 2, abs=1e-9 * P.max())
    assert Q[2, 2] > P[2, 2] and Q[0, 0] + Q[1, 1] >= P[0, 0] + P[1, 1]


def test_the_filter_defaults_are_the_documented_ones():
    ekf = PoseEKF(np.zeros((2, 3)))
    assert ekf.num_robots == 2
    assert np.array_equal(ekf.covariance, np.tile(np.diag([0.01 ** 2] * 3), (2, 1, 1)))
    assert (ekf.speed_noise, ekf.speed_noise_floor, ekf.gyro_noise) == (0.05, 0.005, 0.02)
    assert np.array_equal(ekf.fix_covariance, np.diag([0.05 ** 2, 0.05 ** 2, 0.05 ** 2]))


def test_a_scalar_initial_std_and_integer_inputs_give_float_states():
    ekf = PoseEKF([1, 2, 3], initial_std=1)      # one robot as a flat list, integers
    assert ekf.pose.shape == (1, 3) and ekf.pose.dtype == float
    assert np.array_equal(ekf.covariance, np.eye(3)[None])
    ekf.predict(np.array([1]), np.array([0]), 0.5)
    assert ekf.pose[0] == pytest.approx([1 + 0.5 * np.cos(3.0), 2 + 0.5 * np.sin(3.0), 3.0])
    fresh = PoseEKF([[1, 2, 3]], initial_std=1, fix_position_std=1.0, fix_heading_std=1.0)
    fresh.update(np.array([[2, 2, 3]]))              # straight after the start: gain 1 / (1 + 1)
    assert fresh.pose[0].tolist() == [1.5, 2.0, 3.0]
    assert np.array_equal(fresh.covariance[0], 0.5 * np.eye(3))   # an integer covariance would truncate to 0


# ---------------------------------------------------------------- PoseEKF: the update


def test_an_update_with_diagonal_covariances_moves_by_the_scalar_kalman_gain():
    """P = diag(0.04, 0.09, 0.01), R = diag(0.01, 0.01, 0.04): gains 0.8, 0.9, 0.2 and
    posterior variances p r / (p + r) = 0.008, 0.009, 0.008."""
    ekf = PoseEKF(np.array([[1.0, 2.0, 0.5]]), initial_std=(0.2, 0.3, 0.1), fix_position_std=0.1, fix_heading_std=0.2)
    got = ekf.update(np.array([[2.0, 0.0, 1.0]]))
    assert got is ekf.pose
    assert ekf.pose[0] == pytest.approx([1.0 + 0.8 * 1.0, 2.0 - 0.9 * 2.0, 0.5 + 0.2 * 0.5], abs=1e-14)
    assert np.allclose(ekf.covariance[0], np.diag([0.008, 0.009, 0.008]), rtol=1e-12, atol=1e-18)
    assert ekf.position_std[0] == pytest.approx(np.sqrt(0.017), rel=1e-12)


def test_an_update_with_a_full_covariance_is_the_standard_kalman_step():
    """A full prior P (after turning) with position and heading fixes of different noise: K is
    not symmetric, the Joseph form must equal P − P S⁻¹ P."""
    ekf = PoseEKF(np.zeros((2, 3)), fix_position_std=0.07, fix_heading_std=0.3)
    for _ in range(10):
        ekf.predict(np.array([0.5, -0.4]), np.array([0.8, 0.3]), 0.1)
    prior_pose, P = ekf.pose.copy(), ekf.covariance.copy()
    fix = prior_pose + np.array([[0.1, -0.05, 0.2], [-0.02, 0.03, -0.1]])
    ekf.update(fix)
    R = np.diag([0.07 ** 2, 0.07 ** 2, 0.3 ** 2])
    for i in range(2):
        K = np.linalg.solve((P[i] + R).T, P[i].T).T     # P S⁻¹ (S, P symmetric)
        assert not np.allclose(K, K.T)
        assert ekf.pose[i] == pytest.approx(prior_pose[i] + K @ (fix[i] - prior_pose[i]), abs=1e-14)
        posterior = P[i] - P[i] @ np.linalg.solve(P[i] + R, P[i])
        assert np.allclose(ekf.covariance[i], posterior, rtol=1e-9, atol=1e-15)
        assert np.allclose(ekf.covariance[i], ekf.covariance[i].T, rtol=0, atol=1e-18)
        assert np.linalg.eigvalsh(ekf.covariance[i]).min() > 0
        assert np.linalg.eigvalsh(P[i] - ekf.covariance[i]).min() > -1e-15   # a fix never adds uncertainty


def test_the_heading_innovation_is_wrapped_and_so_is_the_updated_heading():
    """Estimate 3.1 rad, fix −3.1 rad: the fix is 2π − 6.2 ≈ 0.083 rad ahead, not 6.2 behind;
    with gain 0.8 the estimate passes π and comes back wrapped."""
    ekf = PoseEKF(np.array([[0.0, 0.0, 3.1]]), initial_std=(0.1, 0.1, 0.2), fix_heading_std=0.1)
    ekf.update(np.array([[0.0, 0.0, -3.1]]))
    assert ekf.pose[0, 2] == pytest.approx(3.1 + 0.8 * (2 * np.pi - 6.2) - 2 * np.pi, abs=1e-14)
    assert -np.pi < ekf.pose[0, 2] <= np.pi


def test_an_update_fuses_only_the_robots_whose_fix_arrived():
    ekf = PoseEKF(np.zeros((3, 3)), initial_std=0.1)
    before_pose, before_cov = ekf.pose.copy(), ekf.covariance.copy()
    fix = np.full((3, 3), 0.5)
    assert ekf.update(fix, np.array([False, False, False])) is ekf.pose
    assert np.array_equal(ekf.pose, before_pose) and np.array_equal(ekf.covariance, before_cov)
    ekf.update(fix, np.array([False, True, False]))
    assert np.array_equal(ekf.pose[[0, 2]], before_pose[[0, 2]])
    assert np.array_equal(ekf.covariance[[0, 2]], before_cov[[0, 2]])
    k = 0.01 / (0.01 + 0.05 ** 2)
    assert ekf.pose[1] == pytest.approx([0.5 * k] * 3, abs=1e-15)
    assert (np.diag(ekf.covariance[1]) < 0.01).all()
    assert np.array_equal(before_cov, np.tile(np.diag([0.1 ** 2] * 3), (3, 1, 1)))   # the old covariance array untouched


def test_the_position_std_is_the_root_of_the_position_variances_only():
    ekf = PoseEKF(np.zeros((2, 3)))
    ekf.covariance = np.array([[[0.04, 0.3, 0.5], [0.3, 0.09, 0.7], [0.5, 0.7, 2.0]],
                               [[0.16, 0.1, 0.2], [0.1, 0.25, 0.3], [0.2, 0.3, 5.0]]])
    assert ekf.position_std == pytest.approx([np.sqrt(0.13), np.sqrt(0.41)], rel=1e-15)


# ---------------------------------------------------------------- the channel: settings


@pytest.mark.parametrize("kwargs", [dict(model="markov"), dict(delay_steps=-1), dict(delay_steps=2.5),
                                    dict(loss=-0.01, rng=np.random.default_rng(0)),
                                    dict(loss=1.0, rng=np.random.default_rng(0)), dict(burst=0.999),
                                    dict(loss=0.1)])
def test_the_channel_refuses_bad_settings(kwargs):
    with pytest.raises(ValueError):
        Channel(np.zeros(2), dt=0.1, **kwargs)


def test_the_channel_accepts_the_settings_at_their_limits():
    rng = np.random.default_rng(0)
    Channel(np.zeros(2), dt=0.1, delay_steps=0, loss=0.0, burst=1.0, rng=None)
    ch = Channel(np.zeros(2), dt=0.1, delay_steps=2.0, loss=0.999, model="gilbert_elliott", burst=1.0, rng=rng)
    assert ch.delay_steps == 2 and isinstance(ch.delay_steps, int) and ch.loss == 0.999 and ch.burst == 1.0
    assert Channel(np.zeros(2), dt=0.1, range_m=3).range_m == 3.0


@pytest.mark.parametrize("kwargs, perfect", [(dict(), True), (dict(delay_steps=1), False),
                                             (dict(loss=0.1, rng=np.random.default_rng(0)), False),
                                             (dict(range_m=100.0), False)])
def test_a_channel_is_perfect_only_without_delay_loss_and_range(kwargs, perfect):
    assert Channel(np.zeros(2), dt=0.1, **kwargs).perfect is perfect


def test_the_perfect_channel_counts_every_message_and_holds_the_last_values():
    ch = Channel(np.zeros(3), dt=0.1)
    for k in range(4):
        values = np.full(3, float(k))
        got, age = ch.transmit(values)
        assert got is values and ch.held is values
        assert age.shape == (3,) and not age.any()
    assert ch.sent_total == 12 and ch.delivered_total == 12


def test_delay_steps_rounds_a_delay_to_the_nearest_whole_step():
    assert delay_steps(0.0, 0.02) == 0
    assert delay_steps(0.011, 0.01) == 1 and delay_steps(0.019, 0.01) == 2
    assert delay_steps(0.1, 1 / 48) == 5          # 4.8 steps
    assert isinstance(delay_steps(0.1, 1 / 48), int)


# ---------------------------------------------------------------- the channel: delivery


def _received(sent, delivered, k, delay, initial):
    """What a receiver holds after step k and its age in steps: the latest message sent at a step
    s ≤ k − delay that was delivered, else the initial value aged from step 0."""
    for s in range(k - delay, -1, -1):
        if delivered[s]:
            return sent[s], k - s
    return initial, k


@pytest.mark.parametrize("model, burst", [("bernoulli", 1.0), ("gilbert_elliott", 3.0)])
@pytest.mark.parametrize("delay", [0, 3])
def test_the_receiver_holds_the_latest_delivered_value_aged_since_it_was_sent(model, burst, delay):
    m, steps, dt, loss = 3, 60, 0.05, 0.4
    rng = np.random.default_rng(SEED)
    ch = Channel(np.full(m, -1.0), dt=dt, delay_steps=delay, loss=loss, model=model, burst=burst, rng=rng)
    sent = [np.arange(m) + 10.0 * k for k in range(steps)]
    lost = _loss_pattern(np.random.default_rng(SEED), steps, m, loss, model, burst)
    previous = None
    for k in range(steps):
        got, age = ch.transmit(sent[k])
        for i in range(m):
            value, age_steps = _received([s[i] for s in sent], ~lost[:, i], k, delay, -1.0)
            assert got[i] == value and age[i] == pytest.approx(age_steps * dt, abs=1e-12), (k, i)
        if previous is not None:
            assert np.array_equal(previous[0], previous[1])      # what was handed out is not written over
        previous = (got, got.copy())
    assert ch.sent_total == steps * m
    assert ch.delivered_total == int((~lost[:steps - delay]).sum())     # the last `delay` are in flight
    assert _same_state(rng, _drawn(SEED, steps, m))
    assert 0 < lost.mean() < 1


def _drawn(seed, steps, m):
    rng = np.random.default_rng(seed)
    for _ in range(steps):
        rng.random(m)
    return rng


def _loss_pattern(rng, steps, m, loss, model, burst):
    """(steps, m) lost messages, one scalar link at a time: Bernoulli, or the Gilbert–Elliott chain
    (starting good) entering bad with p = loss / (burst (1 − loss)) and leaving it with 1 / burst."""
    u = np.array([rng.random(m) for _ in range(steps)])
    if model == "bernoulli":
        return u < loss
    p, q = loss / (burst * (1.0 - loss)), 1.0 / burst
    lost = np.zeros((steps, m), dtype=bool)
    for i in range(m):
        bad = False
        for k in range(steps):
            bad = (u[k, i] >= q) if bad else (u[k, i] < p)
            lost[k, i] = bad
    return lost


def test_a_lossless_delayed_channel_draws_nothing_and_integer_initial_values_do_not_truncate():
    rng = np.random.default_rng(SEED)
    ch = Channel(np.zeros(2, dtype=int), dt=0.1, delay_steps=1, rng=rng)
    first = ch.transmit(np.array([0.25, 0.75]))[0]
    assert first.tolist() == [0.0, 0.0]
    got, age = ch.transmit(np.array([1.5, 2.5]))
    assert got.tolist() == [0.25, 0.75] and age == pytest.approx([0.1, 0.1])
    assert first.tolist() == [0.0, 0.0]
    assert _same_state(rng, np.random.default_rng(SEED))


def test_the_range_cut_off_delivers_at_the_range_and_drops_just_past_it():
    r = 2.5
    ch = Channel(np.zeros(4), dt=0.1, range_m=r)
    got, age = ch.transmit(np.ones(4), link_length_m=[r, np.nextafter(r, np.inf), np.nextafter(r, 0.0), 10])
    assert got.tolist() == [1.0, 0.0, 1.0, 0.0] and not age.any()
    got, age = ch.transmit(np.full(4, 2.0), link_length_m=[r + 1, 0.0, r, r])
    assert got.tolist() == [1.0, 2.0, 2.0, 2.0] and age == pytest.approx([0.1, 0.0, 0.0, 0.0])
    assert ch.delivered_total == 5


def test_a_range_limited_channel_without_link_lengths_delivers_everything():
    ch = Channel(np.zeros(2), dt=0.1, range_m=1.0)
    got, age = ch.transmit(np.array([3.0, 4.0]))
    assert got.tolist() == [3.0, 4.0] and not age.any()


def test_range_and_loss_both_drop_a_message():
    rng = np.random.default_rng(SEED)
    ch = Channel(np.zeros(6), dt=0.1, loss=0.5, range_m=1.0, rng=rng)
    u = np.random.default_rng(SEED).random(6)
    lengths = np.array([0.5, 2.0, 0.5, 2.0, 0.5, 2.0])
    got, _ = ch.transmit(np.ones(6), link_length_m=lengths)
    assert got.tolist() == ((u >= 0.5) & (lengths <= 1.0)).astype(float).tolist()
    assert 0 < (u >= 0.5).sum() < 6 and ((u >= 0.5) & (lengths > 1.0)).any()


def _binomial_tolerance(p, n, factor=1.0, z=4.0):
    """z standard deviations of the mean of n draws with rate p (variance × factor for correlation)."""
    return z * np.sqrt(p * (1 - p) * factor / n)


@pytest.mark.parametrize("loss", [0.05, 0.35])
def test_the_bernoulli_loss_rate_is_the_one_asked_for(loss):
    m, steps = 400, 250
    ch = Channel(np.zeros(m), dt=0.1, loss=loss, rng=np.random.default_rng(SEED))
    lost = np.array([ch.transmit(np.full(m, k + 1.0))[0] != k + 1 for k in range(steps)])
    n = m * steps
    assert abs(lost.mean() - loss) < _binomial_tolerance(loss, n)         # 4σ: σ = √(p(1−p)/n)
    assert ch.delivered_total == n - lost.sum()


@pytest.mark.parametrize("loss, burst", [(0.35, 3.5), (0.1, 6.0)])
def test_the_gilbert_elliott_loss_rate_and_mean_burst_are_the_ones_asked_for(loss, burst):
    """The chain's stationary bad probability is p / (p + q) = loss and a burst's length is
    geometric with mean 1 / q = burst (variance burst (burst − 1)). Losses are correlated:
    the variance of their mean is the binomial one times (1 + λ) / (1 − λ), λ = 1 − p − q."""
    m, steps, burn_in = 400, 300, 40
    ch = Channel(np.zeros(m), dt=0.1, loss=loss, model="gilbert_elliott", burst=burst, rng=np.random.default_rng(SEED))
    lost = np.array([ch.transmit(np.full(m, k + 1.0))[0] != k + 1 for k in range(steps)])[burn_in:]
    p, q = loss / (burst * (1 - loss)), 1 / burst
    lam = 1 - p - q
    assert abs(lost.mean() - loss) < _binomial_tolerance(loss, lost.size, (1 + lam) / (1 - lam))
    runs = []
    for col in lost.T.astype(int):
        edges = np.flatnonzero(np.diff(np.concatenate([[0], col, [0]])))
        starts, ends = edges[::2], edges[1::2]
        whole = (starts > 0) & (ends < len(col))            # runs cut by the window's edges are left out
        runs.extend((ends - starts)[whole])
    assert abs(np.mean(runs) - burst) < 4 * np.sqrt(burst * (burst - 1) / len(runs))


# ---------------------------------------------------------------- Links


def test_links_start_with_the_initial_references_and_zero_reports():
    links = Links(np.array([[1, 2], [3, 4]]), np.array([[0.5, 0.0], [0.0, -0.5]]), dt=0.1, delay_steps=2)
    assert links.reference_position.tolist() == [[1.0, 2.0], [3.0, 4.0]]
    assert links.down.held.tolist() == [[1, 2, 0.5, 0.0], [3, 4, 0.0, -0.5]]
    assert links.up.held.tolist() == [0.0, 0.0]
    assert links.age_s.tolist() == [0.0, 0.0]
    assert links.up.delay_steps == 2 and links.down.delay_steps == 2


def test_links_delay_reports_and_references_by_the_same_steps_and_age_the_references():
    links = Links(np.zeros((2, 2)), np.zeros((2, 2)), dt=0.1, delay_steps=1)
    assert links.report([1, 2]).tolist() == [0.0, 0.0]
    position, velocity, age = links.broadcast(np.array([[1.0, 2.0], [3.0, 4.0]]), np.array([[5.0, 6.0], [7.0, 8.0]]))
    assert position.tolist() == [[0.0, 0.0], [0.0, 0.0]] and velocity.tolist() == [[0.0, 0.0], [0.0, 0.0]]
    assert age == pytest.approx([0.0, 0.0])
    got = links.report([3, 4])
    assert got.tolist() == [1.0, 2.0] and got.dtype == float
    position, velocity, age = links.broadcast(np.full((2, 2), 9.0), np.full((2, 2), 9.5))
    assert position.tolist() == [[1.0, 2.0], [3.0, 4.0]] and velocity.tolist() == [[5.0, 6.0], [7.0, 8.0]]
    assert age == pytest.approx([0.1, 0.1]) and links.age_s is age
    assert links.reference_position.tolist() == [[1.0, 2.0], [3.0, 4.0]]


def test_links_draw_up_then_down_and_apply_the_range_both_ways():
    rng, check = np.random.default_rng(SEED), np.random.default_rng(SEED)
    m = 8
    links = Links(np.zeros((m, 2)), np.zeros((m, 2)), dt=0.1, loss=0.5, range_m=1.0, rng=rng)
    lengths = np.where(np.arange(m) % 3 == 0, 2.0, 0.5)
    up = links.report(np.ones(m), lengths)
    position, velocity, _ = links.broadcast(np.ones((m, 2)), np.full((m, 2), 2.0), lengths)
    u_up, u_down = check.random(m), check.random(m)
    assert up.tolist() == ((u_up >= 0.5) & (lengths <= 1.0)).astype(float).tolist()
    down = ((u_down >= 0.5) & (lengths <= 1.0)).astype(float)
    assert position.tolist() == np.column_stack([down, down]).tolist()
    assert velocity.tolist() == np.column_stack([2 * down, 2 * down]).tolist()
    assert not links.age_s.any()                      # nothing arrived yet is aged from t = 0
    assert not np.array_equal(u_up >= 0.5, u_down >= 0.5)      # the two draws are told apart
    # a second step: a link that loses it holds the first step's value (or the initial one), 0.1 s old
    links.report(np.full(m, 3.0), lengths)
    position, _, age = links.broadcast(np.full((m, 2), 3.0), np.full((m, 2), 4.0), lengths)
    check.random(m)
    now = (check.random(m) >= 0.5) & (lengths <= 1.0)
    assert position[:, 0].tolist() == np.where(now, 3.0, down).tolist()
    assert age == pytest.approx(np.where(now, 0.0, 0.1))
    assert _same_state(rng, check)


def test_perfect_links_hand_on_float_reports_and_references_at_once():
    links = Links(np.zeros((2, 2)), np.zeros((2, 2)), dt=0.1)
    got = links.report([1, 2])
    assert got.tolist() == [1.0, 2.0] and got.dtype == float
    position, velocity, age = links.broadcast(np.array([[1.0, 2.0], [3.0, 4.0]]), np.array([[5.0, 6.0], [7.0, 8.0]]))
    assert position.tolist() == [[1.0, 2.0], [3.0, 4.0]] and velocity.tolist() == [[5.0, 6.0], [7.0, 8.0]]
    assert not age.any() and links.reference_position.tolist() == [[1.0, 2.0], [3.0, 4.0]]
