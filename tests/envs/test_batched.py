"""The batched kinematic backend: each of B environments is its own unbatched run.

The batched coordinator, tracker and unicycle step are the unbatched formulas applied to
(B, m, ...) arrays; F's sums are grouped differently, so equality is to 1e-12, not bit for bit.
"""

import numpy as np
import pytest

import controllers as C
from controllers.batched import BatchedFormation
from controllers.batched import descend as batched_descend
from testbed.envs.batched import BatchedKinematic
from testbed.runner import run
from testbed.scenario import load_scenario

# what the unbatched log holds per step, and where the batched step keeps it
COLUMNS = {
    "pose": lambda s: s.pose, "reference": lambda s: s.reference.position, "rho": lambda s: s.nominal.rho,
    "v": lambda s: s.command.v, "omega": lambda s: s.command.omega, "s0": lambda s: s.reference.s0,
    "leader": lambda s: s.reference.leader, "formation_value": lambda s: s.reference.formation_value,
    "t": lambda s: s.t,
}


def batched_logs(batch: BatchedKinematic):
    """Step every environment until each has ended; per environment its log columns and step count."""
    rows = {key: [] for key in COLUMNS}
    ended_after = np.zeros(batch.num_envs, dtype=int)
    while not ended_after.all():
        step = batch.step()
        for key, get in COLUMNS.items():
            rows[key].append(np.array(get(step)))
        ended = (step.completed | step.truncated) & (ended_after == 0)
        ended_after[ended] = len(rows["t"])
    stacked = {key: np.stack(value, axis=1) for key, value in rows.items()}   # (B, T, ...)
    return stacked, ended_after


def assert_each_env_is_its_unbatched_run(batch, name, overrides, per_env=lambda b: {}):
    logs, ended_after = batched_logs(batch)
    for b in range(batch.num_envs):
        scenario = load_scenario(name, overrides={**overrides, **per_env(b)}, backend="kinematic",
                                 seed=int(batch.seeds[b]))
        result = run(scenario=scenario)
        steps = len(result.log["t"])
        assert ended_after[b] == steps, f"env {b} ended after {ended_after[b]} steps, its run after {steps}"
        for key in COLUMNS:
            np.testing.assert_allclose(logs[key][b, :steps], result.log[key], rtol=0, atol=1e-12, err_msg=f"{key}, env {b}")
    return ended_after


@pytest.mark.slow
def test_batched_envs_with_their_own_sensor_noise_equal_their_unbatched_runs():
    overrides = {"duration": 12.0, "sensing.position_noise": 0.01, "sensing.heading_noise": 0.02}
    batch = BatchedKinematic("paper_fig2", 4, overrides=overrides, seeds=[3, 4, 11, 4])
    logs, _ = batched_logs(BatchedKinematic("paper_fig2", 4, overrides=overrides, seeds=[3, 4, 11, 4]))
    # the noise is each environment's own: equal seeds give equal runs, different ones differ
    assert np.array_equal(logs["pose"][1], logs["pose"][3])
    assert not np.allclose(logs["pose"][0], logs["pose"][1])
    assert_each_env_is_its_unbatched_run(batch, "paper_fig2", overrides)


@pytest.mark.slow
def test_batched_envs_with_their_own_gains_on_a_turning_path_frame_equal_their_unbatched_runs():
    """Per-environment γ, k; the path frame (R(θ0) turns the formation) on an arc; avoidance."""
    overrides = {"duration": 16.0, "formation.frame": "path", "path.type": "arc",
                 "obstacles": [{"at": [1.414, -1.414], "radius": 0.2}]}
    gamma, k = np.array([1.5, 2.0, 3.0]), np.array([2.0, 3.0, 4.0])
    batch = BatchedKinematic("paper_fig2", 3, overrides=overrides, gamma=gamma, k=k)
    assert_each_env_is_its_unbatched_run(batch, "paper_fig2", overrides,
                                         lambda b: {"tracker.gamma": float(gamma[b]), "tracker.k": float(k[b])})


