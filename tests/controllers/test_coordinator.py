"""The coordination layer of §II: Theorem II.1, Corollary II.1, integration, frames."""

import numpy as np
import pytest

import controllers as C
from controllers.coordinator import descend
from testbed.loop import Simulation
from testbed.worlds import IdealWorld, KinematicWorld

DT = 1 / 48


def run(formation, path, world_cls, *, offsets=None, start_pose=None, seconds, tracker=None, world_wrapper=None,
        dt=DT, **coordinator):
    coord = C.Coordinator(formation, path, initial_offsets=offsets, **coordinator)
    if start_pose is None:
        refs = coord.positions()
        start_pose = np.column_stack([refs, np.full(len(refs), float(path.heading(0.0)))])
    world = world_cls(start_pose, dt)
    if world_wrapper is not None:
        world = world_wrapper(world)
    sim = Simulation(world, coord, tracker or C.Tracker(gamma=2.0, k=3.0, epsilon=0.05), np.random.default_rng(0))
    steps = [sim.step() for _ in range(int(round(seconds / dt)))]
    return coord, steps


SHAPES = [("paper triangle", C.paper_triangle()), ("square", C.regular_polygon(4, 1.0)),
          ("pentagon", C.regular_polygon(5, 1.0))]


@pytest.mark.slow
@pytest.mark.parametrize("name,formation", SHAPES, ids=[n for n, _ in SHAPES])
def test_theorem_ii1_formation_error_decreases_to_zero_under_perfect_tracking(name, formation):
    for seed in range(4):
        rng = np.random.default_rng(seed)
        start = rng.uniform(-1.0, 1.0, size=(formation.num_robots, 2))
        coord, steps = run(formation, C.straight([0, 0], [50, 0]), IdealWorld, offsets=start, seconds=20.0)
        F = np.array([s.reference.formation_value for s in steps] + [coord.formation_value])
        assert np.all(np.diff(F) <= 1e-12 * F[:-1]), "F increased"
        assert F[0] > 1e-2 and F[-1] <= 1e-8
        assert formation.shape_error(coord.offsets) <= 1e-3
        rho = np.array([s.rho for s in steps])
        assert rho.max() <= 1e-12          # the ideal world really tracks perfectly


def test_f_is_non_increasing_for_any_control_step_even_when_stiff():
    """A 5×5 grid with c = 20 is far too stiff for one Euler step of 0.5 s; the substeps keep F monotone."""
    formation = C.grid(5, 5, 1.0)
    rng = np.random.default_rng(3)
    start = formation.offsets + rng.normal(0, 0.3, size=formation.offsets.shape)
    coord = C.Coordinator(formation, C.straight([0, 0], [10, 0]), initial_offsets=start, c=20.0)
    F = [coord.formation_value]
    for _ in range(40):
        coord.advance(np.zeros(25), 0.5)
        F.append(coord.formation_value)
    F = np.array(F)
    assert coord.substeps_last > 1 or F[-1] <= formation.rounding_floor
    assert np.all(np.diff(F) <= 0.0)
    assert F[-1] <= 1e-8


def test_substeps_follow_the_flow_whatever_the_control_step():
    """One 0.5 s call and 500 calls of 1 ms land on (nearly) the same virtual vehicles."""
    formation = C.regular_polygon(4, 1.0)
    start = formation.offsets + np.random.default_rng(4).normal(0, 0.2, size=(4, 2))
    coarse = C.Coordinator(formation, C.straight([0, 0], [10, 0]), initial_offsets=start)
    fine = C.Coordinator(formation, C.straight([0, 0], [10, 0]), initial_offsets=start)
    coarse.advance(np.zeros(4), 0.5)
    for _ in range(500):
        fine.advance(np.zeros(4), 0.001)
    assert np.max(np.abs(coarse.offsets - fine.offsets)) <= 0.02


