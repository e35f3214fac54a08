"""The EKF beats raw noisy fixes and survives a dropout; the channel delays, drops and holds."""

import numpy as np
import pytest

from controllers.communication import Channel, Links
from controllers.estimation import PoseEKF

DT = 1.0 / 48
FIX_NOISE = 0.05


def unicycle_step(pose, v, omega, dt):
    """Exact arc over dt (the chord form), the plant the filter is not told about."""
    half = 0.5 * omega * dt
    chord = v * dt * np.where(half == 0, 1.0, np.sin(half) / np.where(half == 0, 1.0, half))
    mid = pose[:, 2] + half
    return np.column_stack([pose[:, 0] + chord * np.cos(mid), pose[:, 1] + chord * np.sin(mid), pose[:, 2] + 2 * half])


def _drive(seconds, *, fix_rate_hz=5.0, dropout=None, seed=1):
    """Three robots on arcs; returns (truth (T, m, 3), ekf estimate, noisy-model measurement)."""
    rng = np.random.default_rng(seed)
    pose = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.5], [0.0, 1.0, -0.5]])
    v = np.array([0.3, 0.4, 0.2])
    omega = np.array([0.2, -0.3, 0.0])
    ekf = PoseEKF(pose, speed_noise=0.03, gyro_noise=0.02, fix_position_std=FIX_NOISE, fix_heading_std=0.05)
    every = int(round(1.0 / (fix_rate_hz * DT)))
    truth, estimate, noisy = [], [], []
    for k in range(int(seconds / DT)):
        t = k * DT
        pose = unicycle_step(pose, v, omega, DT)
        odometry = v * (1.0 + rng.normal(0.0, 0.03, 3))
        gyro = omega + rng.normal(0.0, 0.02, 3)
        ekf.predict(odometry, gyro, DT)
        if k % every == 0 and not (dropout and dropout[0] <= t < dropout[1]):
            fix = pose.copy()
            fix[:, :2] += rng.normal(0.0, FIX_NOISE, (3, 2))
            fix[:, 2] += rng.normal(0.0, 0.05, 3)
            ekf.update(fix)
        truth.append(pose.copy())
        estimate.append(ekf.pose.copy())
        noisy.append(pose[:, :2] + rng.normal(0.0, FIX_NOISE, (3, 2)))
    return np.array(truth), np.array(estimate), np.array(noisy)


def test_ekf_with_5hz_fixes_beats_the_noisy_model_at_the_same_noise():
    truth, estimate, noisy = _drive(20.0)
    ekf_error = np.hypot(*(estimate[..., :2] - truth[..., :2]).transpose(2, 0, 1))
    noisy_error = np.hypot(*(noisy - truth[..., :2]).transpose(2, 0, 1))
    # a Gaussian position error of σ per axis has mean norm σ √(π/2) ≈ 0.063 m here
    assert noisy_error.mean() == pytest.approx(FIX_NOISE * np.sqrt(np.pi / 2), rel=0.05)
    assert ekf_error.mean() < 0.3 * noisy_error.mean()


def test_ekf_stays_bounded_through_a_2s_dropout_and_recovers():
    truth, estimate, _ = _drive(12.0, dropout=(5.0, 7.0))
    error = np.hypot(*(estimate[..., :2] - truth[..., :2]).transpose(2, 0, 1)).max(axis=1)
    t = np.arange(len(error)) * DT
    during = error[(t >= 5.0) & (t < 7.0)]
    # dead reckoning for 2 s at ≤ 0.4 m/s with 3 % speed noise drifts a few cm, not more
    assert during.max() < 0.15
    assert error[(t >= 9.0)].mean() < 0.05          # fixes are back: the drift is corrected


def test_ekf_covariance_grows_without_fixes_and_shrinks_with_one():
    ekf = PoseEKF(np.zeros((2, 3)), fix_position_std=0.05)
    before = ekf.position_std.copy()
    for _ in range(48):
        ekf.predict(np.array([0.3, 0.3]), np.array([0.1, 0.1]), DT)
    grown = ekf.position_std.copy()
    assert (grown > before).all()
    ekf.update(np.zeros((2, 3)), arrived=np.array([True, False]))
    assert ekf.position_std[0] < grown[0] and ekf.position_std[1] == grown[1]
    assert np.allclose(ekf.covariance, np.swapaxes(ekf.covariance, 1, 2))


def test_perfect_channel_is_the_identity_bitwise():
    rng = np.random.default_rng(0)
    ch = Channel(np.zeros((3, 2)), dt=DT, rng=rng)
    state = rng.bit_generator.state
    for _ in range(20):
        values = rng.normal(size=(3, 2))
        got, age = ch.transmit(values)
        assert got is values and (age == 0).all()
    # it drew nothing from the run's generator beyond the test's own draws
    check = np.random.default_rng(0)
    check.bit_generator.state = state
    for _ in range(20):
        check.normal(size=(3, 2))
    assert check.bit_generator.state == rng.bit_generator.state


