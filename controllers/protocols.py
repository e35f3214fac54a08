"""The contracts a plug-in controller meets: what the testbed's loop calls, and nothing more.

A scenario names each layer in a tagged section (``tracker: {type: kanayama, k_x: 1.0}``,
``type: my_lab.trackers:make`` for a user's own); the factory's object meets one of these
protocols. The paper's ``Coordinator`` and ``Tracker`` are one implementation each.

One control step, in this order (``testbed.loop.Simulation.step``)::

    rho = coordinator.tracking_errors(measured_positions)          # (m,) ρ_i, m
    reference = coordinator.reference(rho, extra_error)            # x_id, ẋ_id, leader, s0 ...
    v, omega = tracker.command(pose, velocity, reference.position, reference.velocity)
    v, omega = saturate(v, omega, v_max, ω_max)                    # by the testbed
    safety.set_failed(failed)                                      # only when the failed set changed (below)
    result = safety.filter(pose, velocity, v, omega)               # optional safety layer
    coordinator.advance(rho, dt, extra_error, reference=reference)

Shapes: pose (m, 3) x, y, heading rad; velocity (m, 2) world frame m/s; reference position and
velocity (m, 2); v, omega (m,) in m/s and rad/s.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from controllers.coordinator import Reference


@runtime_checkable
class TrackerLaw(Protocol):
    """Per-robot tracking: a (v, ω) command for each robot towards its reference point.

    ``command`` returns anything that unpacks into two (m,) arrays ``v, omega`` (a tuple, or
    the paper tracker's ``TrackingCommand``). The testbed saturates to the robot limits
    afterwards, so a law need not.
    """

    def command(self, pose: np.ndarray, velocity: np.ndarray, ref_position: np.ndarray,
                ref_velocity: np.ndarray): ...


@runtime_checkable
class CoordinatorLaw(Protocol):
    """The coordination layer: references for the trackers, advanced once per control step.

    Besides the four calls, the loop and the completion check read ``num_robots``,
    ``at_end`` (the leader, or whatever the coordinator steers by, has finished its path),
    ``s0`` and ``path`` (for leader progress, m along ``path.length``) and
    ``formation_value`` (F of the current references, or 0 where a law has no F); pushing also
    calls ``leader()`` (the virtual leader's position p0(s0), (2,) m) for the crate's course
    error, which is computed before ``reference``.
    """

    num_robots: int

    def tracking_errors(self, positions: np.ndarray) -> np.ndarray: ...

    def reference(self, rho: np.ndarray, extra_error: float = 0.0) -> Reference: ...

    def advance(self, rho: np.ndarray, dt: float, extra_error: float = 0.0, *,
                reference: Reference | None = None) -> None: ...

    def positions(self) -> np.ndarray: ...

    def leader(self) -> np.ndarray: ...


@dataclass(frozen=True)
class SafetyResult:
    """What a safety filter made of one step's commands.

    v, omega: (m,) the commands to apply.  active: a constraint changed some command.
    infeasible: no command met every constraint; the filter braked instead (its own rule).
    correction: ‖u − u_nominal‖ over all robots, in the filter's command space.
    """

    v: np.ndarray
    omega: np.ndarray
    active: bool = False
    infeasible: bool = False
    correction: float = 0.0


@runtime_checkable
class SafetyFilter(Protocol):
    """A minimally invasive change of the commands that keeps the robots safe (after the tracker).

    Optional: ``set_failed(failed)``, failed an (m,) bool array, True for robots that have failed
    (the ``fail`` fault: their wheels are held at zero for good, they will not move again). A
    filter that defines it is called by the loop at the start of a control step, before
    ``filter``, each time the set of failed robots changes (robots only ever join it; never with
    no robot failed, so runs without a ``fail`` fault make no call); the mask is the filter's own
    copy. A failed robot's command is still passed to ``filter`` and still replaced by zero
    afterwards; the filter should treat it as a fixed obstacle. ``isinstance(obj, SafetyFilter)``
    checks ``filter`` only.
    """

    def filter(self, pose: np.ndarray, velocity: np.ndarray, v: np.ndarray, omega: np.ndarray) -> SafetyResult: ...
