"""Milliseconds per rendered frame, tiny vs egl, and frames/s with 1 and 2 worker processes.

    python benchmarks/bench_render.py [--reps 12] [--seconds 4]

The scene is like a run's: a ground, four small robots (box chassis, two cylinder wheels, a
ball caster), the carried plate and two cylinder obstacles, seen by an oblique follow camera
that moves a little every frame. Renderers are timed interleaved (one client each in this
process, alternating frame by frame) so that a change in machine load hits both alike. Each
worker process owns its own DIRECT client and renders independent frames, as a parallel
recorder would. Prints figures; asserts nothing.
"""

from __future__ import annotations

import argparse
import math
import multiprocessing
import os
import tempfile
import time

import numpy as np
import pybullet
from pybullet_utils.bullet_client import BulletClient

from testbed.recording.camera import Camera, Renderer, egl_plugin_path
from testbed.recording.video import VideoWriter

SIZES = ((320, 240), (640, 480), (1280, 720))
ROBOT_XY = ((0.45, 0.35), (-0.45, 0.35), (-0.45, -0.35), (0.45, -0.35))


def build_scene(client) -> None:
    """Visual bodies only: what the renderer draws, without dynamics."""
    def body(shape, position, orientation=(0, 0, 0, 1), **visual):
        client.createMultiBody(0, -1, client.createVisualShape(shape, **visual), position,
                               orientation)

    # the ground is a thin box: a plane visual crashes the EGL plugin
    body(pybullet.GEOM_BOX, (0, 0, -0.005), halfExtents=(10, 10, 0.005),
         rgbaColor=(0.75, 0.75, 0.72, 1))
    wheel_axis = client.getQuaternionFromEuler((math.pi / 2, 0, 0))
    for x, y in ROBOT_XY:
        body(pybullet.GEOM_BOX, (x, y, 0.07), halfExtents=(0.12, 0.09, 0.035),
             rgbaColor=(0.15, 0.3, 0.8, 1))
        for side in (-1, 1):
            body(pybullet.GEOM_CYLINDER, (x, y + side * 0.105, 0.04), wheel_axis, radius=0.04,
                 length=0.02, rgbaColor=(0.1, 0.1, 0.1, 1))
        body(pybullet.GEOM_SPHERE, (x - 0.09, y, 0.02), radius=0.02, rgbaColor=(0.6, 0.6, 0.6, 1))
    body(pybullet.GEOM_BOX, (0, 0, 0.115), halfExtents=(0.6, 0.45, 0.01),
         rgbaColor=(0.8, 0.6, 0.3, 1))
    body(pybullet.GEOM_CYLINDER, (2.0, 1.0, 0.25), radius=0.25, length=0.5,
         rgbaColor=(0.8, 0.2, 0.2, 1))
    body(pybullet.GEOM_CYLINDER, (-1.5, 2.0, 0.25), radius=0.2, length=0.5,
         rgbaColor=(0.8, 0.2, 0.2, 1))


def scene_renderer(kind: str) -> Renderer:
    client = BulletClient(pybullet.DIRECT)
    renderer = Renderer(client, kind)  # before the bodies, as the EGL plugin needs
    build_scene(client)
    return renderer


def frame_camera(i: int, size) -> Camera:
    return Camera.follow((0.01 * i, 0.0, 0.1), distance_m=3.5, azimuth_deg=-90 + 2 * i,
                         elevation_deg=35, width_px=size[0], height_px=size[1])


def interleaved_ms(renderers: dict, reps: int) -> dict:
    """Median and 90th percentile ms per frame for every (kind, size), renderers interleaved
    frame by frame. One size at a time: EGL reallocates its framebuffer when the size changes,
    which a recording at one size never pays."""
    samples = {(kind, size): [] for kind in renderers for size in SIZES}
    for size in SIZES:
        for i in range(reps + 1):  # the first round warms up (shaders, buffers)
            for kind, renderer in renderers.items():
                camera = frame_camera(i, size)
                start = time.perf_counter()
                renderer.render(camera)
                if i:
                    samples[kind, size].append(1e3 * (time.perf_counter() - start))
    return {key: (np.median(v), np.percentile(v, 90)) for key, v in samples.items()}


