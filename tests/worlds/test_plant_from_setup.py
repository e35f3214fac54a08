"""The plant ``testbed.build.make_world`` makes from a setup: each backend's world starts at the
setup's start poses with the scenario's control step, and the PyBullet world is handed the
scene (payload at its start placement, obstacles, walls) and a wheel-speed cap that cannot bind
before the loop's own saturation (v_max and ω_max at once). PyBullet itself is replaced by a
stand-in that keeps its arguments: what is checked is what the setup hands over."""

import numpy as np
import pytest

import testbed.worlds.bullet as bullet
from testbed import build
from testbed.errors import DisplayUnavailableError
from testbed.scenario import load_scenario
from testbed.worlds import IdealWorld, KinematicWorld


def _setup(name, **over):
    return build.prepare(load_scenario(name, over), np.random.default_rng(0))


@pytest.mark.parametrize("backend, kind", [("kinematic", KinematicWorld), ("ideal", IdealWorld)],
                         ids=["kinematic", "ideal"])
def test_a_simulator_free_world_starts_at_the_start_poses_with_the_control_step(backend, kind):
    setup = _setup("carry_triangle", **{"backend": backend, "rates.control_hz": 40, "rates.physics_hz": 240})
    world = build.make_world(setup)
    assert type(world) is kind and world.control_dt == pytest.approx(1 / 40, rel=1e-15)
    np.testing.assert_array_equal(world.sense().pose, setup.start_pose)


SCENE = {"backend": "pybullet", "path": {"type": "line", "points": [[1, 2], [5, 5]]},
         "obstacles": [{"at": [3.0, -2.0], "radius": 0.3}, {"box": {"center": [-2.0, 4.0], "size": [1.0, 0.5], "yaw": 20}}]}


class _Recorded:
    def __init__(self, **kwargs):
        self.kwargs = kwargs


def test_the_pybullet_world_gets_the_scene_and_a_wheel_speed_cap_above_what_the_limits_need(monkeypatch):
    monkeypatch.setattr(bullet, "BulletWorld", _Recorded)
    # the plate off the origin and turned (x, y and yaw all differ), a disc and a box in the scene
    setup = _setup("carry_triangle", **SCENE, **{"robots.max_speed": 3.0, "robots.max_turn_rate": 4.0})
    g = setup.geometry
    kwargs = build.make_world(setup).kwargs
    # both wheels' speed at v_max while turning at ω_max: (v + ω·track/2) / r; 1.2 × that, at least 20 rad/s
    need = (3.0 + 0.5 * g.track_width_m * 4.0) / g.wheel_radius_m
    assert need * 1.2 > 20.0                        # the cap is the limits' here, not the floor
    assert kwargs["max_wheel_speed_rad_s"] == pytest.approx(1.2 * need, rel=1e-12)
    rates = setup.scenario.rates
    assert (kwargs["physics_hz"], kwargs["control_hz"]) == (rates.physics_hz, rates.control_hz)
    np.testing.assert_array_equal(kwargs["start_pose"], setup.start_pose)
    assert kwargs["obstacles"] == [tuple(o) for o in setup.obstacles] and len(kwargs["obstacles"]) > 0
    assert kwargs["boxes"] == [tuple(b) for b in setup.boxes] and len(kwargs["boxes"]) == 1
    assert kwargs["gui"] is False and kwargs["robot"] is setup.robot
    p = setup.scenario.payload
    spec = kwargs["payload"]
    assert (spec.mode, spec.size_m, spec.mass_kg, spec.friction) == ("carry", tuple(p.size), p.mass, p.friction)
    assert (spec.x_m, spec.y_m, spec.yaw_rad) == tuple(setup.payload_start)

    assert len({spec.x_m, spec.y_m, spec.yaw_rad}) == 3 and spec.yaw_rad != 0
    slow = _setup("carry_triangle", **SCENE, **{"robots.max_speed": 0.1, "robots.max_turn_rate": 0.1})
    assert build.make_world(slow).kwargs["max_wheel_speed_rad_s"] == 20.0   # the floor


def test_without_a_payload_the_pybullet_world_gets_none_and_a_window_needs_a_display(monkeypatch):
    monkeypatch.setattr(bullet, "BulletWorld", _Recorded)
    setup = _setup("paper_fig2", **{"backend": "pybullet", "payload.mode": "none"})
    assert build.payload_spec(setup) is None and build.make_world(setup).kwargs["payload"] is None
    monkeypatch.delenv("DISPLAY", raising=False)
    with pytest.raises(DisplayUnavailableError) as caught:
        build.make_world(setup, gui=True)
    assert str(caught.value) == "the PyBullet window needs a display, and DISPLAY is not set"
    assert build.make_world(setup).kwargs["gui"] is False          # headless needs none
    monkeypatch.setenv("DISPLAY", ":0")
    assert build.make_world(setup, gui=True).kwargs["gui"] is True
