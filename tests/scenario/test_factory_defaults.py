"""The built-in factories' defaults (testbed.factories): what a Python caller gets with only the
run's context is what the scenario field table says (the loader fills each section's defaults from
the same signature, registry.schema), and the values their docstrings give reasons for."""

import math
from types import SimpleNamespace

import numpy as np
import pytest

import controllers as C
from testbed import factories, registry
from testbed.scenario.schema import Completion

DT = 1 / 48
CONTEXT = registry.Context(num_robots=3, control_dt=DT, max_speed=0.5, max_turn_rate=2.0, robot_radius=0.12,
                           obstacles=((2.0, 0.5, 0.3),), rng=np.random.default_rng(0), formation=C.paper_triangle(),
                           path=C.straight([0, 0], [10, 0]), frame="path", offsets=C.paper_triangle().offsets,
                           initial_offsets=C.paper_triangle().offsets)


def defaults(factory) -> dict:
    """The section's defaults as the scenario loader and the field table read them."""
    return {name: p.default for name, p in registry.schema(factory).parameters.items()}


def test_the_paper_trackers_defaults():
    tracker = factories.paper_tracker(context=CONTEXT)
    assert defaults(factories.paper_tracker) == {"gamma": 2.0, "k": 3.0, "epsilon": 0.05, "obstacle_distance": 0.6,
                                                 "obstacle_brake": True}
    assert (tracker.gamma, tracker.k, tracker.epsilon, tracker.obstacle_distance, tracker.obstacle_brake) == (
        2.0, 3.0, 0.05, 0.6, True)


def test_the_baseline_trackers_take_the_paper_trackers_obstacle_term_defaults():
    """A sweep over tracker.type on a scenario with obstacles compares tracking laws, not "avoids"
    with "does not": every tracker's eq. (1) term starts at d_OA = 0.6 m and brakes."""
    for factory in (factories.kanayama_tracker, factories.proportional_tracker):
        assert {k: defaults(factory)[k] for k in ("obstacle_distance", "obstacle_brake")} == {
            "obstacle_distance": 0.6, "obstacle_brake": True}
        term = factory(context=CONTEXT).obstacle_term
        assert (term.obstacle_distance, term.brake, term.robot_radius) == (0.6, True, 0.12)
        assert term.obstacles.tolist() == [[2.0, 0.5]] and term.obstacle_radius.tolist() == [0.3]


def test_kanayamas_default_gains_are_critically_damped_with_the_double_pole_at_minus_4_per_second():
    """s² + v_r K_θ s + v_r² K_y = 0 at the 0.2 m/s leader: K_θ = 2√K_y, pole −v_r K_θ / 2 = −4 /s."""
    tracker = factories.kanayama_tracker(context=CONTEXT)
    assert defaults(factories.kanayama_tracker)["k_x"] == tracker.k_x == 2.0
    assert tracker.k_theta == 2 * math.sqrt(tracker.k_y) and 0.2 * tracker.k_theta / 2 == pytest.approx(4.0)
    assert (defaults(factories.kanayama_tracker)["k_y"], defaults(factories.kanayama_tracker)["k_theta"]) == (
        tracker.k_y, tracker.k_theta)
    assert tracker.control_dt == DT


def test_the_proportional_trackers_look_ahead_is_a_fifth_of_the_completion_tolerance():
    tracker = factories.proportional_tracker(context=CONTEXT)
    assert tracker.gain == defaults(factories.proportional_tracker)["gain"] == 2.0
    assert tracker.lookahead == defaults(factories.proportional_tracker)["lookahead"] == pytest.approx(
        Completion().tolerance / 5, rel=1e-15)


def test_the_leader_follower_leads_at_the_paper_coordinators_leader_speed_from_robot_0():
    """The two coordinators differ in whether the leader waits, not in how fast it goes."""
    paper = factories.paper_coordinator(context=CONTEXT)
    follower = factories.leader_follower_coordinator(context=CONTEXT)
    assert follower.c0 == paper.c0 == defaults(factories.leader_follower_coordinator)["c0"] == 0.2
    assert (follower.leader_index, follower.chain) == (0, False) and follower.leader_of.tolist() == [-1, 0, 0]
    assert follower.frame == "path" and follower.path is CONTEXT.path


