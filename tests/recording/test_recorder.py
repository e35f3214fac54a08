"""Recorder: frame count and size in both formats, frames that show the run, workers that agree
with inline rendering, a run that is the same with or without it, stills, and every way a run
can end (interrupted, an exception, a dead worker) leaving a playable video."""

from __future__ import annotations

import dataclasses
import os
import signal
import subprocess
import sys
import textwrap
import time

import cv2
import numpy as np
import pytest

from testbed.build import make_world, prepare
from testbed.loop import Simulation
from testbed.recording.camera import Camera, egl_plugin_path
from testbed.recording.frames import FrameRenderer, RenderScene, Sample
from testbed.recording.recorder import StillsRecorder, VideoRecorder, snapshot_name
from testbed.recording.rig import OVERHEAD_REACH, CameraRig
from testbed.recording.video import VideoWriter, iter_frames, probe_video
from testbed.scenario import ScenarioError, scenario_from_dict

SIZE = (160, 120)


def _scenario(backend="kinematic", duration=2.0, **recorder):
    data = {
        "backend": backend,
        "duration": duration,
        "path": {"type": "line", "points": [[0, 0], [4, 0]]},
        "coordinator": {"c0": 0.4},
        "obstacles": [{"at": [1.6, 0.9], "radius": 0.2}],
        "recorder": {"width": SIZE[0], "height": SIZE[1], "fps": 30, "workers": 0, "renderer": "tiny",
                     "camera": "top", **recorder},
    }
    if backend == "pybullet":
        data["payload"] = {"mode": "carry"}
    return scenario_from_dict(data)


class Trace:
    """Every logged pose of the run, as bytes."""

    def __init__(self):
        self.chunks = []

    def on_start(self, sim):
        pass

    def on_step(self, step):
        self.chunks.append(step.truth.pose.tobytes())
        if step.payload_pose is not None:
            self.chunks.append(np.asarray(step.payload_pose).tobytes())

    def on_end(self, sim, outcome):
        pass


class AtStep:
    """Calls ``action(recorder)`` on step ``index``."""

    def __init__(self, index, action):
        self.index, self.action, self.recorder = index, action, None

    def on_start(self, sim):
        pass

    def on_step(self, step):
        if step.index == self.index:
            self.action(self.recorder)

    def on_end(self, sim, outcome):
        pass


def _run(scenario, directory=None, *, extra=(), **recorder_kwargs):
    """(recorder or None, outcome, trace bytes) of one run."""
    setup = prepare(scenario)
    world = make_world(setup)
    sim = Simulation(world=world, coordinator=setup.coordinator, tracker=setup.tracker,
                     rng=np.random.default_rng(scenario.seed))
    if directory is not None:
        directory.mkdir(parents=True, exist_ok=True)
    recorder = None if directory is None else VideoRecorder(setup, directory, scenario.recorder, **recorder_kwargs)
    trace = Trace()
    for observer in extra:
        observer.recorder = recorder
    try:
        outcome = sim.run(scenario.duration, [o for o in (recorder, trace, *extra) if o is not None])
    finally:
        world.close()
    return recorder, outcome, b"".join(trace.chunks)


def _frames(path):
    return np.array(list(iter_frames(path)))


@pytest.mark.slow
@pytest.mark.parametrize("suffix, speed", [("mp4", 1.0), ("webm", 2.0)])
def test_video_has_duration_fps_over_speed_frames_that_show_the_moving_formation(tmp_path, suffix, speed):
    # 320 × 240: at 160 × 120 the legend (its scale bar row) covers the robots' lane
    scenario = _scenario(duration=3.0, format=suffix, speed=speed, fps=20, width=320, height=240)
    recorder, outcome, _ = _run(scenario, tmp_path)
    info = probe_video(tmp_path / f"video.{suffix}")
    expected = outcome.sim_time * 20 / speed
    assert abs(info.frame_count - expected) <= 1
    assert info.frame_count == recorder.frames_written and recorder.frames_dropped == 0
    assert (info.width_px, info.height_px) == (320, 240)
    frames = _frames(recorder.path)
    assert min(frame.std() for frame in frames) > 5  # not blank
    # robot 0 (its blue chassis, ROBOT_BGR[0]) moves right along the line: its mean column grows
    blue = [np.nonzero((f[..., 0] > 130) & (f[..., 1] > 50) & (f[..., 1] < 150) & (f[..., 2] < 90))[1].mean()
            for f in frames]
    assert blue[-1] > blue[0] + 10
    assert np.abs(frames[-1].astype(int) - frames[0]).mean() > 0.5


