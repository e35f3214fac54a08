"""The barrier safety filter in whole runs: it keeps robots apart, and the scenarios still complete."""

import numpy as np
import pytest

from testbed import build
from testbed.runner import run
from testbed.scenario import load_scenario
from testbed.shapes import swap_layout

TWO_RADII = 2 * build.robot_geometry().body_radius_m   # 0.30 m


def swap(count, **changes):
    return load_scenario("swap", {"robots.count": count, "recorder.video": False, **changes})


class RobotContacts:
    """Observer: every robot–robot contact point Bullet reports after each control step."""

    def on_start(self, sim):
        self.world, self.pairs = sim.world, set()

    def on_step(self, step):
        robots = set(self.world.robot_ids)
        for body in self.world.robot_ids:
            for contact in self.world.client.getContactPoints(bodyA=body):
                if contact[2] in robots:
                    self.pairs.add(tuple(sorted((contact[1], contact[2]))))

    def on_end(self, sim, outcome):
        pass


@pytest.mark.slow
def test_paper_fig2_with_the_barrier_keeps_two_radii_and_completes_within_its_own_duration():
    """Without the filter two centres come within 0.05 m; with it two robots meet head-on beside the
    obstacle, and the deadlock rule (not a longer run) gets them past each other: the run completes
    within the scenario's own 90 s, here cut by 5 % (it completes at about 69 s; about 99 s without the rule)."""
    own = load_scenario("paper_fig2").duration
    result = run(scenario=load_scenario("paper_fig2", {"safety.type": "barrier", "duration": 0.95 * own,
                                                       "recorder.video": False}), plots=False)
    m = result.metrics
    assert m["completed"], m["end_reason"]
    assert m["sim_time"] <= 0.9 * own   # not at the edge: a tenth of its duration to spare at least
    assert m["min_robot_separation"] >= TWO_RADII
    assert m["safety_active_fraction"] > 0 and m["safety_infeasible_steps"] == 0


def _robotarium_robot(tmp_path):
    """The shipped robot shrunk to a Robotarium-like footprint of radius 0.1 m (chassis 0.1 m, wheels 0.05 m
    from the centre line), as a URDF of its own."""
    from testbed.worlds.robot import RobotModel, default_model

    text = default_model().urdf.read_text()
    for old, new in (('<cylinder radius="0.15" length="0.08"/>', '<cylinder radius="0.1" length="0.08"/>'),
                     ('<origin xyz="0 0.1 0" rpy="0 0 0"/>', '<origin xyz="0 0.05 0" rpy="0 0 0"/>'),
                     ('<origin xyz="0 -0.1 0" rpy="0 0 0"/>', '<origin xyz="0 -0.05 0" rpy="0 0 0"/>')):
        assert old in text
        text = text.replace(old, new)
    path = tmp_path / "small.urdf"
    path.write_text(text)
    assert build.robot_geometry(RobotModel(path)).body_radius_m == pytest.approx(0.1)
    return path


@pytest.mark.slow
@pytest.mark.parametrize("safety", ["barrier", "none"])
def test_robotarium_comparison_fifty_robots_form_a_tight_grid_without_coming_within_two_radii(tmp_path, safety):
    """The Robotarium comparison (issue 28): 50 robots of radius 0.1 m start on a looser grid (0.45 m, turned
    30°, headings spread) and form a 5 × 10 grid of 0.3 m while its leader drives a circle. Every pair is
    guarded, formation pairs included, so the barrier distance D = 2r + margin + 2l + 2ε must be below the
    0.3 m slots or no filter could let the grid form: l = 0.03 m, margin 0.01 m give D ≈ 0.271 m. With the
    filter no two centres come within 2r over the run (about 0.255 m is the least) and the grid forms
    (final shape error about 4 µm against 1 cm); without it robots pass through each other (about 0.09 m).
    With the shipped robot (radius 0.15 m) the same 0.3 m grid is refused at validation: its slots are not
    more than two radii apart (``testbed.build._check_slots``, tests/scenario/test_formation_clearance.py)."""
    m, rows, cols = 50, 5, 10
    gx, gy = np.meshgrid(np.arange(cols) * 0.45, np.arange(rows) * 0.45)
    xy = np.column_stack([gx.ravel(), gy.ravel()])
    xy -= xy.mean(axis=0)
    turn = np.radians(30.0)
    xy = xy @ np.array([[np.cos(turn), np.sin(turn)], [-np.sin(turn), np.cos(turn)]])
    heading = np.random.default_rng(0).uniform(-180.0, 180.0, m)
    data = {"name": "robotarium", "backend": "kinematic", "duration": 0.95 * 60.0,
            "rates": {"physics_hz": 240, "control_hz": 30},
            "robots": {"count": m, "urdf": str(_robotarium_robot(tmp_path)), "max_speed": 0.5,
                       "start": [[float(x), float(y), float(h)] for (x, y), h in zip(xy, heading)]},
            "formation": {"shape": "grid", "rows": rows, "spacing": 0.3, "normalize_weights": True},
            "coordinator": {"c0": 0.05, "alpha0": 1.0 / m},
            "path": {"type": "circle", "center": [0.0, 2.0], "radius": 2.0, "sweep": 360.0},
            "safety": {"type": safety, **({"look_ahead": 0.03, "margin": 0.01} if safety == "barrier" else {})},
            "recorder": {"video": False}}
    from testbed.scenario import ScenarioError, scenario_from_dict

    shipped = {**data, "robots": {k: v for k, v in data["robots"].items() if k != "urdf"}}
    with pytest.raises(ScenarioError) as refused:
        build.prepare(scenario_from_dict(shipped))
    assert refused.value.field_path == "formation.spacing" and "2 × 0.15" in refused.value.message
    result = run(scenario=scenario_from_dict(data), plots=False)
    metrics = result.metrics
    radius = 0.1
    if safety == "none":
        assert metrics["min_robot_separation"] < 2 * radius - 0.05
        return
    assert metrics["min_robot_separation"] >= 2 * radius
    assert metrics["shape_error_final"] <= 0.01
    assert metrics["safety_infeasible_steps"] == 0 and metrics["safety_active_fraction"] > 0


