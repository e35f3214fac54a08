"""Checks across fields (``validate``) and the field reference (``field_reference``)."""

from __future__ import annotations

import dataclasses
import re
import typing

import yaml

from testbed import registry
from testbed.errors import ScenarioError
from testbed.scenario.fields import Section, _join, _plain, element_type
from testbed.scenario.schema import MAX_ROBOTS, Scenario

_PLAIN_NAME = re.compile(r"[A-Za-z0-9._-]{1,100}")


def validate(scenario: Scenario) -> None:
    """Checks that need more than one field. Raises ScenarioError naming the field."""
    if not _PLAIN_NAME.fullmatch(scenario.name) or scenario.name in (".", ".."):
        raise ScenarioError("name", f"must be a plain name of letters, digits, '.', '_' or '-' (it names the results "
                            f"directory), got {scenario.name!r}")
    rates = scenario.rates
    if rates.physics_hz % rates.control_hz:
        raise ScenarioError("rates.control_hz", f"must divide physics_hz ({rates.physics_hz}), got {rates.control_hz}")
    robots = scenario.robots
    if robots.count > MAX_ROBOTS:
        raise ScenarioError("robots.count", f"at most {MAX_ROBOTS:,} robots (every per-robot array is built "
                            f"before the run), got {robots.count:,}")
    if robots.start is not None and len(robots.start) != robots.count:
        raise ScenarioError("robots.start", f"has {len(robots.start)} poses for {robots.count} robots")
    recorder = scenario.recorder
    if recorder.camera == "fixed" and (recorder.eye is None or recorder.target is None):
        raise ScenarioError("recorder.eye" if recorder.eye is None else "recorder.target",
                            "camera: fixed needs both recorder.eye and recorder.target")
    for name in ("width", "height"):
        if recorder.video and getattr(recorder, name) % 2:
            raise ScenarioError(f"recorder.{name}", f"must be even for video (4:2:0 codecs), got {getattr(recorder, name)}")
    if any(t < 0 for t in recorder.snapshots):
        raise ScenarioError("recorder.snapshots", "times must be ≥ 0")
    for k, obstacle in enumerate(scenario.obstacles):
        if (obstacle.at is None) == (obstacle.box is None):
            raise ScenarioError(f"obstacles.{k}.at" if obstacle.at is None else f"obstacles.{k}.box",
                                "an obstacle is round (at, radius) or a box (box), one of the two")
        if obstacle.box is not None and min(obstacle.box.size) <= 0:
            raise ScenarioError(f"obstacles.{k}.box.size", f"side lengths must be > 0, got {list(obstacle.box.size)}")
    path = scenario.path
    if path.type == "planned":
        for name in ("start", "goal"):
            if getattr(path, name) is None:
                raise ScenarioError(f"path.{name}", "type: planned needs the leader's start and goal [x, y, heading]")
        if path.bounds is not None and not (path.bounds[0] < path.bounds[2] and path.bounds[1] < path.bounds[3]):
            raise ScenarioError("path.bounds", "must be [x_min, y_min, x_max, y_max] with min < max")
    _check_realism(scenario)


# the faults a plant without wheels, contact or forces cannot show
BULLET_ONLY_FAULTS = ("wheel_slip", "motor_weak", "push")
ROBOT_FAULTS = ("stall", "wheel_slip", "motor_weak", "wheel_noise", "sensor_dropout", "fail")


MAX_NOISE_STD = 1e150   # a larger std has a variance past the largest float


