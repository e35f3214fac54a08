"""The realism stages: what stands between the controllers and a perfect world, each off by default.

- ``estimators``: what the controllers see of the robots' state (``sensing.estimator`` truth |
  noisy | ekf, and the sensor dropouts);
- ``faults``: the scenario's timed ``faults:``, switched on and off by simulated time;
- ``payload``: carrying, the plate (not the formation's centre) ends on the goal;
- the links (``communication:``): ``controllers.communication.Links``, delayed and lossy messages.

``stages`` wires them for one run: the Simulation keywords of those the scenario switches on.
With every one left at its default it returns nothing, and the loop runs its original step (the
run's log is bitwise that of a testbed without them).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from testbed.build import Setup


def stages(setup: Setup, rng: np.random.Generator) -> dict:
    """The estimator, faults and links of the scenario, as Simulation keywords; none of them when
    the scenario leaves them at their defaults (the loop then runs its original step)."""
    from controllers.communication import Links, delay_steps
    from testbed.realism.estimators import make_estimator
    from testbed.realism.faults import FaultSchedule

    scenario = setup.scenario
    out = {}
    if scenario.faults:
        out["faults"] = FaultSchedule(scenario.faults, scenario.robots.count, setup.geometry.wheel_radius_m,
                                      setup.geometry.track_width_m, setup.geometry.body_radius_m, rng)
        if any(f.type == "fail" for f in scenario.faults) and hasattr(setup.coordinator, "reform"):
            out["faults"].on_fail = _reform(setup)
    if scenario.sensing.estimator != "noisy" or any(f.type == "sensor_dropout" for f in scenario.faults):
        out["estimator"] = make_estimator(scenario, setup.start_pose)
    if scenario.payload.mode == "carry" and scenario.payload.offset_correction and scenario.backend == "pybullet":
        from testbed.realism.payload import PlateCorrection

        start = setup.payload_start[:2] - setup.start_pose[:, :2].mean(axis=0)
        faults = out.get("faults")
        failed = None   # a failed robot stays behind: the robots left carry (a coordinator with offsets x̃ and R)
        if faults is not None and any(f.type == "fail" for f in scenario.faults) and all(
                hasattr(setup.coordinator, name) for name in ("offsets", "rotation")):
            failed = faults.failed
        out["goal_shift"] = PlateCorrection(start, setup.path.length, failed=failed,
                                            coordinator=setup.coordinator if failed is not None else None)
    c = scenario.communication
    steps = delay_steps(c.delay, 1.0 / scenario.rates.control_hz)
    if steps or c.loss > 0 or c.range is not None:
        position = setup.coordinator.positions()
        out["links"] = Links(position, np.zeros_like(position), dt=1.0 / scenario.rates.control_hz,
                             delay_steps=steps, loss=c.loss, model=c.model, burst=c.burst, range_m=c.range, rng=rng)
    return out


def _reform(setup: Setup):
    """on_fail: F rebuilt over the robots left (``testbed.shapes.formation_over``), given to the coordinator."""
    from testbed.shapes import formation_over

    def reform(failed: np.ndarray) -> None:
        survivors = np.flatnonzero(~failed)
        if len(survivors):
            setup.coordinator.reform(formation_over(setup.scenario, setup.formation, survivors))

    return reform