def test_corollary_ii1_kinematic_world_converges_with_bounded_tracking_error():
    formation = C.paper_triangle()
    rng = np.random.default_rng(11)
    start_offsets = formation.offsets + rng.normal(0, 0.3, size=(3, 2))
    start_pose = np.column_stack([start_offsets + rng.normal(0, 0.2, size=(3, 2)), rng.uniform(-1.0, 1.0, 3)])
    gamma, k, c, c0 = 2.0, 3.0, 1.0, 0.2
    tracker = C.Tracker(gamma=gamma, k=k, epsilon=0.05)
    coord, steps = run(formation, C.straight([0, 0], [100, 0]), KinematicWorld, offsets=start_offsets,
                       start_pose=start_pose, seconds=40.0, c=c, c0=c0, tracker=tracker)
    F = np.array([s.reference.formation_value for s in steps])
    rho = np.array([s.rho for s in steps])
    assert F[-1] <= 1e-8 < F[0]
    # Theorem III.1's bound, from its proof: ρ(t) ≤ e^{γ(Δφ0²/k − t)} ρ(0) + (cK + c0)/γ · e^{γ Δφ0²/k},
    # K = max ‖∂p̃/∂s‖ = max ‖∇_i F‖ along the run.
    t = np.array([s.t for s in steps])
    first = steps[0]
    dphi0 = np.abs(tracker.command(first.measured.pose, first.measured.velocity, first.reference.position,
                                   first.reference.velocity).delta_phi)
    K = max(np.linalg.norm(C.Coordinator(formation, C.straight([0, 0], [1, 0]), initial_offsets=start_offsets)
                           .reference(np.zeros(3)).velocity, axis=1).max(), 1e-9)
    K = max(K, max(np.abs(s.reference.velocity - s.reference.leader_velocity).max() / c for s in steps))
    bound = np.exp(gamma * (dphi0**2 / k - t[:, None])) * rho[0] + (c * K + c0) / gamma * np.exp(gamma * dphi0**2 / k)
    assert np.all(rho <= bound)
    assert rho[-200:].max() <= 0.2      # and in practice the lag settles near c0/γ = 0.1 m


class HoldRobot:
    """Wraps a world and keeps one robot still whatever it is commanded (a stuck robot)."""

    def __init__(self, world, index):
        self._world, self._index = world, index
        self.num_robots, self.control_dt = world.num_robots, world.control_dt

    def actuate(self, v, omega, target):
        v, omega = v.copy(), omega.copy()
        v[self._index] = omega[self._index] = 0.0
        self._world.actuate(v, omega, target)

    def __getattr__(self, name):
        return getattr(self._world, name)


@pytest.mark.slow
def test_corollary_ii1_a_robot_held_still_makes_the_leader_stall():
    """ṡ0 = c0 e^{−α0 ρa}: with ρa ≈ s0 once a robot stays behind, s0 ≈ ln(1 + α0 c0 t)/α0 only grows
    logarithmically. With the defaults (c0 = 0.2 m/s, α0 = 1/m) its growth over 10 s drops below 1 % of the
    free-running growth (≈ 1.6 m: the robots' lag ρ slows even the free leader) once 10/(α0 t) < 1 %,
    i.e. after ≈ 700 s; we look at the window 890–900 s. (The kinematic world is exact for any dt, so
    a 10 Hz control step keeps this long run cheap.)"""
    formation = C.paper_triangle()
    path = C.straight([0, 0], [1000, 0])
    dt = 0.1
    held, held_steps = run(formation, path, KinematicWorld, seconds=900.0, dt=dt, world_wrapper=lambda w: HoldRobot(w, 0))
    free, free_steps = run(formation, path, KinematicWorld, seconds=900.0, dt=dt)
    window = int(round(10.0 / dt))
    held_growth = held.s0 - held_steps[-window].reference.s0
    free_growth = free.s0 - free_steps[-window].reference.s0
    assert free_growth >= 0.5 * 10.0 * 0.2     # free running: the leader lags only by the robots' ρ
    assert held_growth < 0.01 * free_growth


def test_leader_stops_at_the_end_of_its_path():
    coord, steps = run(C.paper_triangle(), C.straight([0, 0], [1, 0]), IdealWorld, seconds=10.0)
    assert coord.s0 == coord.path.length
    assert steps[-1].reference.s0_dot == 0.0
    assert np.allclose(coord.leader(), [1, 0])


@pytest.mark.parametrize("frame", ["translating", "path"])
def test_reference_velocity_is_the_time_derivative_of_the_references(frame):
    formation = C.regular_polygon(4, 0.8)
    path = C.polyline([[0, 0], [3, 0], [3, 3]], 1.0)
    start = formation.offsets + np.random.default_rng(2).normal(0, 0.2, size=(4, 2))
    coord = C.Coordinator(formation, path, initial_offsets=start, frame=frame, c0=0.3)
    rho = np.array([0.05, 0.1, 0.0, 0.2])
    h = 1e-5
    for _ in range(300):
        ref = coord.reference(rho)
        before = coord.positions()
        probe = C.Coordinator(formation, path, initial_offsets=coord.offsets, s0=coord.s0, frame=frame, c0=0.3)
        probe.advance(rho, h)
        assert np.allclose((probe.positions() - before) / h, ref.velocity, atol=1e-3)
        coord.advance(rho, 0.05)


