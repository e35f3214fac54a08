"""The learning environments' contract outside a step's numbers: seeding of the vector env's copies
(``reset()`` continues each copy's generator, a seed restarts it), what ``make_vec`` builds for each
backend and what it passes on, the payload's goal check behind ``success``, the frames
``render`` gives, and the refusals of bad arguments (``testbed.envs.formation``, ``testbed.envs.vector``)."""

from types import SimpleNamespace

import gymnasium
import numpy as np
import pytest

from testbed.envs.formation import FormationEnv
from testbed.envs.vector import FormationVectorEnv, make_vector

NOISY = {"duration": 3.0, "sensing.position_noise": 0.01, "sensing.heading_noise": 0.01}


def episode(vector, seed=None, steps=8):
    obs, _ = vector.reset(seed=seed)
    for _ in range(steps):
        obs, *_ = vector.step(np.zeros(vector.action_space.shape))
    return obs


def test_reset_without_a_seed_continues_each_copys_noise_and_a_seed_restarts_it():
    vector = FormationVectorEnv(2, "paper_fig2", overrides=NOISY)
    first = episode(vector)                        # the first reset() without a seed: the scenario's seed + b
    assert np.array_equal(first, episode(FormationVectorEnv(2, "paper_fig2", overrides=NOISY),
                                         seed=vector.scenario.seed))
    seeded = episode(vector, seed=4)
    again = episode(vector)                        # continues the generators: another episode
    assert not np.array_equal(again, seeded) and not np.array_equal(again, first)
    assert np.array_equal(episode(vector, seed=4), seeded)
    per_copy = episode(vector, seed=[5, 4])        # a list: one seed per copy
    assert np.array_equal(per_copy[1], seeded[0]) and not np.array_equal(per_copy[0], seeded[0])


def test_make_vec_batches_kinematic_runs_and_steps_the_others_one_env_each_with_what_it_was_given():
    one = make_vector(scenario="paper_fig2")
    assert isinstance(one, FormationVectorEnv) and one.num_envs == 1
    batched = make_vector(2, "carry_triangle", backend="kinematic", overrides={"duration": 2.0}, max_episode_steps=5)
    assert isinstance(batched, FormationVectorEnv) and batched.scenario.duration == 2.0
    sync = make_vector(2, "paper_fig2", backend="pybullet", overrides={"duration": 0.5}, reward={"progress": 3.0})
    assert isinstance(sync, gymnasium.vector.SyncVectorEnv)
    for env in sync.envs:
        assert isinstance(env, FormationEnv) and env.scenario.backend == "pybullet"
        assert env.scenario.duration == 0.5 and env.weights["progress"] == 3.0
    sync.close()


def test_success_needs_the_payload_within_the_goal_radius():
    env = FormationEnv("carry_triangle", "pybullet", {"duration": 1.0})
    goal, radius = env.setup.goal, env.scenario.payload.goal_radius

    def at(offset):
        return SimpleNamespace(payload_pose=np.array([*(goal + offset), 0.1, 0, 0, 0, 1.0]))

    assert env._in_goal(at([0.0, 0.0])) and env._in_goal(at([0.0, -0.99 * radius]))
    assert not env._in_goal(at([1.01 * radius, 0.0])) and not env._in_goal(at([0.8 * radius, 0.8 * radius]))
    assert env._in_goal(SimpleNamespace(payload_pose=None))          # no payload: completing is success
    kinematic = FormationEnv("paper_fig2", "kinematic", {"duration": 1.0})
    assert kinematic.setup.goal is None and kinematic._in_goal(at([5.0, 5.0]))