def flag_variants_ms(renderers: dict, reps: int, size=(640, 480)) -> dict:
    """ms per frame at 640×480 for getCameraImage's shadow and segmentation-mask options."""
    variants = {
        "no mask, no shadow (Renderer)": dict(shadow=0, flags=pybullet.ER_NO_SEGMENTATION_MASK),
        "mask, no shadow": dict(shadow=0),
        "no mask, shadow": dict(shadow=1, flags=pybullet.ER_NO_SEGMENTATION_MASK),
        "mask, shadow (PyBullet default)": dict(shadow=1),
    }
    samples = {(kind, name): [] for kind in renderers for name in variants}
    for i in range(reps + 1):
        for name, options in variants.items():
            for kind, renderer in renderers.items():
                camera = frame_camera(i, size)
                flag = (pybullet.ER_BULLET_HARDWARE_OPENGL if kind == "egl"
                        else pybullet.ER_TINY_RENDERER)
                start = time.perf_counter()
                renderer.client.getCameraImage(*size, camera.view_matrix,
                                               camera.projection_matrix, renderer=flag,
                                               **options)
                if i:
                    samples[kind, name].append(1e3 * (time.perf_counter() - start))
    return {key: np.median(v) for key, v in samples.items()}


def encode_ms(renderer: Renderer, directory: str, frames: int = 30, size=(640, 480)) -> dict:
    images = [renderer.render(frame_camera(i, size)) for i in range(frames)]
    result = {}
    for suffix in (".mp4", ".webm"):
        path = os.path.join(directory, f"bench{suffix}")
        writer = VideoWriter(path, fps=15, size=size)
        start = time.perf_counter()
        for image in images:
            writer.write(image)
        written = time.perf_counter()
        writer.close()
        closed = time.perf_counter()
        result[suffix] = (1e3 * (written - start) / frames, 1e3 * (closed - written))
        os.remove(path)
    return result


def _worker(kind, seconds, size, start_at, results):
    renderer = scene_renderer(kind)
    for i in range(3):
        renderer.render(frame_camera(i, size))
    while time.time() < start_at:
        time.sleep(0.001)
    frames, begin = 0, time.perf_counter()
    while time.perf_counter() - begin < seconds:
        renderer.render(frame_camera(frames, size))
        frames += 1
    results.put(frames / (time.perf_counter() - begin))
    renderer.close()
    renderer.client.disconnect()


def workers_fps(kind: str, workers: int, seconds: float, size=(640, 480), env=None) -> float:
    """Total frames/s of ``workers`` processes rendering independent frames at once."""
    context = multiprocessing.get_context("spawn")
    results = context.Queue()
    saved = {k: os.environ.get(k) for k in (env or {})}
    os.environ.update(env or {})  # spawn copies the environment at start
    try:
        start_at = time.time() + 3.0  # after every worker has imported and warmed up
        processes = [context.Process(target=_worker, args=(kind, seconds, size, start_at, results))
                     for _ in range(workers)]
        for process in processes:
            process.start()
        rates = [results.get(timeout=60 + seconds) for _ in processes]
        for process in processes:
            process.join()
    finally:
        for key, value in saved.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value
    return sum(rates)


