"""Plots: every file decodes as an image of exactly the asked size, the right files for the run,
and the log is only read."""

import copy

import cv2
import numpy as np
import pytest

from testbed.build import make_world, prepare
from testbed.loop import Simulation
from testbed.recording.plots import new_figure, write_figure, write_plots
from testbed.scenario import scenario_from_dict

RUN_PLOTS = {"trajectories.png", "formation_error.png", "tracking_error.png", "s0.png"}


def simulate(data: dict, steps: int):
    """Step a kinematic/ideal run and return (log, setup): the runner's log layout, built here."""
    setup = prepare(scenario_from_dict(data))
    sim = Simulation(make_world(setup), setup.coordinator, setup.tracker, np.random.default_rng(0))
    rows = [sim.step() for _ in range(steps)]
    m = len(setup.start_pose)
    position = np.array([s.truth.position for s in rows]).reshape(-1, m, 2)
    log = {
        "t": np.array([s.t for s in rows]),
        "s0": np.array([s.reference.s0 for s in rows]),
        "leader": np.array([s.reference.leader for s in rows]).reshape(-1, 2),
        "pose": np.array([s.truth.pose for s in rows]).reshape(-1, m, 3),
        "reference": np.array([s.reference.position for s in rows]).reshape(-1, m, 2),
        "rho": np.array([s.rho for s in rows]).reshape(-1, m),
        "v": np.array([s.command.v for s in rows]).reshape(-1, m),
        "omega": np.array([s.command.omega for s in rows]).reshape(-1, m),
        "formation_value": np.array([s.reference.formation_value for s in rows]),
        "shape_error": np.array([setup.formation.shape_error(p) for p in position]),
    }
    if len(setup.tracker.obstacles):
        log["clearance"] = np.array([setup.tracker.clearance(p).min(axis=1) for p in position]).reshape(-1, m)
    return log, setup


TRIANGLE = {"backend": "kinematic", "duration": 10.0, "robots": {"count": 3},
            "path": {"type": "line", "points": [[-2, 0], [6, 0]]}}
WITH_OBSTACLE = {**TRIANGLE, "name": "obstacle_run", "obstacles": [{"at": [1.5, 0.0], "radius": 0.2}]}


def assert_images(files, size_px):
    for path in files:
        image = cv2.imread(str(path))
        assert image is not None, f"{path.name} does not decode"
        assert (image.shape[1], image.shape[0]) == tuple(size_px), path.name
        assert image.std() > 1.0, f"{path.name} is blank"


@pytest.mark.parametrize("size_px", [(1200, 900), (641, 479), (500, 700)])
def test_write_figure_gives_exactly_the_requested_pixels(tmp_path, size_px):
    fig, axes = new_figure(size_px)
    axes[0, 0].plot([0, 1], [0, 1])
    assert_images([write_figure(fig, tmp_path / "f.png", size_px)], size_px)


@pytest.mark.slow
def test_plots_decode_at_the_requested_size_and_clearance_only_with_obstacles(tmp_path):
    size = (801, 601)
    log, setup = simulate(WITH_OBSTACLE, 96)
    files = write_plots(log, setup, tmp_path / "obstacle", size_px=size)
    assert {p.name for p in files} == RUN_PLOTS | {"clearance.png"}
    assert all(p.parent == tmp_path / "obstacle" for p in files)
    assert_images(files, size)

    log, setup = simulate({**TRIANGLE, "name": "free_run"}, 96)
    assert not len(setup.tracker.obstacles)
    files = write_plots(log, setup, tmp_path / "free", size_px=size)
    assert {p.name for p in files} == RUN_PLOTS
    assert not (tmp_path / "free" / "clearance.png").exists()
    assert_images(files, size)


@pytest.mark.slow
def test_default_size_is_1200_by_900(tmp_path):
    log, setup = simulate(WITH_OBSTACLE, 10)
    assert_images(write_plots(log, setup, tmp_path), (1200, 900))