class FailedRecorder:
    """A barrier filter's ``set_failed`` calls, recorded (the loop's side of the contract)."""

    def __init__(self, inner):
        self.inner, self.calls, self.sim = inner, [], None

    def filter(self, *args):
        return self.inner.filter(*args)

    def set_failed(self, failed):
        self.calls.append((self.sim.steps, failed.copy()))
        self.inner.set_failed(failed)


@pytest.mark.slow
def test_the_loop_tells_the_filter_of_a_failed_robot_once_and_the_others_keep_clear_of_it():
    """paper_fig1 with robot 1 failing at 2 s and the filter on: the loop calls ``set_failed`` once, at the
    step the fault starts, with robot 1 alone marked; no pair comes within two radii (robot 1 stands
    where it failed); without a ``fail`` fault it never calls."""
    from testbed.loop import Simulation
    from testbed.realism import stages
    from testbed.realism.estimators import Sensing

    for faults in ([{"type": "fail", "robot": 1, "at": 2.0}], [{"type": "stall", "robot": 1, "at": 2.0, "duration": 1.0}]):
        scenario = load_scenario("paper_fig1", {"safety.type": "barrier", "duration": 8.0, "recorder.video": False,
                                                "backend": "kinematic", "faults": faults})
        rng = np.random.default_rng(scenario.seed)
        setup = build.prepare(scenario, rng)
        spy = FailedRecorder(setup.safety)
        sim = Simulation(build.make_world(setup), setup.coordinator, setup.tracker, rng, Sensing(), limits=setup.limits,
                         safety=spy, **stages(setup, rng))
        spy.sim = sim
        poses = np.array([sim.step().truth.pose.copy() for _ in range(int(round(scenario.duration / sim.dt)))])
        if faults[0]["type"] == "stall":
            assert spy.calls == []
            continue
        after = int(round(2.0 / sim.dt))
        assert len(spy.calls) == 1 and spy.calls[0][0] == after and spy.calls[0][1].tolist() == [False, True, False]
        assert np.all(poses[after + 1:, 1] == poses[after + 1, 1])   # robot 1 never moves again
        centres = [np.hypot(*(poses[:, i, :2] - poses[:, j, :2]).T).min() for i, j in ((0, 1), (0, 2), (1, 2))]
        assert min(centres) >= TWO_RADII


def test_swap_needs_the_filter():
    """Without a filter the swap's side-by-side pairs pass through each other."""
    result = run(scenario=swap(8, **{"safety.type": "none"}), plots=False)
    assert result.metrics["completed"]
    assert result.metrics["min_robot_separation"] < TWO_RADII - 0.1


@pytest.mark.slow
@pytest.mark.parametrize("count", [10, 100])
def test_swap_completes_with_no_pair_closer_than_two_radii(count):
    result = run(scenario=swap(count), plots=False)
    m = result.metrics
    assert m["completed"], m["end_reason"]
    assert m["min_robot_separation"] >= TWO_RADII - 1e-3
    # each robot ended on its own slot, the far end from where it started
    slots, start = swap_layout(count, 3.0)
    final = result.log["pose"][-1, :, :2] - result.log["leader"][-1]
    assert np.abs(final - slots).max() < 0.1
    assert np.hypot(*(start[:, :2] - slots).T).min() > 1.9
    # the log carries the filter's per-step report
    assert result.log["safety_active"].dtype == bool and result.log["safety_active"].any()
    assert np.all(result.log["safety_correction"][~result.log["safety_active"]] == 0)
    assert np.all(result.log["safety_correction"][result.log["safety_active"]] > 0)


