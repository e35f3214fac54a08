"""A benchmark suite small enough for tests: the machinery of v1 (its four kinds of condition,
two controllers) on two cheap kinematic tasks."""

from pathlib import Path

import pytest

TINY = """\
name: tiny
description: two kinematic tasks under v1's four conditions
draws: 2
carry_over: {coordinator: [c0], tracker: [obstacle_distance, obstacle_brake]}
tasks:
  triangle: {scenario: carry_triangle, set: {backend: kinematic, path.points: [[0, 0], [2, 0], [2, 1.5], [4, 1.5]],
                                              path.corner_radius: 0.7, duration: 40}}
  swap: {scenario: swap, set: {duration: 30}}
conditions:
  nominal: {draws: 1}
  standard: {faults: standard}
  robot_fails: {faults: robot_fails}
  degraded_links: {set: {communication.delay: 0.2, communication.loss: 0.3, communication.model: gilbert_elliott,
                         communication.burst: 10}}
"""


@pytest.fixture
def tiny_suite(tmp_path) -> Path:
    path = tmp_path / "tiny.yaml"
    path.write_text(TINY)
    return path


def write_suite(directory: Path, text: str = TINY) -> Path:
    directory.mkdir(parents=True, exist_ok=True)
    path = directory / "tiny.yaml"
    path.write_text(text)
    return path
