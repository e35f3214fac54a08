"""``base: NAME_OR_FILE``: a scenario file on top of a built-in scenario or another file."""

from __future__ import annotations

import subprocess
import sys

import pytest

from testbed.errors import ScenarioError
from testbed.scenario import load_scenario


def _write(path, text):
    path.write_text(text)
    return path


def test_a_file_based_on_a_builtin_is_the_builtin_with_its_fields_on_top(tmp_path):
    """Fields given replace the base's (a mapping key by key: tracker.gamma changes, the
    tracker's other gains stay); everything not given is the base's."""
    path = _write(tmp_path / "mine.yaml", "base: carry_triangle\nname: mine\nduration: 12\ntracker: {gamma: 3.5}\n")
    mine, base = load_scenario(path), load_scenario("carry_triangle")
    assert (mine.name, mine.duration) == ("mine", 12.0)
    assert mine.tracker.get("gamma") == 3.5 and mine.tracker.type == base.tracker.type
    assert mine.tracker.get("k") == base.tracker.get("k")
    assert mine.path == base.path and mine.payload == base.payload and mine.robots == base.robots


def test_a_base_file_beside_it_and_a_chain_of_bases(tmp_path):
    """A relative base is looked for beside the file; a base may have its own base; lists are
    replaced whole, not merged."""
    _write(tmp_path / "middle.yaml", "base: carry_triangle\nduration: 20\nobstacles: [{at: [3, 0], radius: 0.2}]\n")
    top = _write(tmp_path / "top.yaml", "base: middle.yaml\nname: top\nobstacles: [{at: [5, 1], radius: 0.3}]\n")
    scenario = load_scenario(top)
    assert scenario.duration == 20.0 and scenario.name == "top"
    assert [(o.at, o.radius) for o in scenario.obstacles] == [((5.0, 1.0), 0.3)]


def test_a_section_of_another_type_starts_from_that_types_defaults(tmp_path):
    """The base's paper gains do not carry into a kanayama tracker (it has no gamma)."""
    path = _write(tmp_path / "k.yaml", "base: carry_triangle\ntracker: {type: kanayama}\n")
    tracker = load_scenario(path).tracker
    assert tracker.type == "kanayama" and tracker.get("gamma") is None


@pytest.mark.parametrize("text, message", [
    ("base: carry_trianglee\n", "base: no scenario or file named 'carry_trianglee' (did you mean 'carry_triangle'?)"),
    ("base: [carry_triangle]\n", "base: must be a scenario name or a scenario file's path, got ['carry_triangle']"),
    ("base: missing.yaml\n", "base: no such file"),
    ("base: self.yaml\n", "base: the bases form a loop: self.yaml -> self.yaml"),
], ids=["misspelt", "list", "missing_file", "loop"])
def test_a_bad_base_is_named_in_one_line(tmp_path, text, message):
    path = _write(tmp_path / "self.yaml", text)
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert str(info.value) == f"{path}: {message}"


def test_an_error_inside_the_base_names_the_base_and_exits_2(tmp_path):
    """The user's file is the one on the error line, the base and its own error after it; exit
    2, one line, nothing else printed."""
    _write(tmp_path / "broken.yaml", "duration: [1, 2\n")
    path = _write(tmp_path / "mine.yaml", "base: broken.yaml\n")
    proc = subprocess.run([sys.executable, "-m", "testbed", "validate", str(path)], capture_output=True, text=True,
                          timeout=60)
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2 and len(lines) == 1, proc.stderr
    assert lines[0].startswith(f"error: {path}: base: 'broken.yaml': {tmp_path / 'broken.yaml'}: (yaml): line ")