def recorder_frame_ms(kind: str, size, frames: int = 20, scenario: str = "carry_triangle",
                      windowed: bool = True) -> tuple[float, float, str]:
    """(CPU ms, wall ms) per frame of the recorder's own FrameRenderer — render with the
    segmentation mask, painted ground, plate, overlays, legend — for ``scenario``'s follow
    camera moving 1 cm a frame; and the renderer that ran. ``windowed=False``: PyBullet renders
    the whole frame, as before the render window (``FrameRenderer.body_window``)."""
    from testbed import build
    from testbed.recording.frames import FrameRenderer, RenderScene, Sample
    from testbed.recording.rig import CameraRig
    from testbed.scenario import load_scenario

    sc = load_scenario(scenario, {"recorder.width": size[0], "recorder.height": size[1], "recorder.renderer": kind})
    scene = RenderScene.from_setup(build.prepare(sc))
    renderer = FrameRenderer(scene, kind)
    renderer.windowed = windowed
    camera = CameraRig(scene, sc.recorder).camera()
    payload = None
    if scene.payload is not None:
        p = scene.payload
        payload = np.array([p.x_m, p.y_m, scene.deck_height_m + 0.5 * p.size_m[2], 0.0, 0.0, 0.0, 1.0])
    sample = Sample(0.0, scene.start_pose, payload, scene.start_pose[:, :2], scene.path_xy[0], 0.0, 0.0, 0.01, 0.02)
    try:
        renderer.render(sample, camera)
        cpu, wall = time.process_time(), time.perf_counter()
        for i in range(frames):
            camera = camera.moved_to((camera.target[0] + 0.01, camera.target[1], camera.target[2]))
            renderer.render(sample, camera)
        return ((time.process_time() - cpu) / frames * 1e3, (time.perf_counter() - wall) / frames * 1e3,
                renderer.kind)
    finally:
        renderer.close()


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--reps", type=int, default=12, help="frames per renderer and size")
    parser.add_argument("--seconds", type=float, default=4.0, help="rendering time per worker run")
    args = parser.parse_args(argv)

    kinds = ["tiny"] + (["egl"] if egl_plugin_path() else [])
    renderers = {kind: scene_renderer(kind) for kind in kinds}
    if "egl" in renderers:
        print(f"egl device: {renderers['egl'].note}")
    print("cores: {}, load average at start: {:.2f} {:.2f} {:.2f} (others' processes skew "
          "every figure below)\n".format(os.cpu_count(), *os.getloadavg()))

    print("ms per frame, interleaved (median / 90th percentile)")
    print(f"{'size':>10}  " + "  ".join(f"{kind:>15}" for kind in kinds))
    interleaved = interleaved_ms(renderers, args.reps)
    for size in SIZES:
        cells = "  ".join("{:7.1f} / {:5.1f}".format(*interleaved[kind, size]) for kind in kinds)
        print(f"{size[0]:>4}×{size[1]:<5}  {cells}")

    print("\nms per frame at 640×480 by getCameraImage options (median)")
    variants = flag_variants_ms(renderers, max(4, args.reps // 2))
    for name in dict.fromkeys(name for _, name in variants):
        print(f"  {name:<34}" + "".join(f"{kind} {variants[kind, name]:6.1f}   "
                                         for kind in kinds))

    with tempfile.TemporaryDirectory() as directory:
        encoding = encode_ms(renderers["tiny"], directory)
    print("\nencoding at 640×480: " + ",  ".join(
        f"{suffix} {per_frame:.1f} ms/frame (+{close:.0f} ms at close)"
        for suffix, (per_frame, close) in encoding.items()))
    for renderer in renderers.values():
        renderer.close()
        renderer.client.disconnect()

    print(f"\nframes/s at 640×480 over {args.seconds:g} s (all workers together)")
    runs = [(kind, n, None) for kind in kinds for n in (1, 2)]
    if "egl" in kinds:  # llvmpipe spreads one frame over every core unless told otherwise
        runs += [("egl", n, {"LP_NUM_THREADS": "1"}) for n in (1, 2)]
    for kind, n, env in runs:
        fps = workers_fps(kind, n, args.seconds, env=env)
        label = f"{kind}, {n} worker{'s' if n > 1 else ''}" + (
            f", {' '.join(f'{k}={v}' for k, v in env.items())}" if env else "")
        print(f"  {label:<34} {fps:6.1f}")
    print("\nload average at end: {:.2f} {:.2f} {:.2f}".format(*os.getloadavg()))


if __name__ == "__main__":
    main()
