"""Helpers of the ROS 2 tests: every test's processes on a DDS domain of their own, on this host only.

Other runs on the machine (other test sessions) use DDS too: a domain id drawn from the pid and a
counter keeps each test's nodes apart from theirs and from this session's other tests, and
ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST keeps discovery off the network.
"""

import itertools
import os
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from testbed.ros2.environment import ros_env

_domains = itertools.count()
HERE = Path(__file__).parent
CLI = [sys.executable, "-m", "testbed"]


@pytest.fixture
def ros_domain():
    """The environment for one test's ROS 2 processes: the wheels' library path, a fresh domain id."""
    env = ros_env()
    env["ROS_DOMAIN_ID"] = str(1 + (os.getpid() * 13 + next(_domains) * 37) % 200)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["PYTHONUNBUFFERED"] = "1"
    return env


def start(args, env, **kw) -> subprocess.Popen:
    return subprocess.Popen(args, env=env, stdin=subprocess.DEVNULL, **kw)


def stop(*procs) -> None:
    for p in procs:
        if p.poll() is None:
            p.terminate()
    for p in procs:
        try:
            p.wait(timeout=10)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


def wait_for_line(proc, text: str, timeout: float) -> list[str]:
    """Read ``proc``'s stderr (text mode) on a thread, so that a silent process cannot block the test,
    until a line containing ``text`` (AssertionError after ``timeout`` s or when stderr ends first);
    returns the list of its lines, which the thread goes on filling (``proc.reader`` joins it)."""
    lines, seen = [], threading.Event()

    def read():
        for line in proc.stderr:
            lines.append(line)
            if text in line:
                seen.set()
        seen.set()   # stderr ended (the process exited)

    proc.reader = threading.Thread(target=read, daemon=True)
    proc.reader.start()
    assert seen.wait(timeout), f"no {text!r} within {timeout} s: {''.join(lines)[-2000:]}"
    assert any(text in line for line in lines), f"ended (exit {proc.wait()}) before {text!r}: {''.join(lines)[-2000:]}"
    return lines
