"""The built-in factories of the paper's scheme: ``type: paper`` for the coordinator and the
tracker, ``type: none`` for safety. Their keyword parameters are the sections' fields."""

from __future__ import annotations

from typing import Annotated

import numpy as np

import controllers as C
from testbed.registry import Context, Param


def paper_coordinator(
    *,
    c: Annotated[float, Param("ṡ_i = c e^(−α ρ_i): speed of the virtual vehicles' descent on F", "1/s",
                              "positive")] = 1.0,
    alpha: Annotated[float, Param("α_i, how much a robot's tracking error slows its virtual vehicle", "1/m",
                                  "positive")] = 1.0,
    c0: Annotated[float, Param("leader speed c0 in ṡ0 = c0/‖∂p0/∂s0‖ e^(−α0 ρ_a)", "m/s", "positive")] = 0.2,
    alpha0: Annotated[float, Param("α0, how much the summed error ρ_a slows the leader", "1/m", "positive")] = 1.0,
    context: Context,
) -> C.Coordinator:
    """§II of the paper: a virtual leader on p0(s0) and virtual vehicles descending F.

    Refuses (naming ``c``) a gain so stiff for this formation and control rate that a control
    step would need more than MAX_DESCENT_SUBSTEPS substeps of the descent on F: the work of
    a step grows without bound with c × curvature × dt (at c = 1e9 a step never ends).
    """
    coordinator = C.Coordinator(context.formation, context.path, c=c, alpha=alpha, c0=c0, alpha0=alpha0,
                                frame=context.frame, initial_offsets=context.initial_offsets)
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
