"""The README states what the code does: its test command is CI's, its commands are ones the CLI
accepts, its Python example runs as written, its links reach pages that exist, and it stays short.

What moved from the README to the documentation site keeps its tests there: the field reference
and the performance table in tests/test_docs.py, the learning example in tests/envs/test_envs.py.
"""

import re
import shlex
from pathlib import Path

import numpy as np
import pytest

from testbed.cli import _parser

ROOT = Path(__file__).parents[1]
README = (ROOT / "README.md").read_text()


def _blocks(language):
    return re.findall(rf"```{language}\n(.*?)```", README, flags=re.S)


def test_ci_runs_exactly_the_readme_test_command():
    ci = (ROOT / ".ci" / "run").read_text()
    command = ci.strip().splitlines()[-1]
    assert command.startswith("python3 -m venv .venv") and "pytest" in command
    assert f"```sh\n{command}\n```" in README


def test_the_two_commands_come_first_install_and_run_then_install_and_test():
    first, second = _blocks("sh")[:2]
    assert first.strip().endswith("pip install . && formation-testbed run")
    assert second.strip() == (ROOT / ".ci" / "run").read_text().strip().splitlines()[-1]


def test_the_all_extra_is_every_extra_the_readme_lists_for_it():
    import tomllib

    extras = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["optional-dependencies"]
    (members,) = re.fullmatch(r"formation-testbed\[(.*)\]", extras["all"][0]).groups()
    listed, left_out = re.search(r"installs every\s+feature's extra \(([^;]*); not ([^)]*)\)", README).groups()
    assert listed.split(", ") == members.split(",")
    assert set(extras) == {"all", *listed.split(", "), *left_out.split(", ")}


def test_the_readme_is_a_first_screen_of_at_most_300_lines():
    assert len(README.splitlines()) <= 300


def test_every_formation_testbed_command_in_the_readme_is_one_the_cli_accepts():
    commands = []
    for block in _blocks("sh"):
        for line in block.replace("\\\n", " ").splitlines():
            for part in line.split("#")[0].split("&&"):
                words = shlex.split(part)
                if words[:1] == ["formation-testbed"]:
                    commands.append(words[1:])
    assert len(commands) >= 9
    for args in commands:
        _parser().parse_args(args)   # an unknown command or option exits 2 (SystemExit)


@pytest.mark.slow
def test_the_readme_python_example_runs_as_written():
    (code,) = _blocks("python")
    namespace = {}
    exec(compile(code, "README.md (Python)", "exec"), namespace)
    result = namespace["result"]
    assert namespace["scenario"].tracker.gamma == 4.0
    assert np.isfinite(result.metrics["tracking_error_mean"])
    assert result.log["rho"].shape == (len(result.log["t"]), namespace["scenario"].robots.count)


def test_every_relative_link_in_the_readme_names_a_file_that_exists():
    links = re.findall(r"\]\(([^)#]+)(?:#[^)]*)?\)", README)
    relative = [link for link in links if "://" not in link]
    assert relative and all((ROOT / link).exists() for link in relative), \
        [link for link in relative if not (ROOT / link).exists()]

