"""The ros2 commands without a ROS graph: the testbed never imports ROS unless a node runs, bad input
is refused in one line before anything starts, and the wheels' library path is found."""

import os
import subprocess
import sys

import pytest

from testbed.ros2.environment import PROBE, library_dirs, ros_env
from tests.ros2.conftest import wait_for_line

CLI = [sys.executable, "-m", "testbed"]


def test_the_testbed_and_the_ros2_cli_import_no_ros():
    code = ("import sys, testbed.cli, testbed.runner, testbed.ros2.cli, testbed.ros2.environment, "
            "testbed.ros2.rows, testbed.ros2.encoding; testbed.cli._parser(); "
            "print(sorted(m for m in ('rclpy', 'nav_msgs', 'geometry_msgs') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


@pytest.mark.parametrize("args, field", [
    (["ros2", "robot", "carry_triangle", "--robot", "3"], "--robot: 3 is not a robot of carry_triangle"),
    (["ros2", "launch", "carry_triangle", "--timeout", "0"], "--timeout: must be > 0"),
    (["ros2", "world", "no_such_scenario"], "no_such_scenario"),
    (["ros2", "launch", "carry_triangle", "--set", "robots.count=-1"], "robots.count"),
])
def test_bad_input_is_one_line_and_exit_2(args, field, tmp_path):
    proc = subprocess.run(CLI + args, capture_output=True, text=True, cwd=tmp_path, timeout=120)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and field in lines[0], proc.stderr
    assert not any(tmp_path.iterdir())   # nothing started, nothing written


def test_the_library_path_holds_the_library_rclpy_needs():
    dirs = library_dirs()
    assert any(os.path.exists(os.path.join(d, PROBE)) for d in dirs)
    env = ros_env({"LD_LIBRARY_PATH": "/somewhere"})
    assert env["LD_LIBRARY_PATH"].split(os.pathsep)[-1] == "/somewhere"   # what was there stays, after
    # and a process started with it imports rclpy
    subprocess.run([sys.executable, "-c", "import rclpy, nav_msgs.msg"], env=ros_env(), check=True, timeout=120)


@pytest.mark.slow
def test_a_node_started_without_the_library_path_loads_ros_and_stops_on_sigterm():
    """What a user types, with no LD_LIBRARY_PATH: the command re-executes itself with the wheels'
    path (testbed.ros2.environment), comes up, and exits 0 on SIGTERM."""
    env = {k: v for k, v in os.environ.items() if k not in ("LD_LIBRARY_PATH", "FORMATION_TESTBED_ROS_ENV")}
    env.update(ROS_DOMAIN_ID=str(201 + os.getpid() % 30), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    proc = subprocess.Popen(CLI + ["ros2", "robot", "carry_triangle", "--robot", "0"], env=env,
                            stdin=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        wait_for_line(proc, "ros2: robot 0 up", timeout=120)
        proc.terminate()
        assert proc.wait(timeout=60) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
