"""The built-in safety filter ``safety: {type: barrier, ...}``: barrier certificates after any tracker.

The filter is ``controllers.barrier.BarrierFilter`` (its docstring: the look-ahead form, the
one-step guarantee, the brake). This factory hands it the run's facts — robot radius and limits,
control period, the scenario's round obstacles — and the formation pairs it must leave alone.
"""

from __future__ import annotations

from typing import Annotated, Optional

import numpy as np

from controllers.barrier import SOLVERS, BarrierFilter
from testbed.registry import Context, Param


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
    exempt_formation_pairs: Annotated[bool, Param("leave alone the pairs whose formation slots are closer than the "
                                                  "barrier distance (the formation holds them)")] = True,
    solver: Annotated[str, Param("QP solver: auto (DAQP for small QPs, OSQP for large) | osqp | clarabel | daqp",
                                 choices=SOLVERS)] = "auto",
    context: Context,
) -> BarrierFilter:
    """Safety barrier certificates (Wang, Ames & Egerstedt, T-RO 2017) for the unicycles of this run."""
    if sensing_radius is not None and not sensing_radius > 0:
        raise ValueError(f"sensing_radius must be > 0, got {sensing_radius}")
    f = BarrierFilter(robot_radius=context.robot_radius, max_speed=context.max_speed,
                      max_turn_rate=context.max_turn_rate, control_dt=context.control_dt, gamma=gamma, margin=margin,
                      look_ahead=look_ahead, sensing_radius=sensing_radius, obstacles=list(context.obstacles),
                      boundary=boundary, solver=solver)
    if exempt_formation_pairs and context.offsets is not None and context.num_robots > 1:
        slots = np.asarray(context.offsets, dtype=float)
        i, j = np.triu_indices(len(slots), 1)
        close = np.hypot(*(slots[i] - slots[j]).T) < f.pair_distance
        f.exempt(np.column_stack([i[close], j[close]]))
    return f
