"""metrics.json's ``faults`` and ``warnings`` (``testbed.metrics.fault_effects``) from rows built by
hand: each fault's window and seconds active, its worst shape error, ρ and payload offset while
active and their rise over the step before it switched on, and one warning per fault that never
came or did nothing (a push below the plate's friction limit named). The runs in
tests/runs/test_fault_effects.py check the same on pybullet, with margins; these pin the numbers."""

from __future__ import annotations

import numpy as np
import pytest

from testbed import build
from testbed.metrics import fault_effects

DT = 0.1   # control_hz 10; completion.tolerance 0.05: "no effect" is a rise below 0.01 m
FAULTS = [
    {"type": "stall", "robot": 1, "at": 0.3, "duration": 0.3},             # rows 3–5
    {"type": "push", "at": 0.2, "duration": 0.3, "force": [3.0, 4.0, 0.0]},  # rows 2–4: 5 N, no effect
    {"type": "fail", "robot": 2, "at": 0.6},                               # rows 6–9
    {"type": "stall", "robot": 0, "at": 0.95, "duration": 0.5},           # never: the run ends at 0.9 s
    {"type": "wheel_noise", "robot": 0, "std": 0.1},                      # from row 0, to the end
]


def _setup(faults=FAULTS, **overrides):
    from testbed.scenario import load_scenario

    return build.prepare(load_scenario("carry_triangle", {"rates.control_hz": 10, "duration": 5.0, "faults": faults,
                                                          **overrides}))


def _log():
    rows = 10
    active = np.zeros((rows, len(FAULTS)), dtype=bool)
    active[3:6, 0] = True
    active[2:5, 1] = True
    active[6:, 2] = True
    active[:, 4] = True
    shape = np.array([0.010, 0.012, 0.013, 0.050, 0.200, 0.100, 0.020, 0.030, 0.025, 0.022])
    rho = np.zeros((rows, 3))
    rho[:, 0] = [0.01, 0.01, 0.01, 0.02, 0.03, 0.15, 0.02, 0.02, 0.02, 0.02]   # the worst robot per row
    rho[:, 1] = [0.00, 0.00, 0.00, 0.01, 0.09, 0.01, 0.01, 0.01, 0.08, 0.01]
    return {"fault_active": active, "shape_error": shape, "rho": rho}


OFFSET = np.array([0.00, 0.00, 0.001, 0.004, 0.006, 0.003, 0.002, 0.09, 0.05, 0.05])


def test_each_fault_s_window_and_its_effects_while_active():
    entries, warnings = fault_effects(_log(), _setup(), OFFSET, 0.9)
    stall, push, fail, late, noise = entries
    assert stall == {"type": "stall", "robot": 1, "label": "stall r1", "at": 0.3, "until": pytest.approx(0.6),
                     "active_s": pytest.approx(0.3), "shape_error_max": 0.2, "payload_offset_max": 0.006,
                     "rho_max": 0.15, "shape_error_rise": pytest.approx(0.2 - 0.013),
                     "payload_offset_rise": pytest.approx(0.006 - 0.001), "rho_rise": pytest.approx(0.15 - 0.01)}
    assert push["force"] == [3.0, 4.0, 0.0] and push["robot"] is None and push["label"] == "push payload"
    assert push["shape_error_max"] == 0.2 and push["shape_error_rise"] == pytest.approx(0.2 - 0.012)
    # a fail lasts to the end of the run (its window has no end); its rises over row 5
    assert (fail["until"], fail["active_s"]) == (None, pytest.approx(0.4))
    assert fail["shape_error_max"] == 0.03 and fail["shape_error_rise"] == pytest.approx(0.03 - 0.1)
    assert fail["payload_offset_max"] == 0.09 and fail["rho_max"] == 0.08 and fail["rho_rise"] == pytest.approx(0.08 - 0.15)
    # never active: its window as given, no effects
    assert late == {"type": "stall", "robot": 0, "label": "stall r0", "at": 0.95, "until": pytest.approx(1.45),
                    "active_s": 0.0, "shape_error_max": None, "payload_offset_max": None, "rho_max": None,
                    "shape_error_rise": None, "payload_offset_rise": None, "rho_rise": None}
    # on from row 0: the rise is over row 0 itself (there is no step before it)
    assert noise["until"] is None and noise["active_s"] == pytest.approx(1.0)
    assert noise["shape_error_rise"] == pytest.approx(0.2 - 0.010) and noise["payload_offset_rise"] == 0.09
    assert warnings == ["fault 3 (stall r0) was never active: it starts at 0.95 s and the run ended at 0.9 s"]


