"""Box obstacles and planned paths in whole runs: clearance against hand-computed distances, reactive
avoidance of a wall, the shipped planned scenarios collision-free at 1 cm and completing on PyBullet
without touching a wall (Bullet's contact list, every control step)."""

import json

import numpy as np
import pytest

from controllers import Tracker
from testbed import build
from testbed.log import derived_columns
from testbed.planning import clearance
from testbed.runner import run
from testbed.scenario import load_scenario, scenario_from_dict

R = 0.15   # the robot's body radius (urdf/diff_drive.urdf)


def _two_robots(**changes):
    data = {"backend": "kinematic", "duration": 30.0, "robots": {"count": 2},
            "formation": {"shape": "line", "spacing": 0.6, "axis": "lateral"},
            "path": {"type": "line", "points": [[0, 0], [5, 0]]}}
    data.update(changes)
    return scenario_from_dict(data)


def test_box_clearance_column_against_hand_computed_distances():
    # a 1 × 0.4 m box at (2, 1) turned 90°: it spans x ∈ [1.8, 2.2], y ∈ [0.5, 1.5]; a disc far away
    scenario = _two_robots(obstacles=[{"box": {"center": [2.0, 1.0], "size": [1.0, 0.4], "yaw": 90}},
                                      {"at": [20.0, 20.0], "radius": 0.3}])
    setup = build.prepare(scenario)
    assert build.robot_geometry().body_radius_m == pytest.approx(R)
    positions = np.array([[[2.0, 0.0], [3.0, 3.0]],      # below the face y = 0.5; off the corner (2.2, 1.5)
                          [[1.0, 1.2], [2.2, -1.0]]])    # left of the face x = 1.8; below the corner (2.2, 0.5)
    got = derived_columns(positions, setup)["clearance"]
    hand = np.array([[0.5 - R, np.hypot(0.8, 1.5) - R], [0.8 - R, 1.5 - R]])
    np.testing.assert_allclose(got, hand, atol=1e-12)


def test_box_avoidance_term_is_the_disc_term_at_the_nearest_point():
    # eq. (1) for a box: d and the bearing of the box's nearest point. A point obstacle (radius 0)
    # placed at that nearest point gives the same steering and brake.
    pose = np.array([[0.3, -0.4, 0.7], [1.9, 0.2, -2.0]])
    box = np.array([[1.0, 0.5, 0.6, 0.3, 0.4]])
    from controllers.geometry import box_distance
    nearest = box_distance(pose[:, :2], box).point[:, 0]
    with_box = Tracker(obstacle_distance=2.0, robot_radius=R, boxes=box)
    for i in range(2):
        with_point = Tracker(obstacle_distance=2.0, robot_radius=R, obstacles=nearest[i:i + 1], obstacle_radius=0.0)
        a = with_box.command(pose[i:i + 1], np.zeros((1, 2)), [[2.0, 2.0]], np.zeros((1, 2)))
        b = with_point.command(pose[i:i + 1], np.zeros((1, 2)), [[2.0, 2.0]], np.zeros((1, 2)))
        np.testing.assert_allclose([a.v[0], a.omega[0], a.avoidance[0]], [b.v[0], b.omega[0], b.avoidance[0]],
                                   rtol=1e-12, atol=1e-12)
    # a box beyond d_OA changes nothing, bit for bit
    discs = dict(obstacle_distance=0.6, robot_radius=R, obstacles=[[1.0, 1.0]], obstacle_radius=0.2)
    far = Tracker(**discs, boxes=[[50.0, 0.0, 1.0, 1.0, 0.0]]).command(pose, np.zeros((2, 2)), [[2, 2], [2, 2]],
                                                                       np.zeros((2, 2)))
    near = Tracker(**discs).command(pose, np.zeros((2, 2)), [[2, 2], [2, 2]], np.zeros((2, 2)))
    assert np.array_equal(far.v, near.v) and np.array_equal(far.omega, near.omega)


def test_reactive_avoidance_keeps_the_robots_off_a_wall_in_the_kinematic_world():
    # a wall across the straight path: the leader's path runs through it, the robots must not
    wall = [{"box": {"center": [2.5, 0.0], "size": [0.2, 1.6], "yaw": 0}}]
    avoiding = run(scenario=_two_robots(obstacles=wall, duration=25.0,
                                        tracker={"obstacle_distance": 0.4}))
    assert avoiding.metrics["min_obstacle_clearance"] > 0.0
    # without avoidance the kinematic robots drive straight through it
    blind = run(scenario=_two_robots(obstacles=wall, duration=25.0, tracker={"obstacle_distance": 0.0}))
    assert blind.metrics["min_obstacle_clearance"] < -0.1


def _walls(setup):
    return setup.obstacles, setup.boxes


@pytest.mark.parametrize("name", ["carry_doorway", "push_corridor"])
def test_shipped_planned_paths_are_collision_free_at_every_centimetre(name):
    setup = build.prepare(load_scenario(name))
    plan = setup.plan
    s = np.append(np.arange(0.0, plan.path.length, 0.01), plan.path.length)
    poses = np.column_stack([plan.path.position(s), plan.path.heading(s)])   # frame path: heading = tangent
    discs, boxes = _walls(setup)
    assert clearance(plan.footprint, poses, discs, boxes).min() >= 0.0
    # the footprint is the robots at their slots and the payload: a robot sits on it at the start
    assert plan.footprint.margin == setup.scenario.path.margin
    assert len(plan.footprint.discs) == setup.scenario.robots.count and len(plan.footprint.boxes) == 1
    if name == "carry_doorway":
        # the plate (1.5 m) crosses the 1 m doorway turned at least 55° from the wall
        k = np.argmax(poses[:, 1] > 2.0)
        assert 3.5 < poses[k, 0] < 4.5 and np.sin(poses[k, 2]) > np.sin(np.radians(55))


class WallContacts:
    """Test observer: Bullet's contact points on the walls after every control step (it reads the world)."""

    def __init__(self):
        self.touching = []

    def on_start(self, sim):
        self.world = sim.world

    def on_step(self, step):
        client = self.world.client
        for wall in self.world.box_ids:
            for point in client.getContactPoints(bodyA=wall):
                if point[8] <= 0.0:   # contactDistance: penetrating or touching
                    self.touching.append((step.t, point[2]))

    def on_end(self, sim, outcome):
        pass


@pytest.mark.slow
@pytest.mark.parametrize("name", ["carry_doorway", "push_corridor"])
def test_planned_scenarios_complete_on_pybullet_without_touching_a_wall(name, tmp_path):
    scenario = load_scenario(name, overrides={"recorder.video": False})
    start, goal = scenario.path.start, scenario.path.goal
    contacts = WallContacts()
    result = run(scenario=scenario, out=tmp_path / "r", observers=[contacts], plots=False)
    assert contacts.touching == []
    assert result.metrics["completed"], result.metrics["end_reason"]
    assert result.metrics["payload"]["in_goal"] and not result.metrics["payload"]["dropped"]
    plan = json.loads((tmp_path / "r" / "plan.json").read_text())
    assert plan["start"][:2] == list(start[:2]) and plan["goal"][:2] == list(goal[:2])
    assert plan["length_m"] >= plan["straight_line_m"] > 0
