"""Runs the interop tests read: written once per session into a temporary directory."""

from __future__ import annotations

import pytest

from testbed.runner import run
from testbed.scenario import load_scenario

# walls (boxes), discs, a safety filter and a fault: every topic and entity the exports know but
# the payload, which only the PyBullet world carries
SCENE = {"backend": "kinematic", "duration": 4.0, "recorder.video": False, "safety.type": "barrier",
         "obstacles": [{"at": [2.0, 1.2], "radius": 0.25}, {"box": {"center": [3.0, -1.0], "size": [2.0, 0.2]}}],
         "faults": [{"type": "stall", "robot": 1, "at": 1.0, "duration": 1.0}]}


def make_run(directory, name="carry_triangle", overrides=None, **options):
    return run(scenario=load_scenario(name, {**SCENE, **(overrides or {})}), out=directory, plots=False, **options)


@pytest.fixture(scope="session")
def scene_run(tmp_path_factory):
    """A kinematic run with walls, discs, the barrier filter and a stall, recorder.mcap on."""
    return make_run(tmp_path_factory.mktemp("interop") / "scene", overrides={"recorder.mcap": True})


@pytest.fixture(scope="session")
def payload_run(tmp_path_factory):
    """A short PyBullet carry: the payload's pose is logged."""
    return run(scenario=load_scenario("carry_triangle", {"duration": 2.0, "recorder.video": False}),
               out=tmp_path_factory.mktemp("interop") / "payload", plots=False)
