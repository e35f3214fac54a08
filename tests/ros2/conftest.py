"""Helpers of the ROS 2 tests: every test's processes on a DDS domain of their own, on this host only.

Other runs on the machine (other test sessions) use DDS too: a domain id drawn from the pid and a
counter keeps each test's nodes apart from theirs and from this session's other tests, and
ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST keeps discovery off the network.
"""

import itertools
import os
import subprocess
import sys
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