@pytest.mark.slow
def test_batched_run_completes_at_the_step_its_unbatched_run_completes():
    overrides = {"path.points": [[-2, 0], [1, 0]], "obstacles": [], "duration": 30.0}
    gamma = np.array([2.0, 3.0])
    batch = BatchedKinematic("paper_fig2", 2, overrides=overrides, gamma=gamma)
    ended_after = assert_each_env_is_its_unbatched_run(batch, "paper_fig2", overrides,
                                                       lambda b: {"tracker.gamma": float(gamma[b])})
    assert (ended_after < batch.max_steps).all()   # completed, not cut off by the duration
    assert ended_after[0] != ended_after[1]        # each at its own step


def test_reset_restarts_chosen_envs_from_the_start_state():
    batch = BatchedKinematic("paper_fig2", 3, overrides={"duration": 5.0})
    first = [batch.step().pose.copy() for _ in range(30)]
    batch.reset([True, False, True])
    again = [batch.step().pose.copy() for _ in range(30)]
    for a, b in zip(first, again):
        assert np.array_equal(a[0], b[0]) and np.array_equal(a[2], b[2])
    # env 1 went on from step 30 exactly as a batch that was never reset
    untouched = BatchedKinematic("paper_fig2", 3, overrides={"duration": 5.0})
    straight_on = [untouched.step().pose.copy() for _ in range(60)][30:]
    for a, b in zip(straight_on, again):
        assert np.array_equal(a[1], b[1])
    assert not np.array_equal(first[0][1], again[0][1])


def test_the_coordinators_reset_reads_zeros_and_ones_as_a_mask():
    """BatchedCoordinator.reset([1, 0, 1]) is reset([True, False, True]), not the index list [1, 0, 1]."""
    from controllers.batched import BatchedCoordinator

    rho = np.full((3, 3), 0.05) * np.arange(1, 4)[:, None]

    def advanced(steps=5):
        coordinator = C.Coordinator(C.regular_polygon(3, 1.0), C.straight([0, 0], [5, 0]))
        coordinator.offsets = coordinator.offsets + 0.1 * np.arange(6).reshape(3, 2)
        batch = BatchedCoordinator(coordinator, 3)
        for _ in range(steps):
            batch.advance(batch.reference(rho), 0.1)
        return batch

    a, b = advanced(), advanced()
    a.reset([True, False, True])
    b.reset([1, 0, 1])
    np.testing.assert_array_equal(a.s0, b.s0)
    np.testing.assert_array_equal(a.offsets, b.offsets)
    np.testing.assert_array_equal(a.formation_value, b.formation_value)
    assert a.s0[0] == a.s0[2] == 0.0 < a.s0[1]
    # a reset copy then moves on exactly as a fresh one: its whole state (F, ∇F, curvature) was restored
    a.advance(a.reference(rho), 0.1)
    fresh = advanced(steps=1)
    for k in (0, 2):
        np.testing.assert_array_equal(a.offsets[k], fresh.offsets[k])
        np.testing.assert_array_equal(a.s0[k], fresh.s0[k])


@pytest.mark.parametrize("formation", [
    C.grid(3, 4, 0.8),
    C.rigid_body([[0, 1], [1, 2], [0, 2]], [1.0, 1.2, 0.9], [0.6, 0.7, 0.5]),
    C.absolute_position([[0, 0], [1, 0], [0, 1]]),
    C.polygon_chain([1.0, 0.8], [0.9, 1.1], [0.2, 0.1]),
])
def test_batched_formation_evaluation_equals_the_formation_s_own(formation):
    rng = np.random.default_rng(1)
    x = rng.normal(0.0, 1.0, size=(5, formation.num_robots, 2))
    batched = BatchedFormation(formation).evaluate(x)
    for b in range(len(x)):
        ev = formation.evaluate(x[b])
        scale = max(1.0, abs(ev.value))
        assert abs(batched.value[b] - ev.value) <= 1e-12 * scale
        np.testing.assert_allclose(batched.gradient[b], ev.gradient, rtol=1e-12, atol=1e-12 * scale)
        np.testing.assert_allclose(batched.curvature[b], ev.curvature, rtol=1e-12)


