"""The registry's built-in factories (``testbed.registry.BUILTINS``): one function per ``type:``
a plug-in section can name. Their keyword parameters are the sections' fields, with their
defaults and why they are what they are.

- the paper's scheme: ``type: paper`` for the coordinator and the tracker, ``type: none`` for safety;
- the baselines: ``type: kanayama`` and ``type: proportional`` for the tracker, ``type:
  leader_follower`` for the coordinator. The laws are in controllers/ (plain numpy, each citing its
  source). Both trackers take the paper tracker's ``obstacle_distance`` and ``obstacle_brake`` with
  the same defaults and add the same eq. (1) term (``controllers.avoidance``), so a sweep over
  ``tracker.type`` on a scenario with obstacles compares tracking laws, not "avoids" with "does not";
- the safety filter ``safety: {type: barrier, ...}``: barrier certificates after any tracker. The
  filter is ``controllers.barrier.BarrierFilter`` (its docstring: the look-ahead form, the one-step
  guarantee, the brake). Its factory hands it the run's facts — robot radius and limits, control
  period, the scenario's obstacles (discs and boxes: walls, doorways). Every pair is guarded,
  formation pairs included; failed robots reach the filter through ``set_failed`` (the loop calls it).
"""

from __future__ import annotations

from typing import Annotated, Optional

import numpy as np

import controllers as C
from controllers.avoidance import from_context
from controllers.barrier import SOLVERS, BarrierFilter
from controllers.kanayama import Kanayama
from controllers.leader_follower import LeaderFollower
from controllers.proportional import Proportional
from testbed.registry import Context, Param

# -- the paper's scheme ---------------------------------------------------------------------------


def paper_coordinator(
    *,
    c: Annotated[float, Param("ṡ_i = c e^(−α ρ_i): speed of the virtual vehicles' descent on F", "1/s",
                              "positive")] = 1.0,
    alpha: Annotated[float, Param("α_i, how much a robot's tracking error slows its virtual vehicle", "1/m",
                                  "positive")] = 1.0,
    c0: Annotated[float, Param("leader speed c0 in ṡ0 = c0/‖∂p0/∂s0‖ e^(−α0 ρ_a)", "m/s", "positive")] = 0.2,
    alpha0: Annotated[float, Param("α0, how much the summed error ρ_a slows the leader", "1/m", "positive")] = 1.0,
    hold_error: Annotated[Optional[float], Param(
        "waiting rule (beyond the paper): the leader and virtual vehicles hold (ṡ0 = ṡ_i = 0) once any ρ_i "
        "exceeds it, until every ρ_i is below 0.9 of it; null: the paper's law", "m", "positive")] = None,
    context: Context,
) -> C.Coordinator:
    """§II of the paper: a virtual leader on p0(s0) and virtual vehicles descending F.

    Refuses (naming ``c``) a gain so stiff for this formation and control rate that a control
    step would need more than MAX_DESCENT_SUBSTEPS substeps of the descent on F: the work of
    a step grows without bound with c × curvature × dt (at c = 1e9 a step never ends).
    """
    coordinator = C.Coordinator(context.formation, context.path, c=c, alpha=alpha, c0=c0, alpha0=alpha0,
                                frame=context.frame, initial_offsets=context.initial_offsets, hold_error=hold_error)
    need = coordinator.descent_substeps(context.control_dt)
    if need > MAX_DESCENT_SUBSTEPS:
        largest = c * MAX_DESCENT_SUBSTEPS / need
        raise ValueError(f"c: {c:g} needs about {need:,} descent substeps per control step (at most "
                         f"{MAX_DESCENT_SUBSTEPS:,}): lower coordinator.c (below about {largest:.3g} here), the "
                         "formation's size (formation.side, spacing) or weights (formation.pair_weight, "
                         "leader_weight), or raise rates.control_hz")
    return coordinator


# work of one control step's descent on F, bounded at validation (that many substeps of a 3-robot
# formation take about 0.1 s)
MAX_DESCENT_SUBSTEPS = 1000


