"""PNG plots of one run, drawn from its log after the run (never from inside the loop).

``write_plots(log, setup, directory)`` writes, each exactly ``size_px`` pixels:

* ``trajectories.png``   reference path p0, virtual-leader trace x0(t), each robot's path, the
                         formation (robots + F's edges) at a few moments, obstacles with their
                         d_OA activation circles, the payload's trace and goal region;
* ``formation_error.png`` F(x̃_d(t)) of the virtual vehicles and F(x(t)) of the robots' own
                         positions on a log scale (clipped at F's rounding floor), and the
                         actual robots' shape error max_ij | ‖x_i − x_j‖ − d_ij |, m;
* ``tracking_error.png``  ρ_i(t) = ‖x_i − x_id‖ per robot (max and mean for large teams);
* ``s0.png``              the leader's path parameter s0(t) against the path length, and ṡ0(t);
* ``clearance.png``       (only with obstacles) robot rim to nearest obstacle surface, m;
* ``paper_fig1.png`` / ``paper_fig2.png`` when the scenario's ``paper_figure`` is fig1 / fig2: the paper's Fig. 1
  (the triangle at regular moments along the mid-point's reference path) and Fig. 2 (robots
  splitting around the obstacle while the virtual leader passes through it).

Every plot over time shades the stretches where a scenario fault was active (the log's
``fault_active``), one colour and legend entry per fault. Robots keep their video colour
(``ROBOT_BGR``) up to 16 robots.

The log is the runner's dict of arrays, one row per control step (see ``testbed.log``); the
plots only read it. Drawing uses ``matplotlib.figure.Figure`` on an Agg canvas, so no pyplot
state is touched and the module is safe to use next to an interactive session or in workers.
Per-robot data are drawn as one ``LineCollection`` each, decimated to a bounded number of
points, so a 400-robot run plots as quickly as a 3-robot one.

One module (a little over 500 lines): each figure is a short function over the same ``_Run``
view of the log and the same drawing helpers (path, obstacles, formation, decimated series).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import EllipseCollection, LineCollection
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Polygon

from controllers.geometry import box_corners
from controllers.tracking import clearance
from testbed.build import Setup
from testbed.recording.overlay import ROBOT_BGR

PAPER_FIGURES = ("paper_fig1", "paper_fig2")
# teams up to this size get one colour (the video's, ROBOT_BGR) and one legend entry per robot
MAX_LABELLED_ROBOTS = len(ROBOT_BGR)
# points per drawn time series (decimated beyond); a 10 min run at 48 Hz is 28 800 rows
MAX_POINTS = 2000
LINE_STYLES = ("-", "--", "-.", ":")
MARKERS = ("o", "s", "^", "D", "v", "P", "X", "*", "<", ">")
MAX_DRAWN_PATHS = 60    # beyond, an evenly spread subset of the robots' paths is drawn
# the figure's size in inches at which its text and line widths are designed
DESIGN_INCHES = (12.0, 9.0)
_LABEL_BOX = dict(boxstyle="round,pad=0.2", facecolor="white", edgecolor="none", alpha=0.75)


# -- figures -------------------------------------------------------------------------------------


def new_figure(size_px=(1200, 900), **subplots) -> tuple[Figure, np.ndarray]:
    """A Figure on an Agg canvas laid out at ``DESIGN_INCHES`` and its axes (``subplots`` kwargs).

    The dpi is chosen so the figure is ``size_px`` pixels while its layout is the same at any
    size (text and lines scale with the image).
    """
    dpi = _dpi(size_px)
    w, h = size_px
    fig = Figure(figsize=(w / dpi, h / dpi), dpi=dpi, layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(squeeze=False, **subplots)
    return fig, axes


def _dpi(size_px) -> float:
    w, h = (int(v) for v in size_px)
    if w < 1 or h < 1:
        raise ValueError(f"size_px must be two positive integers, got {tuple(size_px)}")
    return min(w / DESIGN_INCHES[0], h / DESIGN_INCHES[1])


def write_figure(fig: Figure, path: Path, size_px=(1200, 900)) -> Path:
    """Save ``fig`` as a PNG of exactly ``size_px`` (width, height) pixels; returns the path.

    Agg truncates the canvas size figsize · dpi to whole pixels, and w / dpi · dpi can come out
    a hair under w: the figure is set half a pixel larger so truncation lands on w exactly.
    """
    w, h = (int(v) for v in size_px)
    dpi = fig.get_dpi()
    fig.set_size_inches((w + 0.5) / dpi, (h + 0.5) / dpi)
    if not hasattr(path, "write"):   # a path, or an open binary file (testbed.files.atomic_file)
        path = Path(path)
    fig.savefig(path, dpi=dpi, format="png")
    return path


# -- entry point -----------------------------------------------------------------------------


def write_plots(log: dict, setup: Setup, directory: Path, *, size_px=(1200, 900)) -> list[Path]:
    """Write the run's plots into ``directory`` (created if missing); returns the files written.

    log: the run's arrays (t, s0, leader, pose, reference, rho, v, omega, formation_value,
        shape_error, optional clearance and payload_pose), one row per control step, any
        number of rows (a run stopped after one step still plots). Not modified.
    """
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    run = _Run(log, setup)
    drawers = [
        ("trajectories.png", _trajectories),
        ("formation_error.png", _formation_error),
        ("tracking_error.png", _tracking_error),
        ("s0.png", _s0),
    ]
    if run.num_obstacles or len(run.boxes):
        drawers.append(("clearance.png", _clearance))
    figure = setup.scenario.paper_figure
    if figure == "fig1":
        drawers.append(("paper_fig1.png", _paper_fig1))
    elif figure == "fig2":
        drawers.append(("paper_fig2.png", _paper_fig2))
    written = []
    for filename, draw in drawers:
        fig = draw(run, size_px)
        written.append(write_figure(fig, directory / filename, size_px))
    return written


class _Run:
    """Read-only views of the log plus what the plots derive from it (no copies of big arrays)."""

    def __init__(self, log: dict, setup: Setup):
        self.setup = setup
        self.t = np.asarray(log["t"], dtype=float).reshape(-1)
        T = len(self.t)
        self.T = T
        pose = np.asarray(log["pose"], dtype=float)
        self.m = pose.shape[1] if pose.ndim == 3 else setup.formation.num_robots
        self.pose = pose.reshape(T, self.m, 3)
        self.position = self.pose[:, :, :2]
        self.leader = np.asarray(log["leader"], dtype=float).reshape(T, 2)
        self.s0 = np.asarray(log["s0"], dtype=float).reshape(T)
        self.rho = np.asarray(log["rho"], dtype=float).reshape(T, self.m)
        self.formation_value = np.asarray(log["formation_value"], dtype=float).reshape(T)
        if "shape_error" in log:
            self.shape_error = np.asarray(log["shape_error"], dtype=float).reshape(T)
        else:
            self.shape_error = np.array([setup.formation.shape_error(p) for p in self.position])
        payload = log.get("payload_pose")
        self.payload_xy = None if payload is None else np.asarray(payload, dtype=float).reshape(T, -1)[:, :2]
        scene = np.asarray(setup.obstacles, dtype=float).reshape(-1, 3)
        self.obstacles = scene[:, :2]
        self.obstacle_radius = scene[:, 2]
        self.num_obstacles = len(self.obstacles)
        self.boxes = setup.boxes                  # (B, 5) walls and other box obstacles
        self.robot_radius = float(setup.robot_radius)
        self.d_oa = float(setup.scenario.tracker.get("obstacle_distance", 0.0) or 0.0)
        self.edges = np.asarray(setup.formation.live_edges, dtype=np.intp).reshape(-1, 2)
        if self.num_obstacles or len(self.boxes):
            if "clearance" in log:
                self.clearance = np.asarray(log["clearance"], dtype=float).reshape(T, self.m)
            else:  # same definition as the log's: rim to the nearest obstacle surface
                flat = clearance(self.position.reshape(-1, 2), scene, self.robot_radius, self.boxes)
                self.clearance = flat.min(axis=1).reshape(T, self.m)
        else:
            self.clearance = None
        # F of the robots' own offsets in the leader's frame (the log's formation_value is the virtual vehicles')
        self.robot_formation_value = np.array([setup.formation.value(self._robot_offsets(row)) for row in self.rows()])
        self.fault_spans = _fault_spans(self.t, log.get("fault_active"), setup)

    def _robot_offsets(self, row: int) -> np.ndarray:
        """x̃_i = Rᵀ (x_i − x0): the robots' positions in the virtual leader's frame at ``row``, as the
        coordinator's x̃_d are (R the path's heading at s0, or none for a translating formation)."""
        relative = self.position[row] - self.leader[row]
        if getattr(self.setup.coordinator, "frame", "translating") == "translating":
            return relative
        heading = self.setup.path.frame_at(float(self.s0[row]))[2]
        c, s = np.cos(heading), np.sin(heading)
        return relative @ np.array([[c, -s], [s, c]])

    @property
    def labelled(self) -> bool:
        return self.m <= MAX_LABELLED_ROBOTS

    def colours(self):
        """One colour per robot for small teams (robot i's colour in the video), else one colour for all."""
        if self.labelled:
            return [tuple(c / 255.0 for c in ROBOT_BGR[i][::-1]) for i in range(self.m)]
        return ["tab:blue"] * self.m

    def stride(self) -> int:
        """Row step that keeps every drawn series to about MAX_POINTS points."""
        return max(1, int(np.ceil(self.T / MAX_POINTS)))

    def rows(self) -> np.ndarray:
        """Decimated row indices, always including the last row."""
        if self.T == 0:
            return np.zeros(0, dtype=np.intp)
        rows = np.arange(0, self.T, self.stride())
        return rows if rows[-1] == self.T - 1 else np.append(rows, self.T - 1)


def _fault_spans(t, active, setup) -> list[tuple[str, list[tuple[float, float]]]]:
    """(label, [(t_start, t_end), ...]) per scenario fault: the stretches of rows the log marks it
    active in (``fault_active``), each from its first row's time to one control step past its last."""
    from testbed.realism.faults import fault_label

    faults = setup.scenario.faults
    if active is None or not len(faults) or not len(t):
        return []
    active = np.asarray(active, dtype=bool).reshape(len(t), -1)
    dt = 1.0 / setup.scenario.rates.control_hz
    spans = []
    for k, fault in enumerate(faults[:active.shape[1]]):
        on = np.r_[False, active[:, k], False].astype(np.int8)
        starts, ends = np.flatnonzero(np.diff(on) == 1), np.flatnonzero(np.diff(on) == -1) - 1
        spans.append((fault_label(fault), [(float(t[a]), float(t[b]) + dt) for a, b in zip(starts, ends)]))
    return spans


FAULT_COLOURS = ("tab:red", "tab:purple", "tab:olive", "tab:cyan", "tab:pink", "tab:brown")


def _shade_faults(ax, run: _Run, *, label=True):
    """Each fault's active stretches as a translucent band over the time axis, labelled once."""
    for k, (name, spans) in enumerate(run.fault_spans):
        for j, (a, b) in enumerate(spans):
            ax.axvspan(a, b, color=FAULT_COLOURS[k % len(FAULT_COLOURS)], alpha=0.15, lw=0, zorder=0,
                       label=f"fault: {name}" if label and j == 0 else None)


# -- shared drawing --------------------------------------------------------------------------


def _draw_path(ax, setup: Setup, **style):
    path = setup.path
    points = path.sample(max(path.length / 1000.0, 1e-3))
    label = "planned path $p_0(s)$" if setup.plan is not None else "reference path $p_0(s)$"
    kw = dict(color="0.55", lw=1.5, ls="--", label=label, zorder=1)
    kw.update(style)
    ax.plot(points[:, 0], points[:, 1], **kw)


def _draw_obstacles(ax, run: _Run, *, label=True):
    for k, corners in enumerate(box_corners(run.boxes)):
        ax.add_patch(Polygon(corners, closed=True, facecolor="0.55", edgecolor="black", zorder=2,
                             label="wall" if label and k == 0 else None))
    for k, (centre, radius) in enumerate(zip(run.obstacles, run.obstacle_radius)):
        first = label and k == 0
        ax.add_patch(Circle(centre, radius, facecolor="0.35", edgecolor="black", zorder=2,
                            label="obstacle" if first else None))
        if run.d_oa > 0:
            # eq. (1) turns on when the rim-to-surface distance d < d_OA: for the robot's centre
            # that is this circle
            ax.add_patch(Circle(centre, radius + run.robot_radius + run.d_oa, fill=False, ls="--", lw=1.0,
                                edgecolor="0.3", zorder=2,
                                label="$d_{OA}$ activation (robot centre)" if first else None))


def _draw_formation(ax, run: _Run, index: int, *, edge_colour="black", robot_colours=None, lw=1.2,
                    alpha=0.75, leader=True, zorder=4):
    """The formation at one row: F's edges between the robots, robots as discs of their radius."""
    p = run.position[index]
    if len(run.edges):
        ax.add_collection(LineCollection(p[run.edges], colors=edge_colour, linewidths=lw, alpha=alpha,
                                         zorder=zorder))
    colours = robot_colours if robot_colours is not None else run.colours()
    size = 2.0 * max(run.robot_radius, 1e-3)
    ax.add_collection(EllipseCollection(size, size, 0.0, units="xy", offsets=p, offset_transform=ax.transData,
                                        facecolors=colours, edgecolors="black", linewidths=0.5, alpha=alpha,
                                        zorder=zorder + 1))
    # ax.update_datalim: collections with data-unit offsets do not always extend the limits
    ax.update_datalim(np.vstack([p - size, p + size]))
    if leader:
        ax.plot(*run.leader[index], marker="+", color="black", ms=9, mew=1.5, zorder=zorder + 2)


def _draw_robot_paths(ax, run: _Run, *, lw=1.2, alpha=None, labels=True):
    if run.T == 0:
        return
    rows = run.rows()
    drawn = np.unique(np.linspace(0, run.m - 1, min(run.m, MAX_DRAWN_PATHS)).round().astype(np.intp))
    segments = run.position[rows][:, drawn].transpose(1, 0, 2)  # (drawn, rows, 2)
    colours = [run.colours()[i] for i in drawn]
    if alpha is None:
        alpha = 1.0 if run.labelled else 0.5
    ax.add_collection(LineCollection(segments, colors=colours, linewidths=lw, alpha=alpha, zorder=3))
    ax.update_datalim(run.position[rows].reshape(-1, 2))
    if labels:
        # legend proxies: one per robot for small teams, one for the whole team otherwise
        if run.labelled:
            for i, c in enumerate(colours):
                ax.plot([], [], color=c, lw=lw, label=f"robot {i}")
        else:
            ax.plot([], [], color=colours[0], lw=lw, label=f"paths of {len(drawn)} of the {run.m} robots")


def _draw_payload(ax, run: _Run):
    setup = run.setup
    if run.payload_xy is not None and run.T:
        xy = run.payload_xy[run.rows()]
        ax.plot(xy[:, 0], xy[:, 1], color="tab:brown", lw=2.0, label="payload centre", zorder=3)
    if setup.goal is not None:
        radius = setup.scenario.payload.goal_radius
        ax.add_patch(Circle(setup.goal, radius, facecolor="tab:green", alpha=0.3, edgecolor="tab:green",
                            zorder=2, label=f"payload goal (r = {radius:g} m)"))
        ax.plot(*setup.goal, marker="x", color="tab:green", zorder=3)


def _snapshots(T: int, count: int) -> np.ndarray:
    """``count`` row indices evenly spaced over the run, first and last included, no repeats."""
    if T == 0:
        return np.zeros(0, dtype=np.intp)
    return np.unique(np.round(np.linspace(0, T - 1, min(count, T))).astype(np.intp))


def _formation_size(run: _Run) -> float:
    """A length for the formation: its diameter from the offsets (or the robots at the start)."""
    points = run.setup.formation.offsets
    if points is None and run.T:
        points = run.position[0]
    if points is None or len(points) < 2:
        return max(4.0 * run.robot_radius, 0.1)
    span = np.ptp(np.asarray(points, dtype=float), axis=0)
    return max(float(np.hypot(*span)), 4.0 * run.robot_radius, 0.1)


def _equal_axes(ax, title):
    ax.set_aspect("equal", adjustable="datalim")
    ax.autoscale_view()
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(title)
    ax.grid(True, alpha=0.3)


def _time_axis(ax, run: _Run, *, label=True):
    if label:
        ax.set_xlabel("t (s)")
    ax.grid(True, alpha=0.3)
    if run.T and run.t[-1] > run.t[0]:
        ax.set_xlim(run.t[0], run.t[-1])


def _series(ax, run: _Run, values: np.ndarray, *, lw=1.0):
    """Per-robot time series (T, m): one labelled line each for small teams, else one faint
    collection with the max and mean over robots drawn on top."""
    rows = run.rows()
    t = run.t[rows]
    v = values[rows]
    if run.labelled:
        # equal curves (a symmetric formation) stay visible: each robot its own dash and marker
        every = max(1, len(t) // 12)
        for i, c in enumerate(run.colours()):
            ax.plot(t, v[:, i], color=c, lw=lw + 0.4, ls=LINE_STYLES[i % len(LINE_STYLES)],
                    marker=MARKERS[i % len(MARKERS)], markevery=(i * every // max(run.m, 1), every), ms=5,
                    mfc="none", label=f"robot {i}")
        return
    segments = np.stack([np.broadcast_to(t[:, None], v.shape), v], axis=-1).transpose(1, 0, 2)
    ax.add_collection(LineCollection(segments, colors="tab:blue", linewidths=0.5,
                                     alpha=max(0.05, min(0.5, 8.0 / run.m)), label=f"each robot ({run.m})"))
    ax.update_datalim(segments.reshape(-1, 2))
    ax.autoscale_view()
    marker = "." if run.T == 1 else None
    ax.plot(t, v.max(axis=1), color="black", lw=1.8, label="max over robots", marker=marker)
    ax.plot(t, v.mean(axis=1), color="tab:orange", lw=1.8, label="mean over robots", marker=marker)


def _title(run: _Run, what: str) -> str:
    return f"{run.setup.scenario.name}: {what}"


def _measured(t, values, which: str, scale: float, unit: str) -> str:
    """' — max 7.9 cm (robot 2, t = 3.1 s), final 0.2 cm': what the run measured, for a title."""
    if values is None or not np.size(values):
        return ""
    v = np.asarray(values, dtype=float).reshape(len(t), -1)
    flat = int(np.nanargmax(v) if which == "max" else np.nanargmin(v))
    row, robot = divmod(flat, v.shape[1])
    final = np.nanmax(v[-1]) if which == "max" else np.nanmin(v[-1])
    return (f" — {which} {scale * v[row, robot]:.3g} {unit} (robot {robot}, t = {t[row]:.1f} s), "
            f"final {scale * final:.3g} {unit}")


# -- the run's plots ---------------------------------------------------------------------------


def _trajectories(run: _Run, size_px) -> Figure:
    fig, axes = new_figure(size_px)
    ax = axes[0, 0]
    _draw_path(ax, run.setup)
    if run.T:
        rows = run.rows()
        ax.plot(run.leader[rows, 0], run.leader[rows, 1], color="black", lw=1.0, label="virtual leader $x_0(t)$",
                zorder=3)
    _draw_robot_paths(ax, run)
    _draw_obstacles(ax, run)
    _draw_payload(ax, run)
    snaps = _snapshots(run.T, 5)
    shade = np.linspace(0.7, 0.0, len(snaps)) if len(snaps) > 1 else np.zeros(1)
    for index, grey in zip(snaps, shade):
        _draw_formation(ax, run, index, edge_colour=str(grey), lw=1.0 if run.m <= 50 else 0.4)
    for anchor, times in _time_labels(run, snaps):
        ax.annotate("t = " + ", ".join(f"{t:.1f}" for t in times) + " s", anchor, xytext=(6, 6),
                    textcoords="offset points", fontsize=8, color="0.2", zorder=8, bbox=_LABEL_BOX)
    ax.plot([], [], color="0.35", lw=1.0, marker="o", mfc="white", label="formation (F's edges) at the marked times")
    _equal_axes(ax, _title(run, "trajectories"))
    ax.legend(loc="best", fontsize=8, framealpha=0.85)
    return fig


def _time_labels(run: _Run, snaps) -> list[tuple[np.ndarray, list[float]]]:
    """The trajectories' time labels: (where, [times]) with the moments whose leader is at about
    the same place (within a tenth of the formation's size: a leader that waits, or a swap whose
    leader never moves) in one label, so labels are not drawn on top of each other."""
    near = 0.1 * _formation_size(run)
    labels: list[tuple[np.ndarray, list[float]]] = []
    for index in snaps:
        where = run.leader[index]
        for anchor, times in labels:
            if np.hypot(*(where - anchor)) < near:
                times.append(float(run.t[index]))
                break
        else:
            labels.append((where, [float(run.t[index])]))
    return labels


def _formation_error(run: _Run, size_px) -> Figure:
    fig, axes = new_figure(size_px, nrows=2, sharex=True)
    top, bottom = axes[:, 0]
    # F reaches its rounding floor (or exactly 0) once converged: show that floor, not -inf
    floor = max(run.setup.formation.rounding_floor, 1e-16)
    marker = "." if run.T == 1 else None
    at_floor = not run.T or float(run.formation_value.max()) <= 10.0 * floor
    top.semilogy(run.t, np.maximum(run.formation_value, floor), color="tab:blue", lw=1.5, marker=marker,
                 label=r"$F(\tilde{x}_d)$ (virtual vehicles)" + (": at the rounding floor the whole run" if at_floor
                                                                   else ""))
    # the robots' own F: what the virtual vehicles' F (exact by construction) does not show
    robots_f = np.maximum(run.robot_formation_value, floor)
    top.semilogy(run.t[run.rows()], robots_f, color="tab:red", lw=1.5, marker=marker,
                 label=r"$F(x)$ of the robots' positions")
    top.axhline(floor, color="0.5", ls=":", lw=1.0, label=f"floor {floor:.1e} (rounding)")
    _shade_faults(top, run)
    _shade_faults(bottom, run, label=False)
    # at least three decades above the floor, so a converged F reads as "at the floor"
    peak = max(float(run.formation_value.max()), float(robots_f.max())) if run.T else floor
    top.set_ylim(floor / 10.0, max(3.0 * peak, 1e3 * floor))
    top.set_ylabel("formation error F")
    top.set_title(_title(run, "formation error"))
    top.legend(loc="best", fontsize=9)
    shape_cm = 100.0 * run.shape_error
    tol = run.setup.scenario.completion.tolerance
    positive = shape_cm[shape_cm > 0]
    # log where the error spans decades (a converging run), linear otherwise; 1 µm is the floor drawn
    spans = positive.size and positive.max() / max(positive.min(), 1e-4) > 100.0
    draw = bottom.semilogy if spans else bottom.plot
    draw(run.t, np.maximum(shape_cm, 1e-4) if spans else shape_cm, color="tab:red", lw=1.5, marker=marker,
         label=r"shape error $\max_{ij} |\,\|x_i - x_j\| - d_{ij}|$ (robots)")
    bottom.axhline(100.0 * tol, color="0.5", ls="--", lw=1.0, label=f"completion tolerance {100 * tol:g} cm")
    if not len(run.edges):
        bottom.text(0.5, 0.5, "no formation edges (distances d_ij): no shape error to show", ha="center",
                    va="center", transform=bottom.transAxes, color="0.3")
    bottom.set_ylabel("shape error (cm)" + (", log scale" if spans else ""))
    if not spans:
        bottom.set_ylim(bottom=0.0)
    bottom.legend(loc="best", fontsize=9)
    if run.T:
        top.set_title(f"{run.setup.scenario.name}: formation error — shape error max {shape_cm.max():.2g} cm "
                      f"at t = {run.t[int(shape_cm.argmax())]:.1f} s, final {shape_cm[-1]:.2g} cm")
    _time_axis(top, run, label=False)
    _time_axis(bottom, run)
    return fig


def _tracking_error(run: _Run, size_px) -> Figure:
    fig, axes = new_figure(size_px)
    ax = axes[0, 0]
    _series(ax, run, run.rho)
    tol = run.setup.scenario.completion.tolerance
    ax.axhline(tol, color="0.5", ls="--", lw=1.0, label=f"completion tolerance {tol:g} m")
    _shade_faults(ax, run)
    ax.set_ylabel(r"tracking error $\rho_i = \|x_i - x_{id}\|$ (m)")
    ax.set_ylim(bottom=0.0)
    ax.set_title(_title(run, "tracking error") + _measured(run.t, run.rho, "max", 100.0, "cm"))
    _time_axis(ax, run)
    ax.legend(loc="best", fontsize=8, ncol=2 if run.labelled and run.m > 5 else 1)
    return fig


def _s0(run: _Run, size_px) -> Figure:
    fig, axes = new_figure(size_px, nrows=2, sharex=True)
    top, bottom = axes[:, 0]
    length = float(run.setup.path.length)
    marker = "." if run.T == 1 else None
    top.plot(run.t, run.s0, color="tab:blue", lw=1.5, marker=marker, label="$s_0(t)$")
    top.axhline(length, color="0.4", ls="--", lw=1.0, label=f"path length {length:.2f} m")
    top.set_ylabel("leader path parameter $s_0$ (m)")
    top.set_ylim(bottom=min(0.0, float(run.s0.min()) if run.T else 0.0))
    if length > 0:
        top.secondary_yaxis("right", functions=(lambda s: 100.0 * s / length, lambda p: p * length / 100.0)) \
            .set_ylabel("progress (% of the path)")
    _shade_faults(top, run)
    _shade_faults(bottom, run, label=False)
    top.set_title(_title(run, "virtual leader progress"))
    top.legend(loc="best", fontsize=9)
    # ṡ0 = c0 e^(−α0 ρ_a) on an arc-length path: below c0 the leader is waiting for the robots
    s0_dot = np.gradient(run.s0, run.t) if run.T >= 2 and np.all(np.diff(run.t) > 0) else np.zeros(run.T)
    bottom.plot(run.t, s0_dot, color="tab:green", lw=1.2, marker=marker, label=r"$\dot s_0$")
    c0 = run.setup.scenario.coordinator.get("c0")
    if c0 is not None:
        bottom.axhline(c0, color="0.4", ls="--", lw=1.0, label=f"$c_0$ = {c0:g} m/s (no tracking error)")
    bottom.set_ylabel(r"leader speed $\dot s_0$ (m/s)")
    bottom.set_ylim(bottom=min(0.0, float(s0_dot.min()) if run.T else 0.0))
    bottom.legend(loc="best", fontsize=9)
    _time_axis(top, run, label=False)
    _time_axis(bottom, run)
    return fig


def _clearance(run: _Run, size_px) -> Figure:
    fig, axes = new_figure(size_px)
    ax = axes[0, 0]
    if run.labelled:
        _series(ax, run, run.clearance)
    rows = run.rows()
    marker = "." if run.T == 1 else None
    ax.plot(run.t[rows], run.clearance[rows].min(axis=1), color="black", lw=2.0, marker=marker,
            label="min over robots")
    ax.axhline(0.0, color="tab:red", lw=1.2, label="contact (0 m)")
    _shade_faults(ax, run)
    if run.d_oa > 0:
        ax.axhline(run.d_oa, color="0.4", ls="--", lw=1.0, label=f"$d_{{OA}}$ = {run.d_oa:g} m (avoidance on below)")
    ax.set_ylabel("clearance: robot rim to nearest obstacle surface (m)")
    ax.set_title(_title(run, "obstacle clearance") + _measured(run.t, run.clearance, "min", 100.0, "cm"))
    _time_axis(ax, run)
    ax.legend(loc="best", fontsize=8)
    return fig


# -- the paper's figures -------------------------------------------------------------------------


def _paper_fig1(run: _Run, size_px) -> Figure:
    """Fig. 1: the triangle at regular moments along the reference path of its mid-point."""
    fig, axes = new_figure(size_px)
    ax = axes[0, 0]
    _draw_path(ax, run.setup, color="black", ls="-", lw=1.0, label="reference path for the mid-point $p_0(s)$")
    if run.T:
        # about one formation diameter of leader travel between triangles: in a row, not piled up
        travel = float(np.abs(run.s0[-1] - run.s0[0]))
        count = int(np.clip(np.ceil(travel / (1.2 * _formation_size(run))) + 1, 4, 16))
        for index in _snapshots(run.T, count):
            _draw_formation(ax, run, index, robot_colours=["white"] * run.m, lw=1.2, alpha=1.0)
        ax.plot([], [], color="black", lw=1.2, marker="o", mfc="white", label="formation at regular moments")
        ax.plot([], [], color="black", ls="none", marker="+", ms=9, mew=1.5, label="virtual leader (mid-point)")
    _equal_axes(ax, "Fig. 1: the evolution of a triangular formation under perfect tracking")
    ax.legend(loc="best", fontsize=9)
    return fig


def _paper_fig2(run: _Run, size_px) -> Figure:
    """Fig. 2: the robots negotiate the obstacle on different sides; the leader passes through it."""
    fig, axes = new_figure(size_px)
    ax = axes[0, 0]
    _draw_obstacles(ax, run)
    if run.T:
        rows = run.rows()
        ax.plot(run.leader[rows, 0], run.leader[rows, 1], color="black", ls="--", lw=1.5,
                label="virtual leader's path", zorder=3)
        _draw_robot_paths(ax, run, lw=1.8)
        for index, tag in _fig2_moments(run):
            _draw_formation(ax, run, index, lw=1.2)
            below = (run.leader[index, 0], run.position[index, :, 1].min() - run.robot_radius)
            ax.annotate(f"{tag}\nt = {run.t[index]:.1f} s", below, xytext=(0, -6),
                        textcoords="offset points", ha="center", va="top", fontsize=9, zorder=8, bbox=_LABEL_BOX)
    _equal_axes(ax, "Fig. 2: obstacle avoidance — the robots go round the obstacle on different sides, "
                "the virtual leader through it")
    ax.legend(loc="best", fontsize=9)
    return fig


def _fig2_moments(run: _Run) -> list[tuple[int, str]]:
    """Rows before, at and after the leader's closest pass of the obstacle it comes nearest.

    "Before" is the last row before that pass at which no part of the formation can yet feel the
    obstacle (leader farther than the activation radius plus the formation's size), "after" the
    first such row after it; without obstacles, the start, middle and end of the run.
    """
    T = run.T
    if not run.num_obstacles:
        return list(zip(_snapshots(T, 3).tolist(), ("start", "middle", "end")))
    gap = np.linalg.norm(run.leader[:, None, :] - run.obstacles[None, :, :], axis=2)  # (T, K)
    k = int(np.argmin(gap.min(axis=0)))
    distance = gap[:, k]
    at = int(np.argmin(distance))
    reach = run.obstacle_radius[k] + run.robot_radius + run.d_oa + 0.5 * _formation_size(run)
    clear = distance >= reach
    before = np.flatnonzero(clear[:at])
    after = np.flatnonzero(clear[at:])
    moments = [(int(before[-1]) if len(before) else 0, "before"), (at, "at the obstacle"),
               (at + int(after[0]) if len(after) else T - 1, "after")]
    seen, unique = set(), []
    for index, tag in moments:
        if index not in seen:
            seen.add(index)
            unique.append((index, tag))
    return unique
