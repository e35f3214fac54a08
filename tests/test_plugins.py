"""Plug-in controllers: a user's tracker and coordinator, from a module outside the package, run
through YAML and the CLI; their parameters reach --set and --grid; bad plug-ins are one line."""

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
import yaml

from testbed import build, registry
from testbed.log import load_log
from testbed.runner import run
from testbed.scenario import ScenarioError, load_scenario, scenario_from_dict

USER_MODULE = '''
import numpy as np
from controllers.coordinator import Coordinator


class Pursuit:
    """Head for the reference point at a speed proportional to the distance."""

    def __init__(self, gain, turn, context):
        self.gain, self.turn, self.radius = gain, turn, context.robot_radius

    def command(self, pose, velocity, ref_position, ref_velocity):
        delta = ref_position - pose[:, :2]
        bearing = np.arctan2(delta[:, 1], delta[:, 0]) - pose[:, 2]
        bearing = (bearing + np.pi) % (2 * np.pi) - np.pi
        return self.gain * np.hypot(delta[:, 0], delta[:, 1]) * np.cos(bearing), self.turn * bearing


def make_tracker(*, gain: float = 1.5, turn: float = 4.0, context):
    if not gain > 0:
        raise ValueError(f"gain must be > 0, got {gain}")
    return Pursuit(gain, turn, context)


def make_coordinator(*, speed: float = 0.3, context):
    """The paper's coordinator with a faster leader and no formation descent gain choice."""
    return Coordinator(context.formation, context.path, c0=speed, frame=context.frame,
                       initial_offsets=context.initial_offsets)


def broken(*, context):
    raise RuntimeError("the lab's tracker is not calibrated")


def not_a_tracker(*, context):
    return object()


NOT_CALLABLE = 3
'''


@pytest.fixture
def user_module(tmp_path, monkeypatch):
    pkg = tmp_path / "my_lab_plugins"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "laws.py").write_text(USER_MODULE)
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join(filter(None, [str(tmp_path), os.environ.get("PYTHONPATH")])))
    return "my_lab_plugins.laws"


def _cli(*args, cwd, timeout=300):
    return subprocess.run([sys.executable, "-m", "testbed", *map(str, args)], capture_output=True, text=True,
                          cwd=cwd, timeout=timeout)