def paper_tracker(
    *,
    gamma: Annotated[float, Param("γ in v = γ ρ cos Δφ", "1/s", "positive")] = 2.0,
    k: Annotated[float, Param("k in ω = k Δφ + φ̇_d", "1/s", "positive")] = 3.0,
    epsilon: Annotated[float, Param("ε, radius of the smoothed-heading ball", "m", "positive")] = 0.05,
    obstacle_distance: Annotated[float, Param("d_OA, distance at which obstacle avoidance turns on", "m",
                                              "nonnegative")] = 0.6,
    obstacle_brake: Annotated[bool, Param("slow approach to obstacles within d_OA (an addition to eq. 1)")] = True,
    context: Context,
) -> C.Tracker:
    """Algorithm III.1 with the ε-smoothed heading and the eq. (1) obstacle term (§III, §IV.A).

    The robot limits are not given to it: the loop saturates every tracker's command the same
    way (``controllers.saturate``).
    """
    obstacles = [(x, y) for x, y, _ in context.obstacles]
    radii = [r for _, _, r in context.obstacles]
    return C.Tracker(gamma=gamma, k=k, epsilon=epsilon, obstacle_distance=obstacle_distance, obstacles=obstacles,
                     obstacle_radius=radii, robot_radius=context.robot_radius, obstacle_brake=obstacle_brake,
                     boxes=np.array(getattr(context, "boxes", ()), dtype=float).reshape(-1, 5))


def no_safety() -> None:
    """No safety filter: the tracker's saturated commands are applied as they are."""
    return None


# -- the baselines -------------------------------------------------------------------------------

OBSTACLE_DISTANCE = Param("d_OA of the paper's eq. (1) obstacle term, added to this law", "m", "nonnegative")
OBSTACLE_BRAKE = Param("slow approach to obstacles within d_OA (as the paper tracker's)")


def kanayama_tracker(
    *,
    k_x: Annotated[float, Param("K_x in v = v_r cos e_θ + K_x e_x (Kanayama et al. 1990)", "1/s", "positive")] = 2.0,
    k_y: Annotated[float, Param("K_y in ω = ω_r + v_r (K_y e_y + K_θ sin e_θ)", "1/m²", "positive")] = 400.0,
    k_theta: Annotated[float, Param("K_θ in ω = ω_r + v_r (K_y e_y + K_θ sin e_θ)", "1/m", "positive")] = 40.0,
    obstacle_distance: Annotated[float, OBSTACLE_DISTANCE] = 0.6,
    obstacle_brake: Annotated[bool, OBSTACLE_BRAKE] = True,
    context: Context,
) -> Kanayama:
    """Kanayama et al. 1990 (``controllers.kanayama``).

    Defaults: linearized about a straight reference at speed v_r, e_y and e_θ obey
    s² + v_r K_θ s + v_r² K_y = 0; K_θ = 2√K_y makes it critically damped, and K_y = 400 puts the
    double pole at −4 /s for the testbed's 0.2 m/s leader (−10 /s at 0.5 m/s, still a fifth of the
    48 Hz control rate). That is stiffer than tracking alone needs, on purpose: the heading
    feedback v_r K_θ sin e_θ must hold its own against eq. (1)'s obstacle term, or the obstacle on
    paper_fig2's path turns robot 0 round (where sin e_θ = 0 gives no feedback), its reference is
    then behind it, and it stalls reversing against the brake — what K_y = 25, K_θ = 10 do.
    """
    return Kanayama(k_x=k_x, k_y=k_y, k_theta=k_theta, control_dt=context.control_dt,
                    obstacle_term=from_context(context, obstacle_distance, obstacle_brake))