def test_a_fault_without_effect_is_warned_about_a_push_below_the_friction_limit_named():
    log = _log()
    log["shape_error"] = np.full(10, 0.02)
    log["rho"] = np.full((10, 3), 0.01)
    offset = np.full(10, 0.001)
    offset[3] = 0.0109                                        # the stall's offset rose 0.0099 m: below 0.01
    entries, warnings = fault_effects(log, _setup(), offset, 0.9)
    limit = 0.8 * 2.0 * 9.81
    quiet = "the shape error, ρ_i and the payload offset rose less than 1 cm while it was active"
    assert warnings == [
        f"fault 0 (stall r1) had no effect: {quiet}",
        f"fault 1 (push payload) had no effect: {quiet}; its 5 N is below the payload's friction limit "
        f"(about μ m g = {limit:.3g} N)",
        f"fault 2 (fail r2) had no effect: {quiet}",
        "fault 3 (stall r0) was never active: it starts at 0.95 s and the run ended at 0.9 s",
        f"fault 4 (wheel_noise r0) had no effect: {quiet}"]
    assert entries[0]["payload_offset_rise"] == pytest.approx(0.0099)
    offset[3] = 0.0111                                        # 0.0101 m: an effect
    assert not any(w.startswith("fault 0 ") for w in fault_effects(log, _setup(), offset, 0.9)[1])


def test_a_push_at_or_above_the_friction_limit_or_on_a_robot_gets_no_friction_note():
    faults = [{"type": "push", "at": 0.2, "duration": 0.3, "force": [15.0, 9.0, 0.0]},   # 17.5 N horizontal
              {"type": "push", "robot": 1, "at": 0.2, "duration": 0.3, "force": [3.0, 0.0, 0.0]},
              {"type": "push", "at": 0.2, "duration": 0.3, "force": [0.0, 0.0, -50.0]}]    # straight down: 0 N
    active = np.zeros((10, 3), dtype=bool)
    active[2:5] = True
    log = {"fault_active": active, "shape_error": np.full(10, 0.02), "rho": np.full((10, 3), 0.01)}
    _, warnings = fault_effects(log, _setup(faults), None, 0.9)
    assert [w.endswith("while it was active") for w in warnings] == [True, True, False]
    assert warnings[2].endswith("its 0 N is below the payload's friction limit (about μ m g = 15.7 N)")


def test_missing_series_leave_their_effects_null_and_a_nan_row_is_skipped():
    log = _log()
    log["shape_error"] = log["shape_error"].copy()
    log["shape_error"][4] = np.nan                            # a diverged step inside the stall
    log["rho"] = np.zeros((0, 0))
    entries, _ = fault_effects(log, _setup(), None, 0.9)
    stall = entries[0]
    assert stall["shape_error_max"] == 0.1 and stall["shape_error_rise"] == pytest.approx(0.1 - 0.013)
    assert stall["rho_max"] is None and stall["payload_offset_max"] is None and stall["payload_offset_rise"] is None
    assert fault_effects(log, _setup(), np.zeros(0), 0.9)[0][0]["payload_offset_max"] is None
    none_active, warnings = fault_effects({"shape_error": np.zeros(10)}, _setup(), None, 0.9)   # no fault_active
    assert all(e["active_s"] == 0.0 and e["shape_error_max"] is None for e in none_active)
    assert len(warnings) == len(FAULTS) and all("never active" in w for w in warnings)
    assert fault_effects({}, _setup([]), None, 0.0) == ([], [])