@pytest.mark.slow
def test_a_user_tracker_and_coordinator_run_from_yaml_through_the_cli(tmp_path, user_module):
    scenario = tmp_path / "mine.yaml"
    scenario.write_text(yaml.safe_dump({
        "name": "mine", "backend": "kinematic", "duration": 6.0,
        "tracker": {"type": f"{user_module}:make_tracker", "gain": 1.2},
        "coordinator": {"type": f"{user_module}:make_coordinator", "speed": 0.25},
    }))
    out = tmp_path / "out"
    proc = _cli("run", scenario, "--no-video", "--quiet", "--set", "tracker.turn=5", "--out", out, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["controllers"] == {"coordinator": f"{user_module}:make_coordinator",
                                      "tracker": f"{user_module}:make_tracker", "safety": "none"}
    resolved = yaml.safe_load((out / "scenario.yaml").read_text())
    assert resolved["tracker"] == {"type": f"{user_module}:make_tracker", "gain": 1.2, "turn": 5.0}
    assert resolved["coordinator"] == {"type": f"{user_module}:make_coordinator", "speed": 0.25}
    log = load_log(out / "log.npz")
    # the user's coordinator set the leader's speed: ṡ0 = speed · e^(−α0 ρ_a) with speed 0.25 (not
    # the paper default's 0.2), α0 = 1, read off the log step by step
    dt = 1.0 / 48
    expected = dt * 0.25 * np.exp(-log["rho"][:-1].sum(axis=1))
    assert np.allclose(np.diff(log["s0"]), expected, rtol=1e-9, atol=0)
    # … and the user's tracker, with gain 1.2 from the file and turn 5 from --set, made the commands
    delta = log["reference"] - log["pose"][..., :2]
    bearing = (np.arctan2(delta[..., 1], delta[..., 0]) - log["pose"][..., 2] + np.pi) % (2 * np.pi) - np.pi
    unsaturated = (np.abs(log["v"]) < 0.5) & (np.abs(log["omega"]) < 2.0)
    assert unsaturated.mean() > 0.5
    assert np.allclose(log["v"][unsaturated], (1.2 * np.hypot(delta[..., 0], delta[..., 1]) * np.cos(bearing))[unsaturated])
    assert np.allclose(log["omega"][unsaturated], 5.0 * bearing[unsaturated])


@pytest.mark.slow
def test_a_sweep_reaches_a_plugin_parameter_and_the_type(tmp_path, user_module):
    out = tmp_path / "sweep"
    proc = _cli("sweep", "paper_fig2", "--backend", "kinematic", "--set", "duration=2", "--workers", "1",
                "--grid", f"tracker.type=paper,{user_module}:make_tracker", "--out", out, "--quiet", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    rows = json.loads((out / "results.json").read_text())
    types = sorted(json.loads((out / "runs" / r["id"] / "metrics.json").read_text())["controllers"]["tracker"]
                   for r in rows)
    assert types == sorted(["paper", f"{user_module}:make_tracker"])

    out2 = tmp_path / "sweep2"
    base = tmp_path / "base.yaml"
    base.write_text(yaml.safe_dump({"name": "b", "backend": "kinematic", "duration": 1.0,
                                    "tracker": {"type": f"{user_module}:make_tracker"}}))
    proc = _cli("sweep", base, "--grid", "tracker.gain=0.5,2", "--workers", "1", "--out", out2, "--quiet",
                cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    gains = sorted(yaml.safe_load((out2 / "runs" / r["id"] / "scenario.yaml").read_text())["tracker"]["gain"]
                   for r in json.loads((out2 / "results.json").read_text()))
    assert gains == [0.5, 2.0]


@pytest.mark.slow
@pytest.mark.parametrize("section,field,message", [
    ({"tracker": {"type": "paper", "gain": 2}}, "tracker.gain", "unknown field"),
    ({"tracker": {"type": "{m}:make_tracker", "gain": "fast"}}, "tracker.gain", "must be a number"),
    ({"tracker": {"type": "{m}:make_tracker", "bogus": 1}}, "tracker.bogus", "unknown field"),
    ({"tracker": {"type": "no_such_lab.trackers:make"}}, "tracker.type", "cannot import 'no_such_lab.trackers'"),
    ({"tracker": {"type": "{m}:missing"}}, "tracker.type", "has no attribute 'missing'"),
    ({"tracker": {"type": "{m}:NOT_CALLABLE"}}, "tracker.type", "is not callable"),
    ({"tracker": {"type": "kanayma"}}, "tracker.type", "unknown tracker type"),
    ({"tracker": {"type": "{m}:make_tracker", "gain": -1}}, "tracker.gain", "must be > 0, got -1"),
    ({"tracker": {"type": "{m}:broken"}}, "tracker", "RuntimeError: the lab's tracker is not calibrated"),
    ({"tracker": {"type": "{m}:not_a_tracker"}}, "tracker.type", "has no command()"),
    ({"coordinator": {"type": "{m}:make_tracker"}}, "coordinator.type", "has no tracking_errors()"),
    ({"safety": {"type": "{m}:make_tracker"}}, "safety.type", "has no filter()"),
    ({"tracker": 3}, "tracker", "must be a mapping"),
    ({"tracker": {"type": 3}}, "tracker.type", "must be text"),
])
def test_a_bad_plugin_is_one_line_naming_the_field_and_nothing_is_written(tmp_path, user_module, section, field,
                                                                            message):
    data = {"name": "bad", "backend": "kinematic", "duration": 1.0}
    data.update(yaml.safe_load(yaml.safe_dump(section).replace("{m}", user_module)))
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data))
    out = tmp_path / "out"
    for command in (["run", path, "--no-video", "--out", out], ["validate", path]):
        proc = _cli(*command, cwd=tmp_path)
        lines = proc.stderr.strip().splitlines()
        assert proc.returncode == 2, proc.stderr
        assert len(lines) == 1 and lines[0].startswith(f"error: {path}: {field}: "), proc.stderr
        assert message in lines[0] and "Traceback" not in proc.stderr
    assert not out.exists() and not (tmp_path / "results").exists()


def test_a_bad_set_of_a_plugin_parameter_names_it():
    with pytest.raises(ScenarioError) as info:
        load_scenario("paper_fig2", ["tracker.gain=3"])
    assert info.value.field_path == "tracker.gain" and "of tracker type 'paper'" in info.value.message


def test_setting_the_type_starts_the_section_from_that_types_defaults(user_module):
    scenario = load_scenario("paper_fig2", [f"tracker.type={user_module}:make_tracker", "tracker.gain=0.7"])
    assert scenario.tracker.type.endswith(":make_tracker")
    assert dict(scenario.tracker.params) == {"gain": 0.7, "turn": 4.0}


def test_ready_objects_run_through_the_python_api_and_are_named():
    scenario = load_scenario("paper_fig2", {"duration": 2.0})
    setup = build.prepare(scenario)
    reference = run(scenario=scenario)
    again = run(scenario=scenario, tracker=setup.tracker, coordinator=setup.coordinator)
    assert np.array_equal(again.log["pose"], reference.log["pose"])
    assert again.metrics["controllers"]["tracker"] == "controllers.tracking:Tracker (object)"


def test_the_paper_type_is_the_default_and_gives_the_same_log_bit_for_bit():
    noisy = {"duration": 3.0, "sensing.position_noise": 0.01, "sensing.heading_noise": 0.02}
    default = run(scenario=load_scenario("paper_fig2", noisy))
    explicit = run(scenario=load_scenario("paper_fig2", {**noisy, "tracker": {"type": "paper"},
                                                         "coordinator": {"type": "paper", "c0": 0.2},
                                                         "safety": {"type": "none"}}))
    assert default.log.keys() == explicit.log.keys()
    for key in default.log:
        assert np.array_equal(default.log[key], explicit.log[key]), key


def test_context_hands_the_run_facts_to_a_factory():
    seen = {}

    @registry.register("tracker", "_spy")
    def spy(*, context):
        seen["context"] = context
        return build.registry.factory_for("tracker", "paper")(context=context)

    scenario = scenario_from_dict({"name": "spy", "backend": "kinematic", "tracker": {"type": "_spy"},
                                   "obstacles": [{"at": [2.0, 0.4], "radius": 0.3}]})
    setup = build.prepare(scenario)
    context = seen["context"]
    assert context.num_robots == 3 and context.control_dt == pytest.approx(1 / 48)
    assert (context.max_speed, context.max_turn_rate) == (0.5, 2.0)
    assert context.obstacles == ((2.0, 0.4, 0.3),) and context.robot_radius == setup.robot_radius
    assert isinstance(context.rng, np.random.Generator)
    assert np.array_equal(context.start_pose, setup.start_pose)


def test_every_builtin_factory_is_importable_and_its_parameters_are_in_the_field_reference():
    readme = (Path(__file__).parents[1] / "docs" / "scenario-fields.md").read_text()
    for kind in registry.DEFAULT_TYPES:
        for name in registry.builtin_names(kind):
            if name.startswith("_"):
                continue
            for param in registry.schema(registry.factory_for(kind, name)).parameters:
                assert f"`{kind}.{param}`" in readme, (kind, name, param)



def test_controllers_import_no_pybullet():
    code = textwrap.dedent("""
        import sys, pkgutil, importlib, controllers
        for m in pkgutil.iter_modules(controllers.__path__):
            importlib.import_module("controllers." + m.name)
        print("pybullet" in sys.modules)
    """)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_a_users_urdf_is_read_by_the_joint_names_the_scenario_gives(tmp_path):
    """The shipped robot with every joint renamed is the same robot: the same run, bit for bit."""
    from testbed.worlds.robot import robot_urdf_path

    text = robot_urdf_path().read_text()
    names = {"left_wheel_joint": "port_drive", "right_wheel_joint": "starboard_drive", "deck_joint": "turntable"}
    for old, new in names.items():
        assert f'"{old}"' in text
        text = text.replace(f'"{old}"', f'"{new}"')
    urdf = tmp_path / "my_robot.urdf"
    urdf.write_text(text)
    base = {"duration": 1.5, "recorder.video": False}
    default = run(scenario=load_scenario("carry_triangle", base))
    mine = run(scenario=load_scenario("carry_triangle", {
        **base, "robots.urdf": str(urdf),
        "robots.joints": {"left_wheel": "port_drive", "right_wheel": "starboard_drive", "deck": "turntable"}}))
    for key in ("pose", "payload_pose", "v", "omega"):
        assert np.array_equal(default.log[key], mine.log[key]), key

    with pytest.raises(ScenarioError) as info:
        build.prepare(load_scenario("carry_triangle", {"robots.urdf": str(urdf)}))   # the default names are gone
    assert info.value.field_path == "robots.joints" and "left_wheel_joint" in info.value.message
    with pytest.raises(ScenarioError) as info:
        build.prepare(load_scenario("carry_triangle", {"robots.urdf": str(tmp_path / "missing.urdf")}))
    assert info.value.field_path == "robots.urdf"
    with pytest.raises(ScenarioError) as info:
        build.prepare(load_scenario("carry_triangle", {"robots.urdf": str(urdf), "robots.joints": {
            "left_wheel": "port_drive", "right_wheel": "starboard_drive", "deck": None}}))
    assert info.value.field_path == "robots.joints.deck"


def test_the_type_is_applied_before_the_sections_parameters_whatever_the_order():
    kept = load_scenario("paper_fig2", ["tracker.gamma=4", "tracker.type=paper"])
    assert kept.tracker.gamma == 4.0          # the same type keeps what was set
    with pytest.raises(ScenarioError) as info:  # a parameter the new type lacks is refused, not dropped
        load_scenario("paper_fig2", ["tracker.gamma=4", "tracker.type=kanayama"])
    assert info.value.field_path == "tracker.gamma" and "kanayama" in info.value.message


def test_a_plugin_module_in_the_working_directory_is_found_without_pythonpath(tmp_path):
    lab = tmp_path / "cwd_lab"
    lab.mkdir()
    (lab / "__init__.py").write_text("")
    (lab / "laws.py").write_text(USER_MODULE)
    (tmp_path / "s.yaml").write_text(yaml.safe_dump({"name": "s", "backend": "kinematic", "duration": 1.0,
                                                     "tracker": {"type": "cwd_lab.laws:make_tracker"}}))
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env["PYTHONPATH"] = str(Path(__file__).parents[1])   # the checkout itself, not the user's directory
    proc = subprocess.run([sys.executable, "-m", "testbed", "validate", "s.yaml"], capture_output=True, text=True,
                          cwd=tmp_path, timeout=120, env=env)
    assert proc.returncode == 0, proc.stderr
    # the console script has no working directory on sys.path of its own: emulate it with -I -c
    code = ("import sys; sys.path[:] = [p for p in sys.path if p not in ('', '.')]; "
            "from testbed.cli import main; sys.exit(main(['validate', 's.yaml']))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path, timeout=120,
                          env=env)
    assert proc.returncode == 0, proc.stderr
