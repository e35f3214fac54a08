"""The run log: one row per control step, in preallocated arrays that grow by doubling.

Memory grows linearly with the run's length and no per-step Python objects are kept. With a
directory, the log is also written to ``log.npz`` every ``checkpoint_s`` of wall time (and at
the end), atomically (a temporary file renamed over the old one), so an interrupted or killed
run still leaves the log up to its last checkpoint.

Arrays (T rows): t, s0, leader (T,2), pose (T,m,3: x, y, heading rad), reference (T,m,2),
rho (T,m), v (T,m), omega (T,m), formation_value (T,) = F(x̃_d), shape_error (T,),
separation (T,) (smallest robot centre distance); with obstacles clearance (T,m) (robot rim to
the nearest obstacle surface); with a payload payload_pose (T,7: xyz + quaternion xyzw); when
pushing payload_contact (T,m) and course_error (T,).
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np

from testbed.build import Setup, min_separation
from testbed.loop import Outcome, Simulation, Step


class Logger:
    """Observer recording every control step; ``arrays()`` gives the log so far."""

    def __init__(self, setup: Setup, path: Path | None = None, *, checkpoint_s: float = 5.0):
        self.setup = setup
        self.path = Path(path) if path is not None else None
        self.checkpoint_s = float(checkpoint_s)
        self._rows = 0
        self._data: dict[str, np.ndarray] = {}
        self._last_save = time.monotonic()
        self._world = None

    # -- observer hooks ---------------------------------------------------------------------

    def on_start(self, sim: Simulation) -> None:
        self._world = sim.world
        m = sim.world.num_robots
        mode = self.setup.scenario.payload.mode
        has_payload = sim.world.payload_pose() is not None
        spec = {
            "t": (), "s0": (), "leader": (2,), "pose": (m, 3), "reference": (m, 2), "rho": (m,),
            "v": (m,), "omega": (m,), "formation_value": (), "shape_error": (), "separation": (),
        }
        if len(self.setup.tracker.obstacles):
            spec["clearance"] = (m,)
        if has_payload:
            spec["payload_pose"] = (7,)
        if has_payload and mode == "push":
            spec["payload_contact"] = (m,)
            spec["course_error"] = ()
        capacity = 256
        self._data = {
            key: np.zeros((capacity, *shape), dtype=bool if key == "payload_contact" else float)
            for key, shape in spec.items()
        }

    def on_step(self, step: Step) -> None:
        if self._rows == len(self._data["t"]):
            self._data = {k: np.concatenate([v, np.zeros_like(v)]) for k, v in self._data.items()}
        n = self._rows
        d = self._data
        position = step.truth.position
        d["t"][n] = step.t
        d["s0"][n] = step.reference.s0
        d["leader"][n] = step.reference.leader
        d["pose"][n] = step.truth.pose
        d["reference"][n] = step.reference.position
        d["rho"][n] = step.command.rho
        d["v"][n] = step.command.v
        d["omega"][n] = step.command.omega
        d["formation_value"][n] = step.reference.formation_value
        d["shape_error"][n] = self.setup.formation.shape_error(position)
        d["separation"][n] = min_separation(position)[0]
        if "clearance" in d:
            d["clearance"][n] = self.setup.tracker.clearance(position).min(axis=1)
        if "payload_pose" in d:
            d["payload_pose"][n] = step.payload_pose
        if "payload_contact" in d:
            d["payload_contact"][n] = self._world.payload_contacts()
            d["course_error"][n] = step.extra_error
        self._rows += 1
        if self.path is not None and time.monotonic() - self._last_save >= self.checkpoint_s:
            self.save()

    def on_end(self, sim: Simulation, outcome: Outcome) -> None:
        if self.path is not None:
            self.save()

    # -- access -----------------------------------------------------------------------------

    def arrays(self) -> dict[str, np.ndarray]:
        """The log so far, trimmed to the rows written (copies)."""
        return {key: value[: self._rows].copy() for key, value in self._data.items()}

    def save(self, path: Path | None = None) -> None:
        """Write log.npz atomically: a reader never sees a half-written file."""
        target = Path(path or self.path)
        tmp = target.with_name(target.name + ".tmp")
        with open(tmp, "wb") as fh:
            np.savez(fh, **{key: value[: self._rows] for key, value in self._data.items()})
        os.replace(tmp, target)
        self._last_save = time.monotonic()


def load_log(path: str | Path) -> dict[str, np.ndarray]:
    with np.load(path) as data:
        return {key: data[key] for key in data.files}