@pytest.mark.slow
def test_two_workers_render_the_same_frames_as_the_main_process(tmp_path, monkeypatch):
    # keyframes by frame count only: the writer also forces one after max_fragment_wall_s of wall time,
    # which differs between the two runs (and more on a loaded machine), and the frames coded after
    # another keyframe decode a little differently (up to 5.7 of 255 measured under load)
    init = VideoWriter.__init__
    monkeypatch.setattr(VideoWriter, "__init__",
                        lambda self, *args, **kw: init(self, *args, **{**kw, "max_fragment_wall_s": float("inf")}))
    scenario = _scenario(duration=1.5, camera="follow")
    inline, _, _ = _run(scenario, tmp_path / "inline", stills=False)
    parallel_scenario = scenario.replace(recorder=dataclasses.replace(scenario.recorder, workers=2))
    parallel, _, _ = _run(parallel_scenario, tmp_path / "parallel", stills=False)
    a, b = _frames(inline.path), _frames(parallel.path)
    assert len(a) == len(b) == inline.frames_written == parallel.frames_written == 45
    # same renders in the same order, coded with the same frame types: the decoded pictures agree
    difference = np.abs(a.astype(int) - b).mean(axis=(1, 2, 3))
    assert difference.max() < 3.0, difference   # of 255: encoder noise, not another picture


@pytest.mark.slow
def test_the_run_is_bitwise_the_same_with_and_without_the_recorder(tmp_path):
    # pybullet, rendering in this very process (workers: 0) with the best renderer available
    scenario = _scenario("pybullet", duration=1.0, renderer="auto", camera="follow", snapshots=[0.5])
    _, outcome_bare, bare = _run(scenario)
    recorder, outcome_recorded, recorded = _run(scenario, tmp_path)
    assert recorder.frames_written > 25
    assert outcome_bare == outcome_recorded
    assert len(bare) > 1000 and bare == recorded


@pytest.mark.slow
def test_snapshots_and_the_composite_are_written_at_the_requested_size(tmp_path):
    scenario = _scenario(duration=3.0, camera="follow", snapshots=[0.5, 2.0, 3.0, 99.0])
    recorder, _, _ = _run(scenario, tmp_path)
    names = sorted(p.name for p in recorder.stills.written)
    assert names == sorted([snapshot_name(0.5), snapshot_name(2.0), snapshot_name(3.0), "formation_composite.png"])
    assert snapshot_name(2.0) == "snapshot_2s.png" and not (tmp_path / snapshot_name(99.0)).exists()
    for name in names:
        image = cv2.imread(str(tmp_path / name))
        assert image.shape == (SIZE[1], SIZE[0], 3) and image.std() > 5
    # a snapshot is the frame the video shows at that time: at 2 s, of all the (compressed)
    # frames, frame 60 (30 fps) is the one it looks most like
    frames = _frames(recorder.path).astype(int)
    snapshot = cv2.imread(str(tmp_path / snapshot_name(2.0))).astype(int)
    difference = np.abs(frames - snapshot).mean(axis=(1, 2, 3))
    assert abs(int(np.argmin(difference)) - 60) <= 1, difference.round(2)


