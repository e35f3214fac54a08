"""``formation-testbed ros2 launch | world | coordinator | robot``: the argparse layer (docs/ros2.md).

Exit codes as ``run``'s (0 finished, 2 bad input, 3 a results file not written, 130 / 143
interrupted), and 1: a part of the run failed (a robot node died or stopped answering, or never
appeared); metrics.json says which.
"""

from __future__ import annotations

import argparse
import signal
import sys
from pathlib import Path

from testbed.worlds.kinematic import BACKENDS

EXIT_PART_FAILED = 1


def add_parser(sub) -> None:
    ros2 = sub.add_parser("ros2", help="the controllers as ROS 2 nodes: a world, a coordinator, one process per robot")
    parts = ros2.add_subparsers(dest="part", required=True, parser_class=type(ros2))

    def scenario_args(p):
        p.add_argument("scenario", help="library name or YAML file (every node must be given the same)")
        p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY.PATH=VALUE")
        p.add_argument("--seed", type=int)
        p.add_argument("--backend", choices=BACKENDS)

    def world_args(p):
        p.add_argument("--out", type=Path, help="results directory (default results/<name>-<YYYYmmdd-HHMMSS>)")
        p.add_argument("--realtime", action="store_true", help="step on the wall clock (default: lockstep)")
        p.add_argument("--timeout", type=float, default=10.0, metavar="S",
                       help="lockstep: wall seconds a robot may stay silent before the run ends (default 10)")
        p.add_argument("--no-video", action="store_true", help="do not record video")
        p.add_argument("--quiet", action="store_true", help="no progress lines or summary")

    launch = parts.add_parser("launch", help="start the world, the robot nodes, run the scenario, stop them all")
    scenario_args(launch)
    world_args(launch)
    world = parts.add_parser("world", help="the world node alone (robot nodes started by hand, elsewhere)")
    scenario_args(world)
    world_args(world)
    coordinator = parts.add_parser("coordinator", help="the coordination layer as a node, for robots without a "
                                   "world node (real robots' odom in, references out)")
    scenario_args(coordinator)
    coordinator.add_argument("--quiet", action="store_true", help="no summary line")
    robot = parts.add_parser("robot", help="robot I's tracker as a node (odom, reference in; cmd_vel, rho out)")
    scenario_args(robot)
    robot.add_argument("--robot", type=int, required=True, metavar="I", help="the robot's index (0 …)")
    robot.add_argument("--realtime", action="store_true", help="answer each reference at once with the newest "
                       "odometry, saturated to the robot limits (real robots, --realtime worlds)")
    robot.add_argument("--odom-best-effort", action="store_true", help="lockstep: subscribe to odom best effort "
                       "(a robot base publishing it with the sensor QoS); default reliable (--realtime: best effort always)")
    robot.add_argument("--watch-parent", action="store_true", help=argparse.SUPPRESS)
    for p in (robot, coordinator):
        p.add_argument("--ros-args", dest="ros_args", nargs=argparse.REMAINDER, default=[], metavar="ARG",
                       help="the rest goes to ROS (e.g. --ros-args -r /robot_0/odom:=/odom -r "
                       "/robot_0/cmd_vel:=/cmd_vel); last on the line")


def _node_args(args) -> list[str]:
    out = [str(args.scenario)]
    for o in args.overrides:
        out += ["--set", o]
    if args.seed is not None:
        out += ["--seed", str(args.seed)]
    if args.backend is not None:
        out += ["--backend", args.backend]
    return out


def cmd_ros2(args, fail) -> int:
    from testbed.ros2.environment import RosUnavailable, ensure_loadable
    from testbed.scenario import load_scenario

    overrides = list(args.overrides)
    if getattr(args, "no_video", False):
        overrides.append("recorder.video=false")
    scenario = load_scenario(args.scenario, overrides, seed=args.seed, backend=args.backend)
    if getattr(args, "timeout", 1.0) <= 0:
        return fail(f"--timeout: must be > 0 seconds, got {args.timeout:g}")
    if args.part == "robot" and not 0 <= args.robot < scenario.robots.count:
        return fail(f"--robot: {args.robot} is not a robot of {scenario.name} (0 … {scenario.robots.count - 1})")
    try:
        ensure_loadable()   # may re-execute this command with the wheels' library path
    except RosUnavailable as exc:
        return fail(str(exc))
    if args.part == "robot":
        from testbed.ros2.robot import main

        return main(scenario, args.robot, realtime=args.realtime, watch_parent=args.watch_parent,
                    odom_best_effort=args.odom_best_effort, ros_args=args.ros_args)
    if args.part == "coordinator":
        from testbed.ros2.coordinator import main

        return main(scenario, quiet=args.quiet, ros_args=args.ros_args)
    return _world(args, scenario, fail)


def _world(args, scenario, fail) -> int:
    from testbed.loop import StopRun
    from testbed.ros2.launch import Interrupted, launch
    from testbed.runner import ResultsDirectoryError, default_results_dir

    out, unique = (args.out, False) if args.out is not None else (default_results_dir(scenario), True)
    kwargs = dict(out=out, unique_dir=unique, realtime=args.realtime, timeout_s=args.timeout,
                  progress_lines=not args.quiet)
    try:
        if args.part == "launch":
            result = launch(scenario, _node_args(args) + (["--set", "recorder.video=false"] if args.no_video else []),
                            **kwargs)
        else:
            from testbed.ros2.world import run_world

            result = run_world(scenario, **kwargs)
    except ResultsDirectoryError as exc:
        return fail(f"--out: {exc}")
    except StopRun as exc:   # the robot nodes never appeared: nothing was written
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_PART_FAILED
    except Interrupted as exc:
        return 128 + exc.signum
    m = result.metrics
    if not args.quiet:
        r = m["ros2"]
        lat = r["latency_ms"]
        print(f"{scenario.name}: {m['end_reason']}{' (' + m['end_detail'] + ')' if m['end_detail'] else ''}, "
              f"{'success' if m['success'] else 'no success'}, after {m['sim_time']:.1f} s simulated "
              f"({m['real_time_factor'] or 0:.2f}× real time, {r['mode']}, {r['robots']} robot nodes, latency p50 "
              f"{_ms(lat['p50'])} p99 {_ms(lat['p99'])} max {_ms(lat['max'])} ms"
              f"{', late commands ' + str(r['late_commands']) if 'late_commands' in r else ''})\n"
              f"  results: {result.directory}")
    if result.outcome.reason == "error":
        print(f"error: {result.outcome.detail}", file=sys.stderr)
        return EXIT_PART_FAILED if str(result.outcome.detail or "").startswith("robot ") else 3
    if result.outcome.interrupted:
        return 128 + (result.outcome.signal_number or signal.SIGINT)
    return 0


def _ms(value) -> str:
    return "n/a" if value is None else f"{value:.2f}"
