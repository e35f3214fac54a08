"""Extreme input is refused with exit 2 and one line, fast and small (issue 16, item 9).

Each case runs the CLI in a subprocess and reads the child's own resource usage: CPU time
under 2 s (wall time on a shared machine measures the neighbours) and peak memory under
200 MB — an alias bomb or a complete graph of 100,000 robots otherwise takes gigabytes.
"""

import os
import subprocess
import sys
from pathlib import Path

import pytest

LONG_NAME = "a" * 300

BOMB = "".join(
    [f"l0: &l0 [{', '.join(['lol'] * 9)}]\n"]
    + [f"l{i}: &l{i} [{', '.join([f'*l{i - 1}'] * 9)}]\n" for i in range(1, 9)]
    + ["robots: {count: 3}\n"]
)   # nine levels of nine aliases: 9⁹ ≈ 387 million strings once expanded


FLOW_BOMB = "[" + ", ".join(
    [f"&l0 [{', '.join(['lol'] * 9)}]"] + [f"&l{i} [{', '.join([f'*l{i - 1}'] * 9)}]" for i in range(1, 9)]) + "]"


# The child is started by a small launcher process, not by pytest itself: Linux carries the
# peak RSS of the process a child was forked (or vfork-spawned) from into the child's own
# ru_maxrss at exec, so a child of a pytest grown to 300 MB by earlier tests would report 300 MB
# whatever it used. The launcher is a fresh interpreter of a few MB.
LAUNCHER = (
    "import os, subprocess, sys\n"
    "proc = subprocess.Popen(sys.argv[1:], stdout=subprocess.DEVNULL)\n"
    "_, status, usage = os.wait4(proc.pid, 0)\n"
    "print(os.waitstatus_to_exitcode(status), usage.ru_utime + usage.ru_stime, usage.ru_maxrss)\n"
)


def _measured(args, cwd):
    """(exit code, stderr lines, CPU s, peak RSS MB) of ``python -m testbed ARGS`` run in ``cwd``."""
    proc = subprocess.run([sys.executable, "-c", LAUNCHER, sys.executable, "-m", "testbed", *args], cwd=cwd,
                          capture_output=True, text=True, check=True)
    code, cpu_s, rss_kb = proc.stdout.split()
    return int(code), proc.stderr.strip().splitlines(), float(cpu_s), int(rss_kb) / 1024


def _files(tmp_path):
    deep = tmp_path / "deep.yaml"
    deep.write_text("robots: " + "[" * 2000 + "]" * 2000 + "\n")
    deep_block = tmp_path / "deep_block.yaml"
    deep_block.write_text("".join("  " * i + f"k{i}:\n" for i in range(2000)) + "  " * 2000 + "x: 1\n")
    bomb = tmp_path / "bomb.yaml"
    bomb.write_text(BOMB)
    assert len(BOMB.encode()) < 600
    empty = tmp_path / "empty.yaml"
    empty.write_text("")
    comments = tmp_path / "comments.yaml"
    comments.write_text("# nothing here\n")
    fifo = tmp_path / "pipe.yaml"
    os.mkfifo(fifo)
    a_file = tmp_path / "a_file"
    a_file.write_text("x")
    return dict(deep=deep, deep_block=deep_block, bomb=bomb, empty=empty, comments=comments, fifo=fifo,
                a_file=a_file)


CASES = {
    # name: (args with {placeholders}, a word the one line must hold)
    "out parent is a file": (["run", "--backend", "kinematic", "--out", "{a_file}/run"], "--out"),
    "out parent not writable": (["run", "--backend", "kinematic", "--out", "/sys/formation-testbed/run"], "--out"),
    "out name of 300 characters": (["run", "--backend", "kinematic", "--out", "{tmp}/" + LONG_NAME], "too long"),
    "scenario name of 300 characters": (["run", LONG_NAME], "too long"),
    "sweep scenario name of 300 characters": (["sweep", LONG_NAME, "--seeds", "2"], "too long"),
    "sweep out name of 300 characters": (["sweep", "carry_triangle", "--backend", "kinematic", "--seeds", "2",
                                          "--out", "{tmp}/" + LONG_NAME], "too long"),
    "sweep out parent is a file": (["sweep", "carry_triangle", "--backend", "kinematic", "--seeds", "2",
                                    "--out", "{a_file}/sweep"], "--out"),
    "flow nesting 2000 deep (run)": (["run", "{deep}"], "nest"),
    "flow nesting 2000 deep (show)": (["show", "{deep}"], "nest"),
    "block nesting 2000 deep (show)": (["show", "{deep_block}"], "nest"),
    "alias bomb (run)": (["run", "{bomb}"], "aliases"),
    "alias bomb (validate)": (["validate", "{bomb}"], "aliases"),
    "alias bomb in --set": (["show", "carry_triangle", "--set", "description=" + FLOW_BOMB], "aliases"),
    "100000 robots, complete graph": (["run", "--backend", "kinematic", "--set", "robots.count=100000"], "GiB"),
    "empty file": (["run", "{empty}"], "empty"),
    "only comments": (["validate", "{comments}"], "empty"),
    "a directory": (["run", "{tmp}"], "is a directory"),
    "a FIFO": (["run", "{fifo}"], "FIFO"),
    "a device": (["validate", "/dev/null"], "device"),
}


@pytest.mark.slow
@pytest.mark.parametrize("case", list(CASES))
def test_extreme_input_exits_2_with_one_line_fast_and_small(tmp_path, case):
    if case == "out parent not writable" and not Path("/sys").is_dir():
        pytest.skip("needs a read-only /sys (Linux)")
    files = _files(tmp_path)
    args, word = CASES[case]
    args = [a.format(tmp=tmp_path, **files) for a in args]
    code, lines, cpu_s, rss_mb = _measured(args, tmp_path)
    assert code == 2, lines
    assert len(lines) == 1 and lines[0].startswith("error: ") and "Traceback" not in lines[0], lines
    assert word.lower() in lines[0].lower(), lines[0]
    assert cpu_s < 2.0, f"{cpu_s:.2f} s of CPU"
    assert rss_mb < 200, f"{rss_mb:.0f} MB"
    # nothing was written: no results directory in the working directory
    assert not (tmp_path / "results").exists()