def test_batched_descent_takes_each_env_s_own_substeps():
    """The substep count is data dependent: per-environment masks give each its unbatched count."""
    formation = C.grid(2, 3, 1.0)
    rng = np.random.default_rng(2)
    x = formation.offsets + rng.normal(0.0, [[[0.0]], [[0.05]], [[0.4]], [[1.5]]], size=(4, 6, 2))
    s_dot = rng.uniform(0.5, 4.0, size=(4, 6))
    batched = BatchedFormation(formation)
    out, ev, substeps = batched_descend(batched, x, s_dot, 0.05, batched.evaluate(x))
    assert len(set(substeps.tolist())) > 1   # the environments do need different counts
    for b in range(len(x)):
        x_b, ev_b, n_b = C.descend(formation, x[b], s_dot[b], 0.05)
        assert substeps[b] == n_b
        np.testing.assert_allclose(out[b], x_b, rtol=0, atol=1e-12)
        assert abs(ev.value[b] - ev_b.value) <= 1e-12 * max(1.0, ev_b.value)


def test_batched_backend_refuses_controllers_it_does_not_batch():
    with pytest.raises(ValueError, match="tracker.type: the batched backend runs the paper's"):
        BatchedKinematic("paper_fig2", 2, overrides={"tracker": {"type": "kanayama"}})


def test_the_batched_descent_stops_where_the_unbatched_one_does_at_a_constrained_minimum():
    """The regression case of test_coordinator (one robot's ṡ ~ 0, F > 0 at the others' minimum),
    copied into a batch beside an ordinary copy: each copy stops within a few hundred substeps
    where its unbatched descent stops. (How many substeps it takes at the minimum depends on
    rounding noise, which the batched F, summed in another order, does not share bit for bit.)"""
    from controllers.coordinator import descend

    f = C.FormationConstraint(
        2, edges=[[0, 1]], edge_weight=[1 / 3], edge_sq_length=[2.4683942830863255],
        leader_weight=[2.9168300362560915, 0.8372430097641894], leader_sq_distance=[1.9773769089477162, 1.7526692986123389],
        anchor_weight=[2.2304499610970945, 0.013282029954217792],
        anchor=[[1e-300, 2.596346618651488], [1.917866460977864, 2.0236935178875513]])
    x = np.array([[[-1.5, 1.274446757139143e-279], [-1.8629288653157072, 6.029729942567503e-257]],
                  [[0.3, 0.2], [-0.4, 1.0]]])
    s_dot = np.array([[2.74662829903286, 5e-324], [1.0, 0.5]])
    batched = BatchedFormation(f)
    out, ev, steps = batched_descend(batched, x, s_dot, 1.8407271185183423, batched.evaluate(x))
    for b in range(2):
        one, one_ev, one_steps = descend(f, x[b], s_dot[b], 1.8407271185183423)
        assert steps[b] <= 1000 and one_steps <= 1000
        np.testing.assert_allclose(out[b], one, rtol=0, atol=1e-9)


@pytest.mark.slow
def test_batched_envs_under_the_waiting_rule_equal_their_unbatched_runs():
    """coordinator.hold_error: each copy holds on its own noisy ρ (the noise trips the rule now and
    then) with the unbatched hysteresis, and steps as its unbatched run."""
    overrides = {"duration": 10.0, "sensing.position_noise": 0.02, "coordinator.hold_error": 0.05}
    batch = BatchedKinematic("paper_fig2", 3, overrides=overrides, seeds=[1, 2, 3])
    holding = []
    batch_for_holds = BatchedKinematic("paper_fig2", 3, overrides=overrides, seeds=[1, 2, 3])
    for _ in range(batch_for_holds.max_steps):
        step = batch_for_holds.step()
        holding.append(step.reference.holding)
        assert not step.reference.s0_dot[step.reference.holding].any()
    holding = np.array(holding)
    assert 0.02 < holding.mean() < 0.98 and (holding[:, 0] != holding[:, 1]).any()   # holds come and go, per copy
    assert_each_env_is_its_unbatched_run(batch, "paper_fig2", overrides)