def test_the_paper_coordinators_defaults_are_the_papers_law():
    coordinator = factories.paper_coordinator(context=CONTEXT)
    assert defaults(factories.paper_coordinator) == {"c": 1.0, "alpha": 1.0, "c0": 0.2, "alpha0": 1.0,
                                                     "hold_error": None}
    rho = np.array([0.0, 0.3, 0.1])
    s_dot, s0_dot = coordinator.rates(rho)
    assert np.array_equal(s_dot, np.exp(-rho)) and s0_dot == 0.2 * np.exp(-rho.sum())   # c = α = α0 = 1
    assert coordinator.hold_error is None and not coordinator.reference(np.full(3, 9.0)).holding
    assert coordinator.frame == "path" and coordinator.formation is CONTEXT.formation


def test_the_barrier_filters_defaults():
    made = factories.barrier(context=CONTEXT)
    assert defaults(factories.barrier) == {"gamma": 4.0, "margin": 0.02, "look_ahead": 0.05, "sensing_radius": None,
                                           "boundary": None, "deadlock_s": 1.0, "solver": "auto"}
    assert (made.gamma, made.margin, made.look_ahead, made.boundary, made.solver) == (4.0, 0.02, 0.05, None, "auto")
    assert made.deadlock_steps == 48                           # 1 s at 48 Hz
    # the sensing radius left to the filter: the distance beyond which no barrier can bind
    unset = factories.barrier(context=CONTEXT, sensing_radius=None)
    assert made.sensing_radius == unset.sensing_radius
    assert (made.robot_radius, made.max_speed, made.max_turn_rate, made.dt) == (0.12, 0.5, 2.0, DT)


def test_the_barrier_factory_refuses_a_sensing_radius_or_deadlock_time_not_above_zero():
    for value in (0.0, -1.0, float("nan")):
        with pytest.raises(ValueError, match=r"^sensing_radius must be > 0"):
            factories.barrier(context=CONTEXT, sensing_radius=value)
        with pytest.raises(ValueError, match=r"^deadlock_s must be > 0 \(or null: no deadlock rule\)"):
            factories.barrier(context=CONTEXT, deadlock_s=value)
    assert factories.barrier(context=CONTEXT, sensing_radius=5.0).sensing_radius == 5.0
    assert factories.barrier(context=CONTEXT, deadlock_s=None).deadlock_steps is None
    assert factories.barrier(context=CONTEXT, deadlock_s=1e-6).deadlock_steps == 1    # at least one step


def test_the_barrier_guards_the_runs_obstacles_boxes_and_arena():
    """One clearance per kind the run has: its round obstacles, its boxes (walls, doorways), the arena."""
    assert len(factories.barrier(context=SimpleNamespace(**{**vars(CONTEXT), "obstacles": ()})).clearances) == 0
    assert len(factories.barrier(context=CONTEXT).clearances) == 1
    boxed = SimpleNamespace(**{**vars(CONTEXT), "boxes": ((3.0, 0.0, 1.0, 0.5, 0.2),)})
    assert len(factories.barrier(context=boxed).clearances) == 2
    assert len(factories.barrier(context=boxed, boundary=(-1.0, -1.0, 12.0, 3.0)).clearances) == 3


def test_the_paper_tracker_gets_the_sections_parameters_and_the_runs_obstacles_and_boxes():
    boxed = SimpleNamespace(**{**vars(CONTEXT), "boxes": ((3.0, 0.0, 1.0, 0.5, 0.2),)})
    tracker = factories.paper_tracker(gamma=1.5, k=2.5, epsilon=0.1, obstacle_distance=0.4, obstacle_brake=False,
                                      context=boxed)
    assert (tracker.gamma, tracker.k, tracker.epsilon, tracker.obstacle_distance, tracker.obstacle_brake) == (
        1.5, 2.5, 0.1, 0.4, False)
    assert tracker.obstacles.tolist() == [[2.0, 0.5]] and tracker.obstacle_radius.tolist() == [0.3]
    assert tracker.robot_radius == 0.12 and tracker.boxes.tolist() == [[3.0, 0.0, 1.0, 0.5, 0.2]]
    # a context made by hand may have no boxes: none, not an error
    bare = SimpleNamespace(**{k: v for k, v in vars(CONTEXT).items() if k != "boxes"})
    assert factories.paper_tracker(context=bare).boxes.shape == (0, 5)


def test_the_barrier_factory_hands_over_the_sections_parameters():
    made = factories.barrier(gamma=2.0, margin=0.03, look_ahead=0.04, sensing_radius=0.9, solver="active_set",
                             deadlock_s=0.5, context=CONTEXT)
    assert (made.gamma, made.margin, made.look_ahead, made.sensing_radius, made.solver) == (
        2.0, 0.03, 0.04, 0.9, "active_set")                    # a sensing radius below 1 m is a radius too
    assert made.deadlock_steps == 24
