"""The command line, run as a subprocess: files and keys it writes, for every backend."""

import json
import os
import subprocess
import sys
import venv
from pathlib import Path

import numpy as np
import pytest
import yaml

from testbed.log import load_log
from testbed.scenario import load_scenario, scenario_from_dict

ROOT = Path(__file__).parents[2]
METRIC_KEYS = {"scenario", "seed", "backend", "sim_time", "wall_time", "real_time_factor", "completed", "interrupted",
               "formation_error_final", "shape_error_final", "shape_error_max_settled", "tracking_error_max",
               "tracking_error_mean", "leader_progress", "min_obstacle_clearance", "min_robot_separation", "payload"}
PAYLOAD_KEYS = {"mode", "dropped", "final_position_error", "max_tilt_deg"}


def cli(*args, cwd=None, timeout=300):
    return subprocess.run([sys.executable, "-m", "testbed", *map(str, args)], capture_output=True, text=True,
                          cwd=cwd, timeout=timeout)


@pytest.mark.slow
@pytest.mark.parametrize("backend,scenario", [("ideal", "paper_fig1"), ("kinematic", "paper_fig2"),
                                              ("pybullet", "carry_triangle")])
def test_run_writes_the_results_directory_for_each_backend(tmp_path, backend, scenario):
    out = tmp_path / "out"
    proc = cli("run", scenario, "--backend", backend, "--no-video", "--set", "duration=4", "--out", out)
    assert proc.returncode == 0, proc.stderr
    assert str(out) in proc.stdout
    assert {"scenario.yaml", "metrics.json", "log.npz"} <= {p.name for p in out.iterdir()}
    metrics = json.loads((out / "metrics.json").read_text())
    assert METRIC_KEYS <= metrics.keys() and PAYLOAD_KEYS <= metrics["payload"].keys()
    assert metrics["backend"] == backend and metrics["scenario"] == scenario
    assert metrics["sim_time"] == pytest.approx(4.0) and metrics["interrupted"] is False
    log = load_log(out / "log.npz")
    m = load_scenario(scenario).robots.count
    T = len(log["t"])
    assert T == metrics["steps"] == round(4.0 * load_scenario(scenario).rates.control_hz)
    shapes = {"s0": (T,), "leader": (T, 2), "pose": (T, m, 3), "reference": (T, m, 2), "rho": (T, m), "v": (T, m),
              "omega": (T, m), "formation_value": (T,)}
    for key, shape in shapes.items():
        assert log[key].shape == shape, key
    assert np.all(np.diff(log["t"]) > 0)
    assert ("payload_pose" in log) == (backend == "pybullet")
    if backend == "pybullet":
        assert log["payload_pose"].shape == (T, 7)
    # the resolved scenario in the directory is the scenario that ran
    resolved = scenario_from_dict(yaml.safe_load((out / "scenario.yaml").read_text()))
    assert resolved.backend == backend and resolved.duration == 4.0


@pytest.mark.slow
def test_default_results_directories_are_never_reused(tmp_path):
    for _ in range(2):
        proc = cli("run", "paper_fig2", "--no-video", "--quiet", "--set", "duration=1", cwd=tmp_path)
        assert proc.returncode == 0, proc.stderr
    made = sorted(p.name for p in (tmp_path / "results").iterdir())
    assert len(made) == 2 and all(name.startswith("paper_fig2-") for name in made)


@pytest.mark.slow
def test_set_overrides_nested_fields_and_list_items(tmp_path):
    out = tmp_path / "out"
    proc = cli("run", "carry_square_obstacles", "--backend", "kinematic", "--no-video", "--quiet",
               "--set", "duration=2", "--set", "obstacles.1.radius=0.3", "--set", "path.points.1=[5.5, 0]",
               "--set", "tracker.gamma=3", "--seed", "5", "--out", out)
    assert proc.returncode == 0, proc.stderr
    resolved = yaml.safe_load((out / "scenario.yaml").read_text())
    assert resolved["obstacles"][1]["radius"] == 0.3 and resolved["obstacles"][0]["radius"] == 0.25
    assert resolved["path"]["points"][1] == [5.5, 0.0]
    assert resolved["tracker"]["gamma"] == 3.0 and resolved["seed"] == 5


def test_show_prints_yaml_that_loads_back_to_the_same_scenario():
    proc = cli("show", "push_turn", "--set", "payload.mass=4")
    assert proc.returncode == 0
    assert scenario_from_dict(yaml.safe_load(proc.stdout)) == load_scenario("push_turn", {"payload.mass": 4})


def test_list_names_every_scenario_with_a_description():
    proc = cli("list")
    lines = dict(line.split(None, 1) for line in proc.stdout.strip().splitlines())
    for name in ["paper_fig1", "paper_fig2", "carry_triangle", "carry_square_obstacles", "push_line", "push_turn",
                 "swarm"]:
        assert lines[name].strip() == load_scenario(name).description


def test_gui_without_a_display_is_a_clear_error(tmp_path):
    env = {k: v for k, v in os.environ.items() if k != "DISPLAY"}
    proc = subprocess.run([sys.executable, "-m", "testbed", "run", "push_line", "--gui", "--no-video",
                           "--out", str(tmp_path / "out")], capture_output=True, text=True, env=env, timeout=120)
    assert proc.returncode == 2
    assert proc.stderr.startswith("error: --gui:") and "Traceback" not in proc.stderr


@pytest.mark.slow
def test_a_wheel_installed_in_a_fresh_venv_runs_an_embedded_scenario(tmp_path):
    """Non-editable `pip install .`: the scenarios and the URDF must come from package data."""
    env_dir = tmp_path / "venv"
    venv.create(env_dir, with_pip=True)
    clean = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}   # the fresh venv alone decides
    python = env_dir / "bin" / "python"
    subprocess.run([python, "-m", "pip", "install", "-q", str(ROOT)], check=True, capture_output=True, timeout=900,
                   env=clean)
    work = tmp_path / "elsewhere"
    work.mkdir()
    proc = subprocess.run([env_dir / "bin" / "formation-testbed", "run", "push_line", "--no-video", "--quiet",
                           "--set", "duration=2", "--out", "r"], capture_output=True, text=True, cwd=work, timeout=300,
                          env=clean)
    assert proc.returncode == 0, proc.stderr
    where = subprocess.run([python, "-c", "import testbed; print(testbed.__file__)"], capture_output=True, text=True,
                           cwd=work, check=True, env=clean).stdout
    assert str(env_dir) in where                       # the installed copy ran, not the checkout
    assert json.loads((work / "r" / "metrics.json").read_text())["backend"] == "pybullet"
    # From the checkout's root (how `python -m benchmarks` runs) the checkout's testbed/ comes
    # first on sys.path, and a wheel's package data is not inside it: the URDF must still be found.
    proc = subprocess.run([python, "-m", "testbed", "run", "push_line", "--no-video", "--quiet",
                           "--set", "duration=1", "--out", str(tmp_path / "from_checkout")],
                          capture_output=True, text=True, cwd=ROOT, timeout=300, env=clean)
    assert proc.returncode == 0, proc.stderr
    assert json.loads((tmp_path / "from_checkout" / "metrics.json").read_text())["backend"] == "pybullet"