def test_composite_shows_the_formation_at_moments_spread_along_the_path(tmp_path):
    scenario = _scenario(duration=6.0, overlays=False)
    setup = prepare(scenario)
    world = make_world(setup)
    sim = Simulation(world=world, coordinator=setup.coordinator, tracker=setup.tracker, rng=np.random.default_rng(0))
    stills = StillsRecorder(setup, tmp_path, scenario.recorder, moments=4)
    sim.run(scenario.duration, [stills])
    picks = stills.moment_indices()
    s0 = [stills.history[i].s0 for i in picks]
    assert len(picks) == 4 and np.all(np.diff(s0) > 0.1)
    assert stills.history[picks[-1]].t == (sim.steps - 1) * sim.dt  # the last step
    assert len(stills.history) <= 1002
    composite = cv2.imread(str(tmp_path / "formation_composite.png"))
    assert composite.shape == (SIZE[1], SIZE[0], 3)
    # robots are drawn wherever they were at each moment: body pixels (blue chassis) reach from
    # the first moment's robots to the last one's
    camera = Camera.top(stills.scene.bbox_xy(), width_px=SIZE[0], height_px=SIZE[1], margin=0.12)
    first, last = (camera.project(np.c_[stills.history[i].robot_pose[:, :2], np.zeros(3)])[0][:, 0]
                   for i in (picks[0], picks[-1]))
    background = composite[5, 5].astype(int)
    changed = np.nonzero(np.abs(composite.astype(int) - background).max(axis=2) > 20)[1]
    assert changed.min() < first.min() + 3 and changed.max() > last.max() - 3


@pytest.mark.slow
def test_an_interrupted_run_leaves_a_video_that_plays_to_its_last_frame(tmp_path):
    scenario = _scenario(duration=4.0, workers=2)
    stop = AtStep(40, lambda recorder: os.kill(os.getpid(), signal.SIGINT))
    recorder, outcome, _ = _run(scenario, tmp_path, extra=[stop])
    assert outcome.interrupted
    info = probe_video(recorder.path)
    assert info.frame_count == recorder.frames_written > 0
    assert abs(info.frame_count - outcome.sim_time * 30) <= 1 + recorder.frames_dropped
    assert (tmp_path / "formation_composite.png").exists()


@pytest.mark.slow
def test_an_exception_mid_run_closes_the_video_and_stops_the_workers(tmp_path):
    scenario = _scenario(duration=4.0, workers=2)
    workers = []

    def fail(recorder):
        workers.extend(recorder._pool.processes)
        raise RuntimeError("a bug elsewhere")

    with pytest.raises(RuntimeError, match="a bug elsewhere"):
        _run(scenario, tmp_path, extra=[AtStep(30, fail)])
    assert probe_video(tmp_path / "video.mp4").frame_count > 0
    assert len(workers) == 2 and not any(p.is_alive() for p in workers)


@pytest.mark.slow
def test_workers_ignore_sigint_so_a_ctrl_c_does_not_cost_frames(tmp_path):
    scenario = _scenario(duration=2.0, workers=2)

    def ctrl_c_to_workers(recorder):
        for process in recorder._pool.processes:
            os.kill(process.pid, signal.SIGINT)

    recorder, outcome, _ = _run(scenario, tmp_path, extra=[AtStep(1, ctrl_c_to_workers)], stills=False)
    assert outcome.reason == "duration" and recorder.error is None
    assert probe_video(recorder.path).frame_count == recorder.frames_written == 60


@pytest.mark.slow
def test_a_dead_worker_stops_the_recording_not_the_run(tmp_path):
    scenario = _scenario(duration=3.0, workers=1)
    _, bare_outcome, bare = _run(scenario)

    def kill(recorder):
        os.kill(recorder._pool.processes[0].pid, signal.SIGKILL)

    with pytest.warns(RuntimeWarning, match="died"):
        recorder, outcome, recorded = _run(scenario, tmp_path, extra=[AtStep(40, kill)], stills=False)
    assert outcome == bare_outcome and recorded == bare
    assert "died" in recorder.error
    if recorder.frames_written:
        assert probe_video(recorder.path).frame_count == recorder.frames_written
    else:
        assert not recorder.path.exists()