def proportional_tracker(
    *,
    gain: Annotated[float, Param("K in u = ẋ_r + K (x_r − x), the wanted velocity", "1/s", "positive")] = 2.0,
    lookahead: Annotated[float, Param("b: ω = u · (−sin θ, cos θ) / b turns a point b ahead onto u", "m",
                                      "positive")] = 0.01,
    obstacle_distance: Annotated[float, OBSTACLE_DISTANCE] = 0.6,
    obstacle_brake: Annotated[bool, OBSTACLE_BRAKE] = True,
    context: Context,
) -> Proportional:
    """Proportional + feed-forward through a look-ahead point (``controllers.proportional``).

    b = 1 cm: a fifth of the default completion tolerance (5 cm), for the residual of about b the
    law leaves when the reference stands still; ω = ‖u‖/b stays within the robots' turn-rate limit
    for errors up to a few cm (the testbed saturates the rest).
    """
    return Proportional(gain=gain, lookahead=lookahead,
                        obstacle_term=from_context(context, obstacle_distance, obstacle_brake))


def leader_follower_coordinator(
    *,
    c0: Annotated[float, Param("the lead robot's constant speed along the path (it never waits)", "m/s",
                               "positive")] = 0.2,
    leader: Annotated[int, Param("index of the lead robot (the others keep l, ψ to it)")] = 0,
    chain: Annotated[bool, Param("each follower follows its neighbour towards the lead robot instead")] = False,
    context: Context,
) -> LeaderFollower:
    """Desai, Ostrowski & Kumar 2001 l–ψ leader–follower (``controllers.leader_follower``).

    c0 = 0.2 m/s: the paper coordinator's default leader speed, so the two differ in whether the
    leader waits, not in how fast it goes.
    """
    return LeaderFollower(context.formation, context.path, context.offsets, frame=context.frame, c0=c0,
                          leader=leader, chain=chain)


# -- the safety filter ---------------------------------------------------------------------------


def barrier(
    *,
    gamma: Annotated[float, Param("class-K gain γ of ḣ ≥ −γ h: closing speed at most γ times the gap "
                                  "(used as min(γ, control rate))", "1/s", "positive")] = 4.0,
    margin: Annotated[float, Param("kept between robot rims and between a rim and an obstacle", "m",
                                   "nonnegative")] = 0.02,
    look_ahead: Annotated[float, Param("l, distance of the controlled point ahead of each robot's centre", "m",
                                       "positive")] = 0.05,
    sensing_radius: Annotated[Optional[float], Param("pairs and obstacles closer than this enter the QP (default: "
                                                     "the distance beyond which no barrier can bind)", "m")] = None,
    boundary: Annotated[Optional[tuple], Param("arena [x_min, y_min, x_max, y_max] the robots stay inside", "m",
                                               shape=(4,))] = None,
    deadlock_s: Annotated[Optional[float], Param("deadlock rule: a robot the filter has held this long turns its "
                                                 "nominal course to the right for as long (null: no rule)", "s")] = 1.0,
    solver: Annotated[str, Param("QP solver: auto (DAQP for small QPs, the vectorised active-set method for large) "
                                 "| active_set | osqp | clarabel | daqp",
                                 choices=SOLVERS)] = "auto",
    context: Context,
) -> BarrierFilter:
    """Safety barrier certificates (Wang, Ames & Egerstedt, T-RO 2017) for the unicycles of this run."""
    if sensing_radius is not None and not sensing_radius > 0:
        raise ValueError(f"sensing_radius must be > 0, got {sensing_radius}")
    if deadlock_s is not None and not deadlock_s > 0:
        raise ValueError(f"deadlock_s must be > 0 (or null: no deadlock rule), got {deadlock_s}")
    return BarrierFilter(robot_radius=context.robot_radius, max_speed=context.max_speed,
                         max_turn_rate=context.max_turn_rate, control_dt=context.control_dt, gamma=gamma, margin=margin,
                         look_ahead=look_ahead, sensing_radius=sensing_radius, obstacles=list(context.obstacles),
                         boundary=boundary, boxes=list(context.boxes), deadlock_s=deadlock_s, solver=solver)