@pytest.mark.slow
def test_swap_on_pybullet_without_robot_contact():
    contacts = RobotContacts()
    result = run(scenario=swap(6, backend="pybullet"), plots=False, observers=[contacts])
    assert result.metrics["completed"], result.metrics["end_reason"]
    assert result.metrics["min_robot_separation"] >= TWO_RADII - 1e-3
    assert contacts.pairs == set()


def test_the_filter_changes_no_command_when_nothing_is_near():
    """Robots a metre apart (the paper's triangle): the filter never acts, and the run with it logs
    bitwise what the run without it logs; without a filter the log has only the columns it had."""
    base = {"recorder.video": False, "duration": 10.0, "backend": "kinematic"}
    plain = run(scenario=load_scenario("paper_fig1", base), plots=False)
    filtered = run(scenario=load_scenario("paper_fig1", {**base, "safety.type": "barrier"}), plots=False)
    assert not filtered.log["safety_active"].any()
    for key, value in plain.log.items():
        assert np.array_equal(value, filtered.log[key]), key
    assert not {"safety_active", "safety_correction", "safety_infeasible"} & set(plain.log)
    assert plain.metrics["safety_active_fraction"] is None and plain.metrics["safety_infeasible_steps"] is None


@pytest.mark.slow
@pytest.mark.parametrize("name", ["carry_triangle", "push_line"])
def test_carry_and_push_complete_with_the_filter_on(name):
    result = run(scenario=load_scenario(name, {"safety.type": "barrier", "recorder.video": False}), plots=False)
    m = result.metrics
    assert m["completed"], m["end_reason"]
    assert not m["payload"]["dropped"]
    if name == "push_line":
        assert m["payload"]["in_goal"]
    assert m["safety_infeasible_steps"] == 0


@pytest.mark.parametrize("setting, field", [("safety.gamma=-1", "safety.gamma"),
                                            ("safety.sensing_radius=0.1", "safety.sensing_radius")])
def test_bad_filter_parameters_exit_2_naming_the_field(tmp_path, setting, field):
    import subprocess
    import sys

    out = tmp_path / "run"
    proc = subprocess.run([sys.executable, "-m", "testbed", "run", "swap", "--set", setting, "--no-video",
                           "--out", str(out)], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert proc.stderr.startswith(f"error: swap: {field}: ") and len(proc.stderr.strip().splitlines()) == 1
    assert not out.exists()


@pytest.mark.slow
def test_the_scenarios_box_obstacles_reach_the_filter_and_a_robot_driven_at_a_wall_stops_short():
    """carry_doorway with the filter: the factory hands the filter the scenario's walls (box obstacles); a
    robot driven at full speed straight at the wall left of the doorway stops with its centre r + margin off
    it, where a filter without the boxes lets it drive into the wall."""
    from controllers.barrier import BarrierFilter
    from controllers.geometry import box_distance
    from testbed.worlds.kinematic import unicycle_step

    setup = build.prepare(load_scenario("carry_doorway", {"safety.type": "barrier", "safety.deadlock_s": None}))
    f = setup.safety
    boxes = np.array(setup.boxes, dtype=float)
    bare = BarrierFilter(robot_radius=f.robot_radius, max_speed=f.max_speed, max_turn_rate=f.max_turn_rate,
                         control_dt=f.dt, deadlock_s=None)
    wall = boxes[np.argmin(np.hypot(boxes[:, 0] - 1.05, boxes[:, 1] - 2.0))]   # centre (1.05, 2.0), 4.9 × 0.2 m
    radius = build.robot_geometry().body_radius_m
    for filt, keeps_off in ((f, True), (bare, False)):
        pose = np.array([[1.0, 1.0, np.pi / 2]])   # below the wall, heading straight at it (+y)
        clearance = []
        for _ in range(int(round(4.0 / filt.dt))):
            result = filt.filter(pose, None, np.array([f.max_speed]), np.zeros(1))
            pose = unicycle_step(pose, np.asarray(result.v, float), np.asarray(result.omega, float), filt.dt)
            clearance.append(box_distance(pose[:, :2], wall[None]).distance[0, 0])
        if keeps_off:
            assert min(clearance) >= radius + f.margin - 1e-9
            # it drove up to the wall (its look-ahead point to the barrier distance) and stopped there
            assert clearance[-1] < f.obstacle_distance + f.look_ahead + 0.02 and abs(result.v[0]) < 1e-3
        else:
            assert min(clearance) < 0