_ORPHAN_SCRIPT = textwrap.dedent(
    """
    import sys, time
    import numpy as np
    sys.path.insert(0, sys.argv[1])
    from test_recorder import _scenario, prepare, make_world, Simulation, VideoRecorder, Trace

    if __name__ == "__main__":
        scenario = _scenario(workers=2)
        setup = prepare(scenario)
        sim = Simulation(world=make_world(setup), coordinator=setup.coordinator, tracker=setup.tracker,
                         rng=np.random.default_rng(0))
        recorder = VideoRecorder(setup, sys.argv[2], scenario.recorder)
        recorder.on_start(sim)
        for _ in range(10):
            recorder.on_step(sim.step())
        print(*[p.pid for p in recorder._pool.processes], flush=True)
        time.sleep(60)
    """
)


def _running(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as stat:
            return stat.read().rsplit(")", 1)[1].split()[0] not in ("Z", "X")
    except FileNotFoundError:
        return False


@pytest.mark.slow
def test_workers_exit_when_the_main_process_is_killed(tmp_path):
    parent = subprocess.Popen([sys.executable, "-c", _ORPHAN_SCRIPT, str(os.path.dirname(__file__)), str(tmp_path)],
                              stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    try:
        pids = [int(pid) for pid in parent.stdout.readline().split()]
        assert len(pids) == 2 and all(_running(pid) for pid in pids)
    finally:
        parent.kill()
        parent.wait()
    deadline = time.monotonic() + 10.0
    while any(_running(pid) for pid in pids) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not any(_running(pid) for pid in pids)


def test_odd_frame_sizes_are_refused_before_the_run():
    with pytest.raises(ScenarioError, match="recorder.width: must be even"):
        _scenario(width=161)                     # the scenario check, before any directory exists
    scenario = _scenario()
    odd = dataclasses.replace(scenario.recorder, height=121)
    with pytest.raises(ValueError, match="recorder.height"):
        VideoRecorder(prepare(scenario), ".", odd)  # and the recorder itself, for direct users


@pytest.mark.parametrize("view_height", [None, 3.0])
def test_the_overhead_camera_looks_straight_down_on_the_smoothed_centroid(view_height):
    """Straight down, +y up, the image's height spanning view_height of ground (default
    2 · OVERHEAD_REACH formation radii), and centred on the follow smoother's point."""
    scenario = _scenario(camera="overhead", view_height=view_height)
    scene = RenderScene.from_setup(prepare(scenario))
    rig = CameraRig(scene, scenario.recorder)
    start = scene.start_pose[:, :2].mean(axis=0)
    for t in np.arange(0.0, 3.0, 1 / 30):   # the centroid moving at 0.5 m/s along +x
        rig.advance(t, start + [0.5 * t, 0.0])
    camera = rig.camera()
    centre = np.r_[start + [0.5 * (t - 0.5), 0.0], 0.0]   # 0.5 s behind (FOLLOW_TIME_CONSTANT_S)
    np.testing.assert_allclose(camera.target, centre, atol=2e-3)
    np.testing.assert_allclose(camera.eye[:2], camera.target[:2])
    assert camera.up == (0.0, 1.0, 0.0) and camera.eye[2] > 0.0
    span = 2.0 * OVERHEAD_REACH * scene.formation_radius_m() if view_height is None else view_height
    pixels, ok = camera.project(np.array([centre + [0.0, 0.5 * span, 0.0], centre - [0.0, 0.5 * span, 0.0],
                                          centre + [0.1, 0.0, 0.0]]))
    assert ok.all()
    np.testing.assert_allclose(pixels[:2, 1], [-0.5, SIZE[1] - 0.5], atol=1e-6)   # the image's top and bottom edges
    assert pixels[2, 0] > pixels[0, 0] and pixels[2, 1] == pytest.approx(0.5 * SIZE[1] - 0.5)   # +x to the right


def test_interpolated_headings_turn_the_short_way():
    a = Sample(0.0, np.array([[0.0, 0.0, 3.0]]), None, np.zeros((1, 2)), np.zeros(2), 0.0, 1.0)
    b = Sample(1.0, np.array([[1.0, 2.0, -3.0]]), None, np.ones((1, 2)), np.ones(2), 1.0, 0.0)
    mid = a.toward(b, 0.5)
    np.testing.assert_allclose(mid.robot_pose[0, :2], [0.5, 1.0])
    assert abs(abs(mid.robot_pose[0, 2]) - np.pi) < 1e-12  # through ±π, not through 0
    assert mid.t == 0.5 and mid.s0 == 0.5 and mid.formation_value == 0.5


@pytest.mark.skipif(egl_plugin_path() is None, reason="pybullet ships no EGL plugin here")
def test_the_ground_is_painted_the_same_under_egl_and_tiny():
    # EGL's shadow map once darkened a rendered ground box beyond a false straight edge. The
    # recorder now paints the ground itself (testbed.recording.ground) where no body is, so an
    # empty scene is the same picture whichever renderer drew the (absent) bodies.
    scene = RenderScene.from_setup(prepare(_scenario()))
    egl = FrameRenderer(scene, "egl")
    tiny = FrameRenderer(scene, "tiny")
    try:
        if egl.kind != "egl":
            pytest.skip(egl.note)
        egl.hide()
        tiny.hide()
        for target, elevation, azimuth in [((0, 0, 0), 25, -90), ((0, 0, 0), 40, 135), ((3, 2, 0), 60, 0)]:
            camera = Camera.follow(target, distance_m=5, elevation_deg=elevation, azimuth_deg=azimuth,
                                   width_px=SIZE[0], height_px=SIZE[1])
            (a, covered_a), (b, covered_b) = egl.render_layers(camera), tiny.render_layers(camera)
            ground = ~covered_a & ~covered_b        # the obstacle is drawn by each renderer its own way
            assert ground.mean() > 0.9 and np.array_equal(a[ground], b[ground])
    finally:
        egl.close()
        tiny.close()


@pytest.mark.slow
def test_a_script_without_a_main_guard_records_video(tmp_path):
    """Render workers must not re-run the user's script: a plain script (here fed on stdin, no
    ``if __name__ == "__main__":``) still gets its video."""
    out = tmp_path / "run"
    code = textwrap.dedent(f"""
        from testbed import load_scenario, run
        result = run(scenario=load_scenario("paper_fig2", {{"duration": 2, "recorder.width": 160,
                                                           "recorder.height": 120}}), out={str(out)!r})
        print(result.metrics["video"]["frames"])
    """)
    proc = subprocess.run([sys.executable, "-"], input=code, capture_output=True, text=True, timeout=120, check=False)
    assert proc.returncode == 0, proc.stderr
    assert int(proc.stdout.strip().splitlines()[-1]) == 60
    assert probe_video(out / "video.mp4").frame_count == 60


def test_a_frame_is_never_submitted_over_a_shared_slot_still_unwritten(tmp_path):
    """Render workers write frame k into slot k mod max_pending of one shared array: with
    max_pending frames in flight and none back, the next frame is refused (the recording stops)
    rather than handed to a worker that would overwrite a frame not yet in the video."""

    class NothingComesBack:
        def __init__(self):
            self.submitted = []

        def submit(self, index, sample, camera):
            self.submitted.append(index)

        def get(self, timeout_s):
            return None

    setup = prepare(_scenario(workers=2))
    recorder = VideoRecorder(setup, tmp_path, stills=False, max_pending=3)
    recorder._pool = pool = NothingComesBack()
    camera = recorder.rig.camera()
    sample = Sample(0.0, setup.start_pose.copy(), None, setup.start_pose[:, :2], np.zeros(2), 0.0, 0.0)
    for _ in range(3):
        recorder._emit(sample, camera)
    with pytest.raises(RuntimeError, match="stalled"):
        recorder._emit(sample, camera)
    assert pool.submitted == [0, 1, 2]
