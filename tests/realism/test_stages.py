"""``testbed.realism.stages``: which realism stages a scenario switches on, and how each is wired
(the fault schedule to the run's geometry and Generator, a failed robot's re-formed F to the
coordinator, the plate correction to the failed robots, the links to the control rate). With every
stage at its default it returns nothing: the loop then runs its original step, bitwise."""

import dataclasses

import numpy as np
import pytest

from controllers.communication import Links
from testbed.build import prepare
from testbed.realism import stages
from testbed.realism.estimators import Ekf, Held
from testbed.realism.faults import FaultSchedule
from testbed.realism.payload import PlateCorrection
from testbed.scenario import load_scenario
from testbed.shapes import formation_over

FAIL = {"type": "fail", "robot": 1, "at": 5.0}
STALL = {"type": "stall", "robot": 0, "at": 2.0, "duration": 1.0}


def _stages(overrides=None, name="carry_triangle", rng=None, **changes):
    setup = prepare(load_scenario(name, overrides or {}))
    if changes:
        setup = dataclasses.replace(setup, **changes)
    return setup, stages(setup, np.random.default_rng(0) if rng is None else rng)


def test_every_stage_at_its_default_is_no_stage():
    for name, overrides in (("carry_triangle", {"backend": "kinematic"}), ("paper_fig2", {}),
                            ("carry_triangle", {"payload.offset_correction": False}), ("push_line", {})):
        assert _stages(overrides, name)[1] == {}, name
    # the delay rounds to no whole control step: still perfect links
    assert _stages({"backend": "kinematic", "communication.delay": 0.004})[1] == {}


def test_the_fault_schedule_gets_the_run_s_geometry_and_generator():
    rng = np.random.default_rng(7)
    setup, out = _stages({"backend": "kinematic", "faults": [STALL]}, rng=rng)
    assert set(out) == {"faults"}
    schedule = out["faults"]
    g = setup.geometry
    assert isinstance(schedule, FaultSchedule) and schedule.rng is rng
    assert [f.type for f in schedule.faults] == ["stall"] and schedule.num_robots == 3
    assert (schedule.wheel_radius_m, schedule.track_width_m, schedule.robot_radius_m) == (
        g.wheel_radius_m, g.track_width_m, g.body_radius_m)
    assert schedule.on_fail is None                      # nothing fails: the formation is never re-formed


def test_a_failed_robot_re_forms_f_over_the_robots_left():
    setup, out = _stages({"backend": "kinematic", "faults": [STALL, FAIL]})
    reformed = []
    coordinator = setup.coordinator
    coordinator.reform = reformed.append                  # what the schedule's on_fail hands on
    failed = np.array([False, True, False])
    out["faults"].on_fail(failed)
    (formation,) = reformed
    expected = formation_over(setup.scenario, setup.formation, np.array([0, 2]))
    assert np.array_equal(formation.live_edges, expected.live_edges)
    assert np.allclose(formation.edge_sq_length, expected.edge_sq_length)
    out["faults"].on_fail(np.ones(3, dtype=bool))        # no robot left: nothing to re-form
    assert len(reformed) == 1


def test_a_coordinator_that_cannot_re_form_gets_no_on_fail():
    class Fixed:   # a lab's coordinator without reform, offsets or rotation
        def positions(self):
            return np.zeros((3, 2))

    _, out = _stages({"backend": "kinematic", "faults": [FAIL]}, coordinator=Fixed())
    assert out["faults"].on_fail is None


def test_the_estimator_is_made_when_the_controllers_do_not_see_what_noisy_sensing_gives():
    assert isinstance(_stages({"backend": "kinematic", "sensing.estimator": "truth"})[1]["estimator"], Held)
    assert isinstance(_stages({"backend": "kinematic", "sensing.estimator": "ekf"})[1]["estimator"], Ekf)
    dropout = {"type": "sensor_dropout", "robot": 0, "at": 1.0, "duration": 1.0}
    _, out = _stages({"backend": "kinematic", "faults": [dropout]})
    assert isinstance(out["estimator"], Held) and set(out) == {"faults", "estimator"}
    assert "estimator" not in _stages({"backend": "kinematic", "faults": [STALL]})[1]
    # plain noisy sensing is drawn by the loop itself (the testbed's model before estimators)
    assert _stages({"backend": "kinematic", "sensing.position_noise": 0.01})[1] == {}


def test_the_plate_correction_starts_from_the_plate_s_offset_on_the_decks():
    setup, out = _stages()                                # pybullet carry, offset_correction on
    assert set(out) == {"goal_shift"}
    shift = out["goal_shift"]
    assert isinstance(shift, PlateCorrection) and shift.path_length == setup.path.length
    offset = setup.payload_start[:2] - setup.start_pose[:, :2].mean(axis=0)
    assert np.array_equal(shift.start_offset, offset)
    assert shift.failed is None and shift.coordinator is None
    stalled = _stages({"faults": [STALL]})[1]["goal_shift"]
    assert stalled.failed is None and stalled.coordinator is None   # no fail fault: the robots all carry
    assert load_scenario("push_line").payload.offset_correction and _stages(name="push_line")[1] == {}   # a crate


def test_after_a_failure_the_plate_correction_follows_the_robots_left():
    setup, out = _stages({"faults": [STALL, FAIL]})
    shift = out["goal_shift"]
    assert shift.failed is out["faults"].failed           # the schedule's mask, updated in place
    assert shift.coordinator is setup.coordinator

    class NoRotation:   # offsets but no rotation: the correction cannot place the robots left
        offsets = np.zeros((3, 2))

        def positions(self):
            return np.zeros((3, 2))

    kept = _stages({"faults": [FAIL]}, coordinator=NoRotation())[1]["goal_shift"]
    assert kept.failed is None and kept.coordinator is None


@pytest.mark.parametrize("overrides", [{"communication.delay": 0.1}, {"communication.loss": 0.05},
                                       {"communication.range": 3.0}], ids=["delay", "loss", "range"])
def test_imperfect_links_are_made_at_the_control_rate(overrides):
    base = {"backend": "kinematic", "rates.control_hz": 20.0, "communication.model": "gilbert_elliott",
            "communication.burst": 3.0}
    rng = np.random.default_rng(1)
    setup, out = _stages({**base, **overrides}, rng=rng)
    links = out["links"]
    assert isinstance(links, Links) and set(out) == {"links"}
    c = setup.scenario.communication
    for channel in (links.up, links.down):
        assert channel.dt == 0.05 and channel.delay_steps == round(c.delay * 20.0) and channel.loss == c.loss
        assert (channel.model, channel.burst, channel.range_m, channel.rng) == ("gilbert_elliott", 3.0, c.range, rng)
    assert np.array_equal(links.reference_position, setup.coordinator.positions())
    assert np.all(links.down.held[:, 2:] == 0.0)          # the references start at rest
