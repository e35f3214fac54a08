"""The README's picture, from real runs: ``python -m testbed.docs`` (writes into ``docs/``).

Runs the default scenario (``carry_triangle``) and ``push_turn`` with video — or takes the
results directories given with ``--carry`` / ``--push`` — decodes each video and writes

    docs/carry_triangle_<t>s.png    4 frames of the default video, spread over the run
    docs/push_turn_<t>s.png         2 frames of push_turn
    docs/strip.png                  the six frames at half size, 3 × 2, for the top of the README

and prints each run's end, frame count and ``video.robots_visible``. With ``--cameras`` it
writes ``docs/cameras/<scenario>_<camera>.png`` instead (``camera_frames``). Nothing here is drawn
for the picture: the frames are the videos' own, as a user's run writes them.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

import cv2
import numpy as np
import yaml

from testbed.recording.video import iter_frames

PICKS = {"carry_triangle": (0.05, 0.35, 0.6, 0.95), "push_turn": (0.3, 0.8)}


def _results(name: str, given: Path | None, scratch: Path) -> Path:
    if given is not None:
        return given
    from testbed.runner import run

    out = scratch / name
    run(scenario=name, out=out, plots=False)
    return out


def frames_at(video: Path, fractions) -> list[tuple[int, np.ndarray]]:
    """(index, frame) of the video at each fraction of its length."""
    frames = list(iter_frames(video))
    picks = [min(int(round(f * (len(frames) - 1))), len(frames) - 1) for f in fractions]
    return [(i, frames[i]) for i in picks]


def make(out: Path, carry: Path | None = None, push: Path | None = None) -> list[Path]:
    out.mkdir(parents=True, exist_ok=True)
    written, tiles = [], []
    with tempfile.TemporaryDirectory() as scratch:
        for name, given in (("carry_triangle", carry), ("push_turn", push)):
            directory = _results(name, given, Path(scratch))
            metrics = json.loads((directory / "metrics.json").read_text())
            video = metrics["video"]
            recorder = yaml.safe_load((directory / "scenario.yaml").read_text())["recorder"]
            fps = float(recorder["fps"]) / float(recorder["speed"])   # frames per simulated second
            print(f"{name}: {metrics['end_reason']} at {metrics['sim_time']:.1f} s, {video['frames']} frames, "
                  f"robots_visible {video['robots_visible']}")
            for index, frame in frames_at(directory / video["file"], PICKS[name]):
                path = out / f"{name}_{index / fps:.1f}s.png"
                cv2.imwrite(str(path), frame)
                written.append(path)
                tiles.append(cv2.resize(frame, (frame.shape[1] // 2, frame.shape[0] // 2), interpolation=cv2.INTER_AREA))
    rows = [np.hstack(tiles[:3]), np.hstack(tiles[3:6])]
    strip = out / "strip.png"
    cv2.imwrite(str(strip), np.vstack(rows))
    written.append(strip)
    return written


# recorder.camera choices, one frame each of three scenarios at a moment worth seeing; fixed
# needs an eye and a target (m), given per scenario
CAMERA_FRAMES = {"carry_triangle": (20.0, {"eye": (-2.0, -3.0, 3.0), "target": (4.0, 1.5, 0.0)}),
                 "swap": (6.0, {"eye": (0.0, -9.0, 6.0), "target": (0.0, 0.0, 0.0)}),
                 "carry_doorway": (25.0, {"eye": (4.0, -4.0, 5.0), "target": (4.0, 2.0, 0.0)})}
CAMERAS = ("follow", "overhead", "top", "overview", "fixed")


def save_quantized(image_bgr: np.ndarray, path: Path) -> None:
    """``image_bgr`` as a 256-colour PNG (a quarter of the full-colour file's size). The palette
    is chosen by maximum coverage, not median cut: median cut spends its 256 colours on the
    ground's gradients and merges the small patches of the robots' colours (robot 7's
    yellow-green became olive, robot 4's orange brown)."""
    from PIL import Image

    Image.fromarray(np.ascontiguousarray(image_bgr[..., ::-1])).quantize(
        256, method=Image.Quantize.MAXCOVERAGE, dither=Image.Dither.NONE).save(path, optimize=True)


def camera_frames(out: Path) -> list[Path]:
    """``out/cameras/<scenario>_<camera>.png``: the frame each ``recorder.camera`` choice shows
    at the scenario's moment (``CAMERA_FRAMES``), one run per scenario watched by one stills
    recorder per camera; PNGs of 256 colours (``save_quantized``) to stay small."""
    import dataclasses

    from testbed.build import prepare
    from testbed.recording.recorder import StillsRecorder, snapshot_name
    from testbed.runner import run
    from testbed.scenario import load_scenario

    directory = out / "cameras"
    directory.mkdir(parents=True, exist_ok=True)
    written = []
    with tempfile.TemporaryDirectory() as scratch:
        for name, (t_s, fixed) in CAMERA_FRAMES.items():
            scenario = load_scenario(name, {"duration": t_s + 0.5, "completion.tolerance": 1e-9})
            setup = prepare(scenario, np.random.default_rng(scenario.seed))   # as run() prepares it
            stills = []
            for camera in CAMERAS:
                options = dataclasses.replace(scenario.recorder, camera=camera, snapshots=(t_s,),
                                              **(fixed if camera == "fixed" else {}))
                (Path(scratch) / camera).mkdir(exist_ok=True)
                stills.append((camera, StillsRecorder(setup, Path(scratch) / camera, options, composite=False)))
            run(scenario=scenario, observers=[s for _, s in stills], plots=False)
            for camera, _ in stills:
                image = cv2.imread(str(Path(scratch) / camera / snapshot_name(t_s)))
                path = directory / f"{name}_{camera}.png"
                save_quantized(image, path)
                written.append(path)
    return written


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m testbed.docs", description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("docs"), help="where the pictures go (default docs/)")
    parser.add_argument("--carry", type=Path, help="a carry_triangle results directory to use instead of a new run")
    parser.add_argument("--push", type=Path, help="a push_turn results directory to use instead of a new run")
    parser.add_argument("--cameras", action="store_true", help="write docs/cameras/: each recorder.camera's frame "
                        "of carry_triangle, swap and carry_doorway, instead of the README's pictures")
    args = parser.parse_args(argv)
    for path in (camera_frames(args.out) if args.cameras else make(args.out, args.carry, args.push)):
        print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