def _check_realism(scenario: Scenario) -> None:
    """Sensing, communication and fault fields that only make sense together."""
    s = scenario.sensing
    control_hz = scenario.rates.control_hz
    if s.estimator == "ekf":
        if s.fix_rate > control_hz:
            raise ScenarioError("sensing.fix_rate", f"must be at most the control rate ({control_hz} Hz), "
                                f"got {s.fix_rate:g}")
    if not s.fix_loss < 1:
        raise ScenarioError("sensing.fix_loss", f"must be below 1, got {s.fix_loss:g}")
    # the EKF's noises: it squares them into variances (an overflow there was a traceback); the noisy
    # estimator's position_noise and heading_noise are only multiplied by draws, and a huge one ends
    # the run diverged
    for name in ("fix_noise", "fix_heading_noise", "odometry_noise", "gyro_noise"):
        std = getattr(s, name)
        if not std <= MAX_NOISE_STD:
            raise ScenarioError(f"sensing.{name}", f"must be at most {MAX_NOISE_STD:g} (its square is a variance, "
                                f"a finite number), got {std:g}")
    c = scenario.communication
    if not c.loss < 1:
        raise ScenarioError("communication.loss", f"must be below 1, got {c.loss:g}")
    if c.burst < 1:
        raise ScenarioError("communication.burst", f"must be ≥ 1 message, got {c.burst:g}")
    m = scenario.robots.count
    for k, f in enumerate(scenario.faults):
        where = f"faults.{k}"
        if not f.at < scenario.duration:
            raise ScenarioError(f"{where}.at", f"must be before the end of the run (duration {scenario.duration:g} s), "
                                f"got {f.at:g} s: the fault would never act")
        if f.robot is not None and f.robot >= m:
            raise ScenarioError(f"{where}.robot", f"robot index must be 0..{m - 1}, got {f.robot}")
        if f.type in ROBOT_FAULTS and f.robot is None:
            raise ScenarioError(f"{where}.robot", f"a {f.type} fault needs the robot it applies to")
        if f.type == "fail" and f.duration is not None:
            raise ScenarioError(f"{where}.duration", "a failed robot stays failed: omit duration")
        if scenario.backend != "pybullet" and f.type in BULLET_ONLY_FAULTS:
            raise ScenarioError(f"{where}.type", f"{f.type} needs the pybullet backend (wheels, contact and forces), "
                                f"not {scenario.backend}")
        if f.type == "push" and f.robot is None and scenario.payload.mode == "none":
            raise ScenarioError(f"{where}.robot", "a push without a robot acts on the payload, and there is none")


def field_reference() -> str:
    """The README's field table: every field with its unit, default and description."""
    rows = ["| field | unit | default | description |", "|---|---|---|---|"]

    def walk(cls, prefix):
        hints = typing.get_type_hints(cls)
        for f in dataclasses.fields(cls):
            name = _join(prefix, f.name)
            if hints[f.name] is Section:
                section(f.metadata["kind"], name, f.metadata["doc"])
                continue
            if dataclasses.is_dataclass(hints[f.name]):
                walk(hints[f.name], name)
                continue
            element = element_type(hints[f.name])
            if element is not None:
                rows.append(f"| `{name}` | | `[]` | {f.metadata['doc']} |")
                walk(element, f"{name}.N")
                continue
            inner = [a for a in typing.get_args(hints[f.name]) if dataclasses.is_dataclass(a)]
            if inner:   # an optional section: its own row, then its fields
                rows.append(f"| `{name}` | | `null` | {f.metadata['doc'].replace('|', '/')} |")
                walk(inner[0], name)
                continue
            if f.default is not dataclasses.MISSING:
                default = f.default
            elif f.default_factory is not dataclasses.MISSING:
                default = f.default_factory()
            else:
                default = "(required)"
            shown = "(required)" if default == "(required)" else yaml.safe_dump(_plain(default), default_flow_style=True).strip()
            shown = shown.removesuffix("\n...").removesuffix(" ...")
            rows.append(f"| `{name}` | {f.metadata.get('unit', '')} | `{shown}` | {f.metadata['doc'].replace('|', '/')} |")

    def section(kind, name, doc):
        rows.append(f"| `{name}.type` | | `{registry.DEFAULT_TYPES[kind]}` | {doc.replace('|', '/')} |")
        for type_name in registry.builtin_names(kind):
            for p in registry.schema(registry.factory_for(kind, type_name)).parameters.values():
                shown = yaml.safe_dump(_plain(p.default), default_flow_style=True).strip()
                shown = shown.removesuffix("\n...").removesuffix(" ...")
                doc_ = p.meta.doc.replace("|", "/")
                rows.append(f"| `{name}.{p.name}` | {p.meta.unit} | `{shown}` | type {type_name}: {doc_} |")

    walk(Scenario, "")
    return "\n".join(rows)
