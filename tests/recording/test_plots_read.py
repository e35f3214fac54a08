"""The run's plots read right: robots told apart by colour beyond 10 robots, time labels never
stacked on each other, the formation error's top panel shows the robots' F (not only the
virtual vehicles', which sits at its rounding floor once converged), fault windows shaded."""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.collections import LineCollection
from matplotlib.colors import to_rgba

from testbed import build
from testbed.log import load_log
from testbed.recording.plots import _formation_error, _Run, _tracking_error, _trajectories
from testbed.runner import run
from testbed.scenario import load_scenario

SIZE = (1200, 900)
pytestmark = pytest.mark.slow   # short kinematic runs, a few seconds each


def _run(tmp_path, name, overrides, backend="kinematic"):
    scenario = load_scenario(name, {"recorder.video": False, **overrides}, backend=backend)
    result = run(scenario=scenario, out=tmp_path / name, plots=False)
    setup = build.prepare(result.scenario, np.random.default_rng(result.scenario.seed))
    return _Run(load_log(tmp_path / name / "log.npz"), setup)


@pytest.fixture(scope="module")
def swap(tmp_path_factory):
    return _run(tmp_path_factory.mktemp("swap"), "swap", {"duration": 3.0})


def test_swap_draws_each_of_its_twelve_robots_in_its_own_colour(swap):
    """12 robots: 12 path colours, all different, in the legend one entry per robot."""
    assert swap.m == 12
    ax = _trajectories(swap, SIZE).axes[0]
    paths = [c for c in ax.collections if isinstance(c, LineCollection) and len(c.get_segments()) == swap.m]
    assert paths, "no per-robot path collection"
    colours = {tuple(np.round(c, 3)) for c in paths[0].get_colors()}
    assert len(colours) == 12
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert all(f"robot {i}" in labels for i in range(12))


def test_time_labels_are_never_drawn_over_each_other(swap):
    """swap's leader does not move: the five moments' times share one label ("t = 0.0, 0.8, ...
    s"), every moment's time is shown once, and no two labels' boxes overlap on the canvas."""
    fig = _trajectories(swap, SIZE)
    ax = fig.axes[0]
    labels = [t for t in ax.texts if t.get_text().startswith("t = ")]
    times = [float(v) for t in labels for v in t.get_text()[4:-2].split(", ")]
    assert len(times) == len(set(times)) == 5
    assert all(t.get_text().count("t =") == 1 for t in labels)
    renderer = fig.canvas.get_renderer()
    boxes = [t.get_window_extent(renderer) for t in labels]
    assert not any(a.overlaps(b) for i, a in enumerate(boxes) for b in boxes[i + 1:])


def test_the_top_panel_shows_the_robots_formation_error_not_only_the_rounding_floor(tmp_path):
    """carry_triangle starts with its virtual vehicles in formation: F(x̃_d) sits at the rounding
    floor throughout, a flat line. The robots' own F (their offsets in the leader's frame) is
    drawn beside it, rises above the floor and falls as the robots close on their references."""
    view = _run(tmp_path, "carry_triangle", {"duration": 4.0})
    floor = view.setup.formation.rounding_floor
    top = _formation_error(view, SIZE).axes[0]
    lines = {line.get_label(): np.asarray(line.get_ydata(), float) for line in top.get_lines()}
    robots = next(v for k, v in lines.items() if "robots" in k)
    assert robots.max() > 1e3 * floor
    virtual = next(v for k, v in lines.items() if "virtual vehicles" in k)
    if virtual.max() <= 10 * floor:   # flat at the floor: the legend says so
        assert any("at the rounding floor" in k for k in lines)


def test_robots_formation_error_is_the_virtual_vehicles_when_robots_sit_on_their_references(tmp_path):
    """The ideal backend puts each robot on its reference: the robots' F equals F(x̃_d)
    (the same offsets, to rounding), which checks the leader-frame transform."""
    view = _run(tmp_path, "carry_triangle", {"duration": 1.0}, backend="ideal")
    virtual = view.formation_value[view.rows()]
    assert np.allclose(view.robot_formation_value, virtual, rtol=1e-6, atol=10 * view.setup.formation.rounding_floor)


def test_fault_windows_are_shaded_on_the_time_plots(tmp_path):
    """A stall of robot 1 from 1.0 s for 0.5 s: a band labelled "fault: stall r1" over exactly
    that window (to a control step) on the tracking error and both formation-error panels."""
    view = _run(tmp_path, "carry_triangle", {"duration": 2.5, "faults": [{"type": "stall", "robot": 1, "at": 1.0,
                                                                            "duration": 0.5}]})
    dt = 1.0 / view.setup.scenario.rates.control_hz
    for fig in (_tracking_error(view, SIZE), _formation_error(view, SIZE)):
        for k, ax in enumerate(fig.axes[:2] if len(fig.axes) > 1 else fig.axes):
            bands = [p for p in ax.patches if to_rgba(p.get_facecolor())[3] < 0.5 and p.get_x() > 0.5]
            assert len(bands) == 1
            x0, width = bands[0].get_x(), bands[0].get_width()
            assert abs(x0 - 1.0) <= 1.5 * dt and abs(x0 + width - 1.5) <= 1.5 * dt
        labels = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
        assert "fault: stall r1" in labels