def test_delay_gives_exactly_the_values_sent_that_many_steps_before():
    delay = 5
    ch = Channel(np.full((2, 2), -1.0), dt=DT, delay_steps=delay)
    sent = [np.full((2, 2), float(k)) for k in range(30)]
    for k, values in enumerate(sent):
        got, age = ch.transmit(values)
        if k < delay:
            assert (got == -1.0).all() and np.allclose(age, k * DT)
        else:
            assert (got == sent[k - delay]).all() and np.allclose(age, delay * DT)


@pytest.mark.parametrize("model", ["bernoulli", "gilbert_elliott"])
def test_loss_rate_and_burst_length_are_the_ones_asked_for(model):
    rng = np.random.default_rng(3)
    ch = Channel(np.zeros(4), dt=DT, loss=0.2, model=model, burst=5.0, rng=rng)
    arrived = []
    for k in range(20000):
        _, age = ch.transmit(np.full(4, float(k)))
        arrived.append(age == 0)
    lost = ~np.array(arrived)
    assert lost.mean() == pytest.approx(0.2, abs=0.02)
    runs = []
    for col in lost.T:   # mean length of the runs of losses
        edges = np.flatnonzero(np.diff(np.concatenate([[0], col.astype(int), [0]])))
        runs.extend(edges[1::2] - edges[::2])
    expected = 5.0 if model == "gilbert_elliott" else 1.0 / (1.0 - 0.2)
    assert np.mean(runs) == pytest.approx(expected, rel=0.1)


def test_receiver_holds_the_last_value_and_ages_it_when_out_of_range():
    ch = Channel(np.zeros(2), dt=DT, range_m=3.0)
    ch.transmit(np.array([1.0, 1.0]), link_length_m=np.array([1.0, 1.0]))
    got, age = ch.transmit(np.array([2.0, 2.0]), link_length_m=np.array([1.0, 4.0]))
    assert got.tolist() == [2.0, 1.0] and np.allclose(age, [0.0, DT])


@pytest.mark.parametrize("kwargs, message", [
    (dict(model="markov"), r"^model must be one of \('bernoulli', 'gilbert_elliott'\), got 'markov'$"),
    (dict(delay_steps=-1), r"^delay_steps must be a whole number ≥ 0, got -1$"),
    (dict(delay_steps=2.5), r"^delay_steps must be a whole number ≥ 0, got 2\.5$"),
    (dict(loss=1.0, rng=np.random.default_rng(0)), r"^loss must be in \[0, 1\), got 1\.0$"),
    (dict(burst=0.5), r"^burst must be ≥ 1 message, got 0\.5$"),
    (dict(loss=0.1), r"^a lossy channel needs the run's random generator$"),
], ids=["model", "negative_delay", "fractional_delay", "loss_one", "short_burst", "no_generator"])
def test_the_channel_refusals_state_the_limit_and_the_value_given(kwargs, message):
    with pytest.raises(ValueError, match=message):
        Channel(np.zeros(2), dt=0.1, **kwargs)


def _lost_steps(channel, steps):
    """(steps, m) True where this step's message did not arrive (delay 0: it arrives at once or never)."""
    lost = []
    for k in range(steps):
        received, age = channel.transmit(np.full(channel.num_links, float(k)))
        lost.append(received != k)
        assert np.array_equal(age > 0, received != k)
    return np.array(lost)


def test_the_gilbert_elliott_default_burst_is_one_message_so_no_two_losses_in_a_row():
    """burst = 1: the bad state is left with probability 1/burst = 1 after each lost message.

    With loss 0.4 the good → bad probability is 0.4 / (1 · 0.6) = 2/3, so losses are frequent;
    a burst of 2 (stay bad with 1/2) gives back-to-back losses in the same draws.
    """
    channel = Channel(np.zeros(6), dt=0.1, loss=0.4, model="gilbert_elliott", rng=np.random.default_rng(5))
    assert channel.burst == 1.0
    lost = _lost_steps(channel, 300)
    assert lost.mean() == pytest.approx(0.4, abs=0.05)     # 1800 messages: σ ≈ 0.012
    assert not (lost[1:] & lost[:-1]).any()
    longer = Channel(np.zeros(6), dt=0.1, loss=0.4, model="gilbert_elliott", burst=2.0,
                     rng=np.random.default_rng(5))
    lost = _lost_steps(longer, 300)
    assert (lost[1:] & lost[:-1]).any()


def test_reports_from_robots_out_of_range_do_not_reach_the_coordinator_on_a_lossless_link():
    """The range cut-off applies to the ρ_i going up as to the references coming down."""
    links = Links(np.zeros((3, 2)), np.zeros((3, 2)), dt=0.1, range_m=1.0)
    lengths = np.array([0.5, 1.0, 1.5])
    assert links.report([4.0, 5.0, 6.0], lengths).tolist() == [4.0, 5.0, 0.0]
    assert links.report([7.0, 8.0, 9.0], lengths).tolist() == [7.0, 8.0, 0.0]
    assert links.up.delivered_total == 4 and links.up.sent_total == 6
    assert links.report([1.0, 2.0, 3.0]).tolist() == [1.0, 2.0, 3.0]     # no lengths: no cut-off
