"""The README states what the code does: its field table and its test command are the real ones."""

from pathlib import Path

from testbed.scenario import field_reference

ROOT = Path(__file__).parents[1]


def test_readme_field_reference_matches_the_scenario_dataclasses():
    text = (ROOT / "README.md").read_text()
    table = text.split("<!-- fields:begin -->\n", 1)[1].split("\n<!-- fields:end -->", 1)[0]
    assert table == field_reference(), "README field table is stale: regenerate it from field_reference()"


def test_ci_runs_exactly_the_readme_test_command():
    readme = (ROOT / "README.md").read_text()
    ci = (ROOT / ".ci" / "run").read_text()
    command = ci.strip().splitlines()[-1]
    assert command.startswith("python3 -m venv .venv") and "pytest" in command
    assert f"```sh\n{command}\n```" in readme