def test_path_frame_turns_the_formation_with_the_path_tangent():
    formation = C.absolute_position([[0.0, 0.5], [0.0, -0.5], [-0.6, 0.0]])
    path = C.arc([0, 0], 2.0, -np.pi / 2, np.pi)
    coord = C.Coordinator(formation, path, frame="path", c0=0.5)
    for _ in range(100):
        coord.advance(np.zeros(3), 0.05)
        theta = float(path.heading(coord.s0))
        R = np.array([[np.cos(theta), -np.sin(theta)], [np.sin(theta), np.cos(theta)]])
        assert np.allclose(coord.positions(), coord.leader() + formation.anchor @ R.T)
    assert theta == pytest.approx(0.5 * 0.05 * 100 / 2.0, abs=1e-9)   # s0 / R: the arc starts heading +x


@pytest.mark.parametrize("frame", ["translating", "path"])
def test_advance_with_the_steps_reference_is_advance_from_the_errors(frame):
    """Reusing the rates of the reference the tracker was given changes nothing, bit for bit;
    a reference made for other errors is not reused, also where s0 stands still at the end."""
    formation = C.regular_polygon(4, 1.0)
    path = C.polyline([[0, 0], [1.5, 0], [1.5, 1.5]], 0.5)
    make = lambda: C.Coordinator(formation, path, frame=frame, c0=1.0, initial_offsets=formation.offsets * 1.2)
    plain, reused = make(), make()
    rng = np.random.default_rng(4)
    stale = None
    for k in range(400):   # the leader reaches the end of its path after about 250 steps
        rho = rng.uniform(0.0, 0.3, 4)
        extra = 0.1 * k % 0.3
        plain.advance(rho, 1 / 48, extra)
        reference = reused.reference(rho, extra)
        reused.advance(rho, 1 / 48, extra, reference=stale if k % 10 == 9 else reference)
        stale = reference
        assert plain.s0 == reused.s0
        assert np.array_equal(plain.offsets, reused.offsets)
    assert plain.at_end


def test_descent_with_a_robot_held_by_a_tiny_rate_stops_at_the_constrained_minimum():
    """Found by mutation testing (a Hypothesis example): robot 1's ṡ is 5e-324, so robot 0 descends
    to the minimum of F with robot 1 fixed, where F > 0 is far above F's rounding floor at 0.
    There a substep cannot decrease F beyond rounding; the descent used to halve its substep to
    ~1e-11 s and creep on by 10⁸ substeps (a hang). It must stop within a few hundred, at a
    point where F is no larger than where robot 0 started and the gradient on robot 0 is ~0."""
    f = C.FormationConstraint(
        2, edges=[[0, 1]], edge_weight=[1 / 3], edge_sq_length=[2.4683942830863255],
        leader_weight=[2.9168300362560915, 0.8372430097641894], leader_sq_distance=[1.9773769089477162, 1.7526692986123389],
        anchor_weight=[2.2304499610970945, 0.013282029954217792],
        anchor=[[1e-300, 2.596346618651488], [1.917866460977864, 2.0236935178875513]])
    x = np.array([[-1.5, 1.274446757139143e-279], [-1.8629288653157072, 6.029729942567503e-257]])
    s_dot = np.array([2.74662829903286, 5e-324])
    out, ev, steps = descend(f, x, s_dot, 1.8407271185183423)
    assert steps <= 1000
    assert ev.value <= f.value(x) and ev.value > 100 * f.rounding_floor
    np.testing.assert_array_equal(out[1], x[1])
    assert np.linalg.norm(ev.gradient[0]) < 1e-6 * np.linalg.norm(f.gradient(x)[0])


# -- the waiting rule (coordinator.hold_error, beyond the paper) ------------------------------------


def _held_coordinator(hold_error=0.1, **kwargs):
    return C.Coordinator(C.paper_triangle(), C.straight([0, 0], [10, 0]), hold_error=hold_error, **kwargs)


def test_without_hold_error_the_rates_are_the_papers_whatever_the_errors():
    coord = C.Coordinator(C.paper_triangle(), C.straight([0, 0], [10, 0]), c=0.7, c0=0.3, alpha0=2.0)
    rho = np.array([0.0, 5.0, 0.3])
    s_dot, s0_dot = coord.rates(rho, 0.2)
    assert np.array_equal(s_dot, 0.7 * np.exp(-rho)) and s0_dot == 0.3 * np.exp(-2.0 * 5.5)
    assert coord.reference(rho).holding is False


