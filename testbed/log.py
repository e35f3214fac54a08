"""The run log: one row per control step, in preallocated blocks of rows (about 8 MB each).

Memory grows linearly with the run's length, no per-step Python objects are kept and nothing
is copied while the run goes on (a full block is kept and a new one started); the blocks are
joined when the log is read. A step
only copies what the loop computed; the derived columns (shape error, separation, clearance)
are computed afterwards for all rows at once, in blocks, so logging costs the loop almost
nothing. With a
path, the log is written while the run goes on: every ``checkpoint_s`` of wall time the rows
since the last checkpoint (with their derived columns) are written as one new chunk,
``log.parts/00000.npz``, ``00001.npz``, … (each atomically: a temporary file renamed), so a
checkpoint costs only its new rows however long the log is; at the end the chunks are joined
into ``log.npz`` and removed. A run killed or stopped by a failed write keeps its chunks, and
``load_log("…/log.npz")`` reads them when there is no ``log.npz``: the same arrays.

Arrays (T rows): t, s0, leader (T,2), pose (T,m,3: x, y, heading rad), reference (T,m,2),
rho (T,m), v (T,m), omega (T,m), formation_value (T,) = F(x̃_d), shape_error (T,),
separation (T,) (smallest robot centre distance); with obstacles clearance (T,m) (robot rim to
the nearest obstacle surface); with a payload payload_pose (T,7: xyz + quaternion xyzw); when
pushing payload_contact (T,m) and course_error (T,); with a safety filter safety_correction (T,)
(‖u − u_nominal‖ in the filter's metric), safety_active (T,) and safety_infeasible (T,) bools; with faults fault_active (T, n_faults) (bool,
the scenario's ``faults`` in order); when the controllers do not see the truth estimate (T,m,3)
(the pose they were given; ``pose`` is the truth); carrying payload_offset (T,2) (plate centre − the robots' centroid, world frame: its offset on
the decks; once a robot failed, on the robots left, see ``Logger._plate_offset``); with imperfect links reference_received
(T,m,2) (the x_id the trackers used) and reference_age (T,m) (s since it was sent); with the
waiting rule (``coordinator.hold_error``) holding (T,) bool (the leader and virtual vehicles held);
with a knocked crate's recovery (``payload.replan_error``) replans (T,) (the leader's path
re-planned so far, a count).
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from controllers.geometry import box_distance
from testbed.build import Setup, min_separation
from testbed.files import atomic_file
from testbed.loop import Outcome, Simulation, Step, StopRun

# columns of one bool per step (or per robot and step)
BOOL_COLUMNS = frozenset({"payload_contact", "safety_active", "safety_infeasible", "fault_active", "holding"})


def estimate_logged(scenario) -> bool:
    """The controllers are given something other than the truth: log what they were given."""
    s = scenario.sensing
    return (s.estimator == "ekf" or (s.estimator == "noisy" and (s.position_noise > 0 or s.heading_noise > 0))
            or any(f.type == "sensor_dropout" for f in scenario.faults))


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
        self._saved = 0         # rows in the chunks written so far
        self._chunks = 0
        self.error: str | None = None   # the first failed write, one line
        self.last_checkpoint: tuple[int, dict] | None = None   # (first row, arrays) of the last chunk written
        self._fails: list[tuple[int, int]] = []   # (column of fault_active, robot) of each fail fault, when carrying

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
        scenario = self.setup.scenario
        if scenario.faults:
            spec["fault_active"] = (len(scenario.faults),)
        if estimate_logged(scenario):
            spec["estimate"] = (m, 3)
        if sim.links is not None:
            spec["reference_received"] = (m, 2)
            spec["reference_age"] = (m,)
        if getattr(sim.coordinator, "hold_error", None) is not None:   # the waiting rule is on (paper coordinator)
            spec["holding"] = ()
        if getattr(sim, "recovery", None) is not None:   # payload.replan_error: a knocked crate's recovery
            spec["replans"] = ()
        if self.setup.safety is not None:   # without a filter the log keeps exactly its columns
            spec.update(safety_correction=(), safety_active=(), safety_infeasible=())
        self._spec = spec
        # carrying with a fail fault: the plate's offset is taken on the robots left (``_plate_offset``)
        fails = [(k, f.robot) for k, f in enumerate(scenario.faults) if f.type == "fail"]
        coordinator = sim.coordinator
        self._fails = fails if fails and mode == "carry" and hasattr(coordinator, "offsets") else []
        if self._fails:
            self._coordinator = coordinator
            self._centre = np.asarray(coordinator.offsets, dtype=float).mean(axis=0)   # x̄ at the start
        row_bytes = 8 * sum(int(np.prod(shape)) for shape in spec.values())
        self._block_rows = int(np.clip(8_000_000 // row_bytes, 16, 4096))
        self._blocks = []
        self._filled = self._block_rows    # the first step opens a block

    def _new_block(self) -> None:
        self._blocks.append({key: np.empty((self._block_rows, *shape), dtype=bool if key in BOOL_COLUMNS else float)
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
        if "fault_active" in d:
            d["fault_active"][n] = step.faults_active
        if "estimate" in d:
            d["estimate"][n] = step.measured.pose
        if "reference_age" in d:
            d["reference_received"][n] = step.reference_received
            d["reference_age"][n] = step.reference_age
        if "holding" in d:
            d["holding"][n] = step.reference.holding
        if "replans" in d:
            d["replans"][n] = step.replans
        if "safety_correction" in d:
            report = step.safety
            d["safety_correction"][n] = report.correction
            d["safety_active"][n] = report.active
            d["safety_infeasible"][n] = report.infeasible
        self._filled += 1
        self._rows += 1
        if self.path is not None and time.monotonic() - self._last_save >= self.checkpoint_s:
            try:
                self.checkpoint()
            except OSError as exc:
                raise StopRun(self._failed("cannot write a checkpoint of the log", exc)) from None

    def on_end(self, sim: Simulation, outcome: Outcome) -> None:
        if self.path is None:
            return
        try:
            if self.error is None:
                self.save()
        except OSError as exc:   # the chunks written so far stay: they are the last good log
            self._failed("cannot write the log", exc)

    def _failed(self, what: str, exc: OSError) -> str:
        if self.error is None:
            kept = f"the log up to {self._saved} rows is kept in {self.parts_dir.name}/" if self._saved else "no log kept"
            self.error = f"{self.path}: {what}: {exc.strerror or exc} ({kept})"
        return self.error

    # -- access -----------------------------------------------------------------------------

    @property
    def rows(self) -> int:
        """Rows logged so far."""
        return self._rows

    @property
    def saved_rows(self) -> int:
        """Rows in the chunks written so far (a checkpoint raises it; observers after the logger
        that write files of their own, like ``testbed.interop.mcap.McapRecorder``, follow it and
        take the chunk's rows from ``last_checkpoint`` instead of computing them again)."""
        return self._saved

    @property
    def parts_dir(self) -> Path:
        """Where the chunks go while the run lasts: ``log.parts`` beside ``log.npz``."""
        return parts_dir(self.path)

    def arrays(self, start: int = 0, stop: int | None = None, *, derived: bool = True,
               views: bool = False) -> dict[str, np.ndarray]:
        """The rows [start, stop) of the log so far (default all: copies), with the derived columns
        unless ``derived`` is false. ``views``: rows that lie in one of the log's blocks come as
        views of it, not copies (the log never writes them again; the caller must not either)."""
        if not self._spec:
            return {}
        stop = self._rows if stop is None else stop
        parts, offset = [], 0
        for block in self._blocks:
            n = len(next(iter(block.values()))) if block is not self._blocks[-1] else self._filled
            lo, hi = max(start - offset, 0), min(stop - offset, n)
            if lo < hi:
                parts.append({k: v[lo:hi] for k, v in block.items()})
            offset += n
        log = {key: (parts[0][key] if views and len(parts) == 1 else np.concatenate([part[key] for part in parts])
                     if parts else np.empty((0, *shape), dtype=bool if key in BOOL_COLUMNS else float))
               for key, shape in self._spec.items()}
        if "pose" in log and derived:
            log.update(derived_columns(log["pose"][:, :, :2], self.setup))
            if "payload_pose" in log and self.setup.scenario.payload.mode == "carry":
                # how far the plate sits from the robots' centroid (its offset on the decks), m
                log["payload_offset"] = log["payload_pose"][:, :2] - log["pose"][:, :, :2].mean(axis=1)
                if self._fails and "fault_active" in log:
                    self._plate_offset(log)
        return log

    def _plate_offset(self, log: dict) -> None:
        """Rows after a robot failed: the offset on the decks of the robots left, as the plate
        correction takes it (``testbed.realism.payload``): plate − centroid of the robots left −
        R (x̄ − x̄_left), x̄ the mean of the virtual vehicles' formation-frame offsets at the start
        and R x̄_left = (mean x_id of the robots left) − x0 from the row's references. Without it
        the failed robot, left behind, drags the centroid back and the offset grows though
        nothing slid."""
        failed = np.zeros(log["rho"].shape, dtype=bool)
        for k, robot in self._fails:
            failed[:, robot] |= log["fault_active"][:, k]
        rows = np.flatnonzero(failed.any(axis=1) & ~failed.all(axis=1))
        if not len(rows):
            return
        left = (~failed[rows])[..., None]
        count = left.sum(axis=1)
        centroid = (log["pose"][rows, :, :2] * left).sum(axis=1) / count
        placed = (log["reference"][rows] * left).sum(axis=1) / count - log["leader"][rows]   # R x̄_left
        coordinator = self._coordinator
        if coordinator.frame == "translating":
            centre = np.broadcast_to(self._centre, placed.shape)
        else:   # R turns with the path's tangent at s0
            heading = np.array([coordinator.path.frame_at(float(s))[2] for s in log["s0"][rows]])
            c, s = np.cos(heading), np.sin(heading)
            centre = np.column_stack([c * self._centre[0] - s * self._centre[1], s * self._centre[0] + c * self._centre[1]])
        log["payload_offset"][rows] = log["payload_pose"][rows, :2] - centroid - centre + placed

    def checkpoint(self) -> None:
        """Write the rows since the last checkpoint as the next chunk (atomically); O(new rows)."""
        self._last_save = time.monotonic()
        if self._rows == self._saved and self._chunks:
            return
        directory = self.parts_dir
        directory.mkdir(exist_ok=True)
        rows = self.arrays(self._saved, self._rows)
        _atomic_savez(directory / f"{self._chunks:05d}.npz", rows)
        self.last_checkpoint = (self._saved, rows)
        self._chunks += 1
        self._saved = self._rows

    def save(self, path: Path | None = None) -> None:
        """Write the whole log as one ``log.npz``, atomically; then the chunks go.

        To its own path, the last rows are first checkpointed, so a failure of the join still
        leaves every row in the chunks.
        """
        target = Path(path or self.path)
        if target == self.path:
            self.checkpoint()
        _atomic_savez(target, self.arrays())
        self._last_save = time.monotonic()
        if target == self.path:
            _remove_parts(self.parts_dir)


def parts_dir(path: Path) -> Path:
    path = Path(path)
    return path.with_name(path.stem + ".parts")


def _atomic_savez(target: Path, arrays: dict) -> None:
    """np.savez to ``target`` via a temporary file renamed over it; a failed write leaves no temporary."""
    with atomic_file(target) as fh:
        np.savez(fh, **arrays)


def _remove_parts(directory: Path) -> None:
    if directory.is_dir():
        for part in directory.glob("*.npz"):
            part.unlink()
        directory.rmdir()


def shape_edges(setup: Setup) -> tuple[np.ndarray, np.ndarray]:
    """The formation's live edges (E, 2) and their lengths d_ij (E,) m, for ``shape_error``."""
    formation = setup.formation
    return formation.live_edges, np.sqrt(formation.edge_sq_length[formation.edge_weight > 0])


def shape_error(positions: np.ndarray, edges: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """(T,) the largest |‖p_i - p_j‖ - d_ij| over ``edges`` (``shape_edges``), m, of (T, m, 2) positions."""
    if not len(edges):
        return np.zeros(len(positions))
    # x and y apart, each gathered from a contiguous (T, m) copy: the same numbers, a third of the
    # time of gathering (T, E, 2) from the strided pose columns
    x, y = np.ascontiguousarray(positions[..., 0]), np.ascontiguousarray(positions[..., 1])
    i, j = edges[:, 0], edges[:, 1]
    return np.abs(np.hypot(x[:, i] - x[:, j], y[:, i] - y[:, j]) - lengths).max(axis=1)


def derived_columns(positions: np.ndarray, setup: Setup, *, block_elements: int = 4_000_000) -> dict:
    """shape_error (T,), separation (T,) and, with obstacles, clearance (T, m) for (T, m, 2) positions
    (robot rim to the nearest surface of any disc or box obstacle, m).

    Computed in blocks of rows so the temporaries stay near ``block_elements`` numbers.
    """
    T, m, _ = positions.shape
    edges, lengths = shape_edges(setup)
    obstacles = setup.obstacles
    boxes = setup.boxes
    out = {"shape_error": np.zeros(T), "separation": np.full(T, np.inf)}
    if len(obstacles) or len(boxes):
        out["clearance"] = np.zeros((T, m))
    rows = max(1, block_elements // max(len(edges), m * m if m <= 64 else m, 1))
    for start in range(0, T, rows):
        block = positions[start:start + rows]
        if len(edges):
            out["shape_error"][start:start + rows] = shape_error(block, edges, lengths)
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
            if len(boxes):   # rim to the box's nearest point
                to_box = box_distance(block.reshape(-1, 2), boxes).distance - setup.robot_radius
                gap = np.concatenate([gap, to_box.reshape(len(block), m, -1)], axis=2)
            out["clearance"][start:start + rows] = gap.min(axis=2)
    return out


def load_log(path: str | Path) -> dict[str, np.ndarray]:
    """The arrays of ``log.npz``; without it (a killed run, or one stopped by a failed write),
    those of its chunks in ``log.parts/``, joined: the same arrays up to the last checkpoint."""
    path = Path(path)
    if not path.exists() and parts_dir(path).is_dir():
        chunks = []
        for part in sorted(parts_dir(path).glob("*.npz")):
            with np.load(part) as data:
                chunks.append({key: data[key] for key in data.files})
        if chunks:
            return {key: np.concatenate([c[key] for c in chunks]) for key in chunks[0]}
    with np.load(path) as data:
        return {key: data[key] for key in data.files}
