"""More of the learning environments' contract: which renderer draws the frames (``auto`` is the
tiny renderer, without trying EGL; a chosen one is used), the overlays setting, the payload drawn
from the first frame, the goal region's rim, and what ``make_vec`` passes to the batched env."""

import numpy as np
import pytest

from testbed.envs.formation import FormationEnv
from testbed.envs.vector import FormationVectorEnv, make_vector

SMALL = {"duration": 1.0, "recorder.width": 64, "recorder.height": 48}


def _first_frame(scenario, backend, overrides):
    env = FormationEnv(scenario, backend, overrides, render_mode="rgb_array")
    env.reset(seed=0)
    return env, env.render()


def test_auto_draws_with_the_tiny_renderer_and_a_chosen_renderer_is_the_one_used(monkeypatch):
    env, _ = _first_frame("paper_fig2", "kinematic", SMALL | {"recorder.renderer": "auto"})
    assert env._renderer.kind == "tiny" and env._renderer.note == ""     # no EGL attempt, no fallback note
    env.close()
    import testbed.recording.frames as frames

    asked = []

    class Chosen(Exception):
        pass

    def recording_renderer(scene, renderer, **kwargs):   # the choice passed on (EGL itself is not needed here)
        asked.append(renderer)
        raise Chosen

    monkeypatch.setattr(frames, "FrameRenderer", recording_renderer)
    for choice in ("egl", "tiny"):
        env = FormationEnv("paper_fig2", "kinematic", SMALL | {"recorder.renderer": choice}, render_mode="rgb_array")
        env.reset(seed=0)
        with pytest.raises(Chosen):
            env.render()
        env.close()
    assert asked == ["egl", "tiny"]


def _recorders_start_frame(env, overlays):
    from testbed.recording.frames import FrameRenderer, RenderScene, Sample
    from testbed.recording.rig import CameraRig

    renderer = FrameRenderer(RenderScene.from_setup(env.setup), "tiny", overlays=overlays)
    rig = CameraRig(renderer.scene, env.scenario.recorder)
    coordinator = env.setup.coordinator
    start = Sample(0.0, env.world.sense().pose, env.world.payload_pose(), coordinator.positions(), coordinator.leader(),
                   float(coordinator.s0), float(coordinator.formation_value))
    rig.advance(start.t, start.centroid_xy)
    image = renderer.render(start, rig.camera())[..., ::-1]
    renderer.close()
    return image


def test_overlays_off_draws_the_scene_alone():
    env, frame = _first_frame("paper_fig2", "kinematic", SMALL | {"recorder.overlays": False})
    assert np.array_equal(frame, _recorders_start_frame(env, overlays=False))
    assert not np.array_equal(frame, _recorders_start_frame(env, overlays=True))
    env.close()


def test_the_first_frame_of_a_carry_shows_the_plate_where_it_is():
    env, frame = _first_frame("carry_triangle", "pybullet", SMALL)
    assert env.world.payload_pose() is not None
    assert np.array_equal(frame, _recorders_start_frame(env, overlays=env.scenario.recorder.overlays))
    env.close()


def test_the_goal_region_includes_its_rim():
    """As the metrics' ``in_goal``: error ≤ goal_radius (0.25 m and an offset of 0.25 m, both exact)."""
    from types import SimpleNamespace

    env = FormationEnv("carry_triangle", "pybullet", {"duration": 1.0, "payload.goal_radius": 0.25})
    goal = env.setup.goal
    on_rim = SimpleNamespace(payload_pose=np.array([goal[0] + 0.25, goal[1], 0.1, 0, 0, 0, 1.0]))
    assert float(np.hypot(*(on_rim.payload_pose[:2] - goal))) == 0.25 and env._in_goal(on_rim)


def test_make_vec_passes_the_env_arguments_to_the_batched_env():
    vector = make_vector(2, "paper_fig2", reward={"progress": 3.0}, neighbours=1, obstacles=0)
    assert isinstance(vector, FormationVectorEnv)
    assert vector.weights["progress"] == 3.0 and vector.single_observation_space.shape == (3, 12 + 4)
