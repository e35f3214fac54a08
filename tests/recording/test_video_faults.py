"""The video under process and file-system faults: a file-size limit is reported (metrics.json
``video.error``, one line, exit 3), a SIGKILL mid-run leaves a video that opens and decodes."""

import json
import subprocess
import sys
import textwrap
import time

import pytest

from testbed.recording.video import probe_video

SHORT = ["--set", "duration=4", "--set", "recorder.workers=0"]

LIMITED = textwrap.dedent("""
    import resource, sys
    from testbed.cli import main
    resource.setrlimit(resource.RLIMIT_FSIZE, ({limit}, {limit}))   # SIGXFSZ is ignored by Python
    sys.exit(main(sys.argv[1:]))
""")


@pytest.mark.slow
def test_a_file_size_limit_stops_the_video_with_one_error_line_and_exit_3(tmp_path):
    """A 4 s default run writes a ~280 kB video and < 100 kB for every other file: under a
    150 kB file-size limit only the video fails."""
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-c", LIMITED.format(limit=150_000), "run", "--out", str(out),
                           "--quiet", *SHORT], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 3, proc.stderr   # cli.EXIT_WRITE_FAILED
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: video: ") and "File too large" in lines[0], proc.stderr
    metrics = json.loads((out / "metrics.json").read_text())
    video = metrics["video"]
    assert "File too large" in video["error"] and 0 < video["frames"] < 4 * 30
    assert metrics["sim_time"] >= 3.9   # the run itself went on to its end
    info = probe_video(out / "video.mp4")   # what reached the disk plays
    assert info.codec == "h264" and 0 < info.frame_count <= video["frames"]
    assert not list(out.glob("*.tmp"))


@pytest.mark.slow
def test_sigkill_mid_run_leaves_a_video_that_decodes_what_was_on_disk_a_second_before(tmp_path):
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "testbed", "run", "--out", str(out), "--quiet",
                             "--set", "duration=60", "--set", "recorder.workers=0"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    video, sizes = out / "video.mp4", []   # (monotonic time, bytes on disk)
    try:
        deadline = time.monotonic() + 240
        while time.monotonic() < deadline:
            size = video.stat().st_size if video.exists() else 0
            sizes.append((time.monotonic(), size))
            if size > 100_000 and sizes[-1][0] - min(t for t, s in sizes if s > 0) > 3.0:
                break
            time.sleep(0.05)
        proc.kill()
        killed_at = time.monotonic()
        proc.wait(timeout=30)
    finally:
        proc.kill()
    on_disk_before = max(s for t, s in sizes if t <= killed_at - 1.0)
    assert on_disk_before > 0 and video.stat().st_size >= on_disk_before
    info = probe_video(video)
    assert info.codec == "h264" and info.frame_count >= 2
    assert not (out / "metrics.json").exists()   # what a SIGKILL leaves: no metrics, the video, the log
