"""The batched backend's own parts, fast: each copy's sensor noise is the draws the unbatched run's
``Sensing.measure`` makes from that copy's generator (position only, heading only, both: a zero
noise draws nothing, so the next draws stay in step), the world-frame velocity, and reset's mask
given as zeros and ones."""

import numpy as np
import pytest

from testbed.envs.batched import BatchedKinematic
from testbed.realism.estimators import Sensing
from testbed.worlds.robot import RobotStates


@pytest.mark.parametrize("position, heading", [(0.02, 0.0), (0.0, 0.03), (0.02, 0.03), (0.0, 0.0)],
                         ids=["position", "heading", "both", "none"])
def test_each_copys_noise_is_the_unbatched_sensings_draws_from_its_own_generator(position, heading):
    overrides = {"duration": 2.0, "sensing.position_noise": position, "sensing.heading_noise": heading}
    batch = BatchedKinematic("paper_fig2", 3, overrides=overrides, seeds=[4, 9, 4])
    sensing = Sensing(position, heading)
    rngs = [np.random.default_rng(s) for s in (4, 9, 4)]
    for _ in range(3):   # three steps: a draw too many or too few puts the later ones out of step
        step = batch.step()
        for b, rng in enumerate(rngs):
            truth = RobotStates(step.pose[b], step.velocity[b], np.zeros(3))
            assert np.array_equal(step.measured_pose[b], sensing.measure(truth, rng).pose)
    moved = step.measured_pose - step.pose
    assert (np.abs(moved[..., :2]).max() > 0) == (position > 0) and (np.abs(moved[..., 2]).max() > 0) == (heading > 0)
    assert np.array_equal(step.measured_pose[0], step.measured_pose[2])       # the same seed, the same noise


def test_velocity_is_each_robots_speed_along_its_heading_in_the_world_frame():
    batch = BatchedKinematic("paper_fig2", 2, overrides={"duration": 2.0})
    batch.pose[..., 2] = [[0.0, 0.5 * np.pi, np.pi], [0.25 * np.pi, -0.5 * np.pi, 0.0]]
    batch.v[:] = [[0.5, 0.2, 0.1], [1.0, 0.3, 0.0]]
    velocity = batch.velocity()
    assert velocity.shape == (2, 3, 2)
    np.testing.assert_allclose(velocity, [[[0.5, 0], [0, 0.2], [-0.1, 0]], [[np.sqrt(0.5), np.sqrt(0.5)], [0, -0.3], [0, 0]]],
                               atol=1e-15)


def test_reset_reads_zeros_and_ones_as_a_mask_and_reseeds_the_copies_it_restarts():
    batch = BatchedKinematic("paper_fig2", 3, overrides={"duration": 2.0, "sensing.position_noise": 0.01})
    start = batch.pose.copy()
    for _ in range(10):
        batch.step()
    moved = batch.pose.copy()
    batch.reset([0, 1, 0], seeds=[11])
    assert np.array_equal(batch.pose[1], start[1]) and batch.steps.tolist() == [10, 0, 10]
    assert np.array_equal(batch.pose[[0, 2]], moved[[0, 2]])
    assert batch.seeds.tolist() == [batch.scenario.seed, 11, batch.scenario.seed + 2]
    assert batch.v[1].tolist() == [0.0] * 3 and batch.omega[1].tolist() == [0.0] * 3 and batch.v[0].any()
    fresh = BatchedKinematic("paper_fig2", 3, overrides={"duration": 2.0, "sensing.position_noise": 0.01},
                             seeds=[0, 11, 0])
    assert np.array_equal(batch.step().measured_pose[1], fresh.step().measured_pose[1])


@pytest.mark.parametrize("exact", [False, True], ids=["sqrt", "hypot"])
def test_the_shape_error_of_each_copy_is_the_logs_for_the_same_positions(exact):
    from testbed.log import derived_columns

    batch = BatchedKinematic("paper_fig2", 4, overrides={"duration": 2.0})
    positions = np.random.default_rng(2).uniform(-2.0, 2.0, (4, 3, 2))
    expected = derived_columns(positions, batch.setup)["shape_error"]
    assert expected.min() > 0.1
    np.testing.assert_allclose(batch.shape_error(positions, exact=exact), expected, rtol=1e-12)


def test_a_formation_without_pair_terms_has_no_shape_error():
    batch = BatchedKinematic("paper_fig2", 2, overrides={"duration": 2.0, "formation.pair_weight": 0.0})
    assert batch.shape_error(np.random.default_rng(0).uniform(-1, 1, (2, 3, 2))).tolist() == [0.0, 0.0]


def test_the_nominal_command_is_the_trackers_output_saturated_with_its_other_fields():
    """What a step reports as the tracker's command: its (v, ω) saturated to the limits, and its ρ, Δφ
    and reference heading as the tracker gave them (the robots start turned off the path, so Δφ is not 0);
    without a command function the applied command is that one."""
    import copy

    from controllers.batched import saturate

    batch = BatchedKinematic("paper_fig2", 2, overrides={"duration": 2.0})
    batch.pose[..., 2] = [[0.5, -0.4, 0.2], [1.0, 0.0, -0.8]]
    tracker = copy.deepcopy(batch.tracker)          # the same state the step's tracker starts from
    step = batch.step()
    raw = tracker.command(step.measured_pose, step.velocity, step.reference.position, step.reference.velocity)
    v, omega = saturate(raw.v, raw.omega, *batch.limits)
    assert np.abs(raw.delta_phi).max() > 0.1 and np.abs(raw.heading_ref).max() > 0.0
    for name, expected in (("v", v), ("omega", omega), ("rho", raw.rho), ("delta_phi", raw.delta_phi),
                           ("heading_ref", raw.heading_ref), ("avoidance", raw.avoidance)):
        assert np.array_equal(getattr(step.nominal, name), expected), name
        assert np.array_equal(getattr(step.command, name), expected), name


def test_a_replaced_command_is_applied_as_floats_with_the_trackers_other_fields():
    batch = BatchedKinematic("paper_fig2", 2, overrides={"duration": 2.0})
    batch.pose[..., 2] = [[0.5, -0.4, 0.2], [1.0, 0.0, -0.8]]
    step = batch.step(lambda nominal: (np.ones((2, 3), dtype=int), np.zeros((2, 3), dtype=int)))
    assert step.command.v.dtype == float and step.command.omega.dtype == float
    assert step.command.v.tolist() == [[1.0] * 3] * 2 and np.array_equal(batch.v, step.command.v)
    for name in ("rho", "delta_phi", "heading_ref", "avoidance"):
        assert getattr(step.command, name) is getattr(step.nominal, name), name


def test_a_nan_turn_rate_in_one_copy_leaves_that_copys_plant_as_it_was_and_the_others_go_on():
    batch = BatchedKinematic("paper_fig2", 3, overrides={"duration": 2.0})
    for _ in range(3):
        batch.step()
    pose, v, omega = batch.pose.copy(), batch.v.copy(), batch.omega.copy()

    def nan_turn(nominal):
        turn = nominal.omega.copy()
        turn[1, 2] = np.nan
        return nominal.v, turn

    step = batch.step(nan_turn)
    assert step.diverged.tolist() == [False, True, False]
    assert np.array_equal(batch.pose[1], pose[1]) and np.array_equal(batch.v[1], v[1])
    assert np.array_equal(batch.omega[1], omega[1]) and np.isfinite(batch.omega).all()
    assert not np.array_equal(batch.pose[[0, 2]], pose[[0, 2]])
