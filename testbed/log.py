"""The run log: one row per control step, in preallocated blocks of rows (about 8 MB each).

Memory grows linearly with the run's length, no per-step Python objects are kept and nothing
is copied while the run goes on (a full block is kept and a new one started); the blocks are
joined when the log is read. A step
only copies what the loop computed; the derived columns (shape error, separation, clearance)
are computed afterwards for all rows at once, in blocks, so logging costs the loop almost
nothing. With a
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
        self._rows = 0          # rows written in all
        self._filled = 0        # rows written in the current block
        self._blocks: list[dict[str, np.ndarray]] = []
        self._spec: dict[str, tuple] = {}
        self._block_rows = 1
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
            "v": (m,), "omega": (m,), "formation_value": (),
        }
        if has_payload:
            spec["payload_pose"] = (7,)
        if has_payload and mode == "push":
            spec["payload_contact"] = (m,)
            spec["course_error"] = ()
        self._spec = spec
        row_bytes = 8 * sum(int(np.prod(shape)) for shape in spec.values())
        self._block_rows = int(np.clip(8_000_000 // row_bytes, 16, 4096))
        self._blocks = []
        self._filled = self._block_rows    # the first step opens a block

    def _new_block(self) -> None:
        self._blocks.append({key: np.empty((self._block_rows, *shape), dtype=bool if key == "payload_contact" else float)
                             for key, shape in self._spec.items()})
        self._filled = 0

    def on_step(self, step: Step) -> None:
        if self._filled == self._block_rows:
            self._new_block()
        n = self._filled
        d = self._blocks[-1]
        d["t"][n] = step.t
        d["s0"][n] = step.reference.s0
        d["leader"][n] = step.reference.leader
        d["pose"][n] = step.truth.pose
        d["reference"][n] = step.reference.position
        d["rho"][n] = step.rho
        d["v"][n] = step.command.v
        d["omega"][n] = step.command.omega
        d["formation_value"][n] = step.reference.formation_value
        if "payload_pose" in d:
            d["payload_pose"][n] = step.payload_pose
        if "payload_contact" in d:
            d["payload_contact"][n] = self._world.payload_contacts()
            d["course_error"][n] = step.extra_error
        self._filled += 1
        self._rows += 1
        if self.path is not None and time.monotonic() - self._last_save >= self.checkpoint_s:
            self.save()

    def on_end(self, sim: Simulation, outcome: Outcome) -> None:
        if self.path is not None:
            self.save()

    # -- access -----------------------------------------------------------------------------

    def arrays(self) -> dict[str, np.ndarray]:
        """The log so far, trimmed to the rows written (copies), with the derived columns."""
        if not self._spec:
            return {}
        parts = [block for block in self._blocks[:-1]] + ([{k: v[: self._filled] for k, v in self._blocks[-1].items()}]
                                                          if self._blocks else [])
        log = {key: (np.concatenate([part[key] for part in parts]) if parts
                     else np.empty((0, *shape), dtype=bool if key == "payload_contact" else float))
               for key, shape in self._spec.items()}
        if "pose" in log:
            log.update(derived_columns(log["pose"][:, :, :2], self.setup))
        return log

    def save(self, path: Path | None = None) -> None:
        """Write log.npz atomically: a reader never sees a half-written file."""
        target = Path(path or self.path)
        tmp = target.with_name(target.name + ".tmp")
        with open(tmp, "wb") as fh:
            np.savez(fh, **self.arrays())
        os.replace(tmp, target)
        self._last_save = time.monotonic()


def derived_columns(positions: np.ndarray, setup: Setup, *, block_elements: int = 4_000_000) -> dict:
    """shape_error (T,), separation (T,) and, with obstacles, clearance (T, m) for (T, m, 2) positions.

    Computed in blocks of rows so the temporaries stay near ``block_elements`` numbers.
    """
    T, m, _ = positions.shape
    edges = setup.formation.live_edges
    target = np.sqrt(setup.formation.edge_sq_length[setup.formation.edge_weight > 0])
    obstacles = setup.obstacles
    out = {"shape_error": np.zeros(T), "separation": np.full(T, np.inf)}
    if len(obstacles):
        out["clearance"] = np.zeros((T, m))
    rows = max(1, block_elements // max(len(edges), m * m if m <= 64 else m, 1))
    for start in range(0, T, rows):
        block = positions[start:start + rows]
        if len(edges):
            rel = block[:, edges[:, 0]] - block[:, edges[:, 1]]
            out["shape_error"][start:start + rows] = np.abs(np.hypot(rel[..., 0], rel[..., 1]) - target).max(axis=1)
        if 1 < m <= 64:   # all pairs at once
            diff = block[:, :, None, :] - block[:, None, :, :]
            dist = np.hypot(diff[..., 0], diff[..., 1])
            dist[:, np.arange(m), np.arange(m)] = np.inf
            out["separation"][start:start + rows] = dist.reshape(len(block), -1).min(axis=1)
        elif m > 64:
            out["separation"][start:start + rows] = [min_separation(p)[0] for p in block]
        if "clearance" in out:
            to_ob = block[:, :, None, :] - obstacles[None, None, :, :2]
            gap = np.hypot(to_ob[..., 0], to_ob[..., 1]) - setup.robot_radius - obstacles[:, 2]
            out["clearance"][start:start + rows] = gap.min(axis=2)
    return out


def load_log(path: str | Path) -> dict[str, np.ndarray]:
    with np.load(path) as data:
        return {key: data[key] for key in data.files}
