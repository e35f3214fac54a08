"""The picture in docs/logs.md: a run's run.rrd opened in the Rerun Viewer, screenshot by the viewer
itself (``rerun --screenshot-to``), on a machine without a GPU or a display.

    apt-get install xvfb mesa-vulkan-drivers          # a virtual X server, Mesa's software Vulkan (lavapipe)
    Xvfb :77 -screen 0 1600x900x24 &
    DISPLAY=:77 python -m tools.rerun_screenshot RUN_DIR OUT.png [PLAYBACK_SPEED]

The viewer renders with wgpu on lavapipe (software rasterizer; Vulkan, as wgpu's GL backend lacks
a texture format the viewer needs). It opens RUN_DIR/run.rrd with the recording's own blueprint,
played ``PLAYBACK_SPEED`` times faster than real time (default 30) so that the time cursor is
some way into the run when the viewer takes its screenshot; the picture shows where the cursor
was (the time field under the 3D view).
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from pathlib import Path


def main(argv=None) -> int:
    import rerun.blueprint as rrb
    from rerun_cli import __file__ as cli

    from testbed.interop.record import load_run
    from testbed.interop.rerun import APPLICATION, TIMELINE, blueprint

    argv = sys.argv[1:] if argv is None else argv
    run_dir, out = Path(argv[0]), Path(argv[1]).resolve()
    speed = float(argv[2]) if len(argv) > 2 else 30.0
    record = load_run(run_dir)
    layout = blueprint(record)
    fast = rrb.Blueprint(layout.root_container, rrb.TimePanel(timeline=TIMELINE, playback_speed=speed),
                         collapse_panels=True)
    with tempfile.TemporaryDirectory() as tmp:
        rbl = Path(tmp) / "screenshot.rbl"
        fast.save(APPLICATION, rbl)
        env = {**os.environ, "WGPU_BACKEND": "vulkan", "XDG_RUNTIME_DIR": tmp}
        viewer = Path(cli).with_name("rerun")
        return subprocess.run([str(viewer), str(run_dir / "run.rrd"), str(rbl), "--window-size", "1600x900",
                               "--screenshot-to", str(out)], env=env, check=False).returncode


if __name__ == "__main__":
    sys.exit(main())