def test_a_robot_past_hold_error_holds_the_leader_and_the_virtual_vehicles():
    coord = _held_coordinator(c0=0.3, initial_offsets=0.9 * C.paper_triangle().offsets)   # off its shape: F descends
    s0, offsets = coord.s0, coord.offsets.copy()
    rho = np.array([0.02, 0.1 + 1e-9, 0.0])
    reference = coord.reference(rho)
    assert reference.holding and reference.s0_dot == 0.0 and not reference.s_dot.any()
    assert not np.abs(reference.velocity).any()             # the references stand still
    coord.advance(rho, DT, reference=reference)
    assert coord.holding and coord.s0 == s0 and np.array_equal(coord.offsets, offsets)
    # exactly at hold_error it does not hold: the rule is ρ_i > hold_error
    fresh = _held_coordinator()
    assert not fresh.reference(np.array([0.1, 0.1, 0.1])).holding


def test_the_hold_lasts_until_every_error_is_below_the_resume_fraction_of_hold_error():
    from controllers.coordinator import RESUME_FRACTION

    coord = _held_coordinator(0.1)
    coord.advance(np.array([0.0, 0.2, 0.0]), DT)
    assert coord.holding
    between = np.array([0.0, RESUME_FRACTION * 0.1, 0.05])    # below hold_error, not below the resume level
    coord.advance(between, DT)
    assert coord.holding and coord.s0 == 0.0
    below = np.array([0.0, 0.999 * RESUME_FRACTION * 0.1, 0.05])
    s_dot, s0_dot = coord.rates(below)
    assert np.array_equal(s_dot, np.exp(-below)) and s0_dot == 0.2 * np.exp(-below.sum())   # the paper's again
    coord.advance(below, DT)
    assert not coord.holding and coord.s0 > 0.0
    coord.advance(between, DT)                                 # released: only past hold_error holds again
    assert not coord.holding


@pytest.mark.parametrize("value", [0.0, -0.1, float("nan"), float("inf")])
def test_hold_error_must_be_a_positive_number(value):
    with pytest.raises(ValueError, match="hold_error"):
        _held_coordinator(value)


def test_a_stalled_robot_under_hold_error_stops_the_leader_within_the_lag_it_had():
    """Kinematic carry_triangle, robot 1 stalled 5 s: s0 moves only until ρ_1 passes hold_error,
    then stands until the robot is back; ``holding`` is logged each step."""
    from testbed.runner import run as run_scenario
    from testbed.scenario import load_scenario

    stall = {"type": "stall", "robot": 1, "at": 3.0, "duration": 5.0}
    over = {"backend": "kinematic", "recorder.video": False, "duration": 20.0, "faults": [stall]}
    log = run_scenario(scenario=load_scenario("carry_triangle", over)).log
    on, holding = log["fault_active"][:, 0], log["holding"]
    assert holding.dtype == bool and holding[on].mean() > 0.9 and not holding[: np.flatnonzero(on)[0]].any()
    s0 = log["s0"]
    assert (np.diff(s0)[holding[:-1]] == 0).all() and (np.diff(s0)[~holding[:-1]] > 0).all()   # held: no advance
    assert not holding[np.flatnonzero(on)[-1] + 3 * 48:].any()                    # and it went on after
    paper = run_scenario(scenario=load_scenario("carry_triangle", {**over, "coordinator.hold_error": None})).log
    assert "holding" not in paper


def test_tracking_errors_are_the_distances_to_the_references():
    formation = C.regular_polygon(5, 1.0)
    for frame in ("translating", "path"):
        coord = C.Coordinator(formation, C.arc([0, 0], 2.0, 0.0, 1.0), frame=frame, s0=0.7)
        positions = coord.positions() + np.random.default_rng(6).normal(0.0, 0.3, (5, 2))
        offset = positions - coord.positions()
        assert np.allclose(coord.tracking_errors(positions), np.hypot(offset[:, 0], offset[:, 1]), rtol=1e-15, atol=0)


def test_the_descents_largest_rate_is_nan_with_a_nan_in_a_short_array():
    """``descend``'s step bound takes max(ṡ_i L_i) from a Python list up to 64 robots; a NaN
    anywhere gives NaN, as numpy's max does (Python's max would skip one that is not first)."""
    from controllers.coordinator import _largest

    for values in ([1.0, np.nan, 2.0], [np.nan, 1.0], [3.0, 1.0, np.inf], [0.5, 2.5, 1.5]):
        short, long = np.array(values), np.tile(values, 30)
        assert np.array_equal(_largest(short), float(long.max()), equal_nan=True)