@pytest.mark.slow
def test_plots_do_not_modify_the_log(tmp_path):
    log, setup = simulate(WITH_OBSTACLE, 48)
    before = copy.deepcopy(log)
    for value in log.values():
        value.flags.writeable = False  # an in-place write raises
    write_plots(log, setup, tmp_path, size_px=(400, 300))
    assert log.keys() == before.keys()
    for key in log:
        assert np.array_equal(log[key], before[key]), key
        assert log[key].dtype == before[key].dtype and log[key].shape == before[key].shape


@pytest.mark.slow
def test_paper_figures_appear_when_the_scenario_asks_for_them(tmp_path):
    fig1 = {"name": "any_name", "paper_figure": "fig1", "backend": "ideal", "robots": {"count": 3},
            "formation": {"shape": "polygon", "side": 1.0},
            "path": {"type": "arc", "center": [0, 2], "radius": 2.0, "start_angle": -90, "sweep": 120}}
    log, setup = simulate(fig1, 96)
    files = write_plots(log, setup, tmp_path / "fig1", size_px=(640, 480))
    assert {p.name for p in files} == RUN_PLOTS | {"paper_fig1.png"}
    assert_images(files, (640, 480))

    log, setup = simulate({**WITH_OBSTACLE, "paper_figure": "fig2"}, 96)
    files = write_plots(log, setup, tmp_path / "fig2", size_px=(640, 480))
    assert {p.name for p in files} == RUN_PLOTS | {"clearance.png", "paper_fig2.png"}
    assert_images(files, (640, 480))

    log, setup = simulate({**WITH_OBSTACLE, "name": "paper_fig2"}, 20)   # the name alone chooses nothing
    names = {p.name for p in write_plots(log, setup, tmp_path / "other", size_px=(320, 240))}
    assert not names & {"paper_fig1.png", "paper_fig2.png"}


@pytest.mark.slow
@pytest.mark.parametrize("rows", [1, 0])
def test_a_run_stopped_after_one_step_or_none_still_plots(tmp_path, rows):
    log, setup = simulate({**WITH_OBSTACLE, "paper_figure": "fig2"}, 3)
    short = {key: value[:rows] for key, value in log.items()}
    files = write_plots(short, setup, tmp_path, size_px=(480, 360))
    assert {p.name for p in files} == RUN_PLOTS | {"clearance.png", "paper_fig2.png"}
    assert_images(files, (480, 360))


@pytest.mark.slow
def test_one_robot_and_a_payload_goal(tmp_path):
    data = {"name": "solo", "backend": "kinematic", "robots": {"count": 1},
            "formation": {"shape": "line"}, "payload": {"mode": "carry", "size": [0.6, 0.6, 0.05]}}
    log, setup = simulate(data, 48)
    assert not len(setup.formation.live_edges) and setup.goal is not None
    pose = np.zeros((len(log["t"]), 7))
    pose[:, :2] = log["leader"]
    pose[:, 6] = 1.0
    log["payload_pose"] = pose
    files = write_plots(log, setup, tmp_path, size_px=(480, 360))
    assert {p.name for p in files} == RUN_PLOTS
    assert_images(files, (480, 360))


@pytest.mark.slow
def test_four_hundred_robots_over_two_thousand_steps_plot_every_figure(tmp_path):
    """A swarm-sized log (400 robots × 2,000 steps) gives every figure at its size. How long it
    takes is a benchmark's question, not a test's (the suite runs on shared, noisy machines)."""
    data = {"name": "crowd", "backend": "kinematic", "robots": {"count": 400},
            "formation": {"shape": "grid", "spacing": 0.8},
            "path": {"type": "line", "points": [[0, 0], [40, 0]]},
            "obstacles": [{"at": [30.0, 0.0], "radius": 0.5}]}
    log, setup = simulate(data, 5)
    # stretch the 5 steps to a long run: what matters here is T × m drawn, not the dynamics
    log = {key: np.repeat(value, 400, axis=0) for key, value in log.items()}
    log["t"] = np.arange(len(log["t"])) / 48.0
    files = write_plots(log, setup, tmp_path, size_px=(640, 480))
    assert {p.name for p in files} == RUN_PLOTS | {"clearance.png"}
    assert_images(files, (640, 480))