def test_frames_are_the_recorders_picture_in_rgb_after_reset_and_none_without_a_frame_to_draw():
    from testbed.recording.frames import FrameRenderer, RenderScene, Sample
    from testbed.recording.rig import CameraRig

    overrides = {"duration": 1.0, "recorder.width": 64, "recorder.height": 48, "recorder.fps": 12.0}
    env = FormationEnv("paper_fig2", "kinematic", overrides, render_mode="rgb_array")
    assert env.metadata["render_fps"] == 12 and env.render() is None      # nothing to draw before reset
    env.reset(seed=0)
    # the recorder's camera and picture of the same samples: the start state at t = 0, then a step's
    renderer = FrameRenderer(RenderScene.from_setup(env.setup), "tiny", overlays=env.scenario.recorder.overlays)
    rig = CameraRig(renderer.scene, env.scenario.recorder)
    coordinator = env.setup.coordinator
    start = Sample(0.0, env.world.sense().pose, None, coordinator.positions(), coordinator.leader(),
                   float(coordinator.s0), float(coordinator.formation_value))
    first = env.render()
    assert first.shape == (48, 64, 3) and first.dtype == np.uint8 and first.flags.c_contiguous
    rig.advance(start.t, start.centroid_xy)
    bgr = renderer.render(start, rig.camera())
    assert np.array_equal(first, bgr[..., ::-1]) and not np.array_equal(first, bgr)   # the recorder draws BGR
    for _ in range(30):
        env.step(np.array([[1.0, 0.5]] * 3))
    moved = env.render()
    sample = Sample.from_step(env.last_step)
    rig.advance(sample.t, sample.centroid_xy)        # the follow camera moved on by the time between
    assert np.array_equal(moved, renderer.render(sample, rig.camera())[..., ::-1])
    assert not np.array_equal(moved, first)
    renderer.close()
    env.close()
    assert env._renderer is None and env.world is None
    env.close()                                                   # twice is harmless
    plain = FormationEnv("paper_fig2", "kinematic", overrides)
    plain.reset(seed=0)
    assert plain.render() is None                                  # render_mode None draws nothing


def test_bad_arguments_are_refused_naming_what_is_accepted():
    with pytest.raises(ValueError, match="render_mode must be None or 'rgb_array'"):
        FormationEnv("paper_fig2", "kinematic", render_mode="human")
    with pytest.raises(ValueError, match="residual must be None, True or a tracker type name"):
        FormationEnv("paper_fig2", "kinematic", residual=3)
    with pytest.raises(RuntimeError, match="reset"):
        FormationEnv("paper_fig2", "kinematic").step(np.zeros((3, 2)))
    with pytest.raises(ValueError, match="kinematic backend only"):
        FormationVectorEnv(2, "paper_fig2", backend="pybullet")
    with pytest.raises(ValueError, match="residual must be None, True or 'paper'"):
        FormationVectorEnv(2, "paper_fig2", residual="kanayama")


def test_the_final_observation_of_an_ended_copy_is_in_the_observation_space():
    vector = FormationVectorEnv(2, "paper_fig2", overrides={"duration": 0.2})
    vector.reset(seed=0)
    info = {}
    for _ in range(10):
        _, _, terminated, truncated, info = vector.step(np.zeros((2, 3, 2)))
        if truncated.any():
            break
    assert truncated.all() and info["_final_obs"].all()
    for b in range(2):
        assert vector.single_observation_space.contains(info["final_obs"][b])


def test_each_ended_copy_says_why_and_only_the_ended_ones_restart():
    """final_info["reason"]: "duration" for a copy that ran out of time, "" (masked off) for one still
    running, which is not restarted; "completed" for a run that completed; info is {} while no copy ends."""
    vector = FormationVectorEnv(2, "paper_fig2", overrides={"duration": 0.5})   # 24 control steps of 1/48 s
    vector.reset(seed=0)
    nan = np.zeros((2, 3, 2))
    nan[1, 0, 0] = np.nan
    vector.step(nan)                                   # copy 1 diverges and restarts: it is a step behind
    for _ in range(vector.batch.max_steps):
        _, _, terminated, truncated, info = vector.step(np.zeros((2, 3, 2)))
        if truncated.any():
            break
        assert info == {}
    assert truncated.tolist() == [True, False]
    assert info["final_info"]["reason"].tolist() == ["duration", ""]
    assert info["final_info"]["_reason"].tolist() == [True, False] and vector.batch.steps.tolist() == [0, vector.batch.max_steps - 1]
    short = {"duration": 20.0, "path.points": [[-2, 0], [-1.8, 0]], "obstacles": []}
    done = FormationVectorEnv(2, "paper_fig2", overrides=short, residual="paper")
    done.reset(seed=0)
    for _ in range(200):
        _, _, terminated, truncated, info = done.step(np.zeros((2, 3, 2)))
        if terminated.any() or truncated.any():
            break
    assert terminated.all() and not truncated.any()
    assert info["final_info"]["reason"].tolist() == ["completed", "completed"]
