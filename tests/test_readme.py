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


if __name__ == "__main__":   # python tests/test_readme.py: rewrite the README's field table from the code
    readme = ROOT / "README.md"
    text = readme.read_text()
    head, rest = text.split("<!-- fields:begin -->\n", 1)
    _, tail = rest.split("\n<!-- fields:end -->", 1)
    readme.write_text(f"{head}<!-- fields:begin -->\n{field_reference()}\n<!-- fields:end -->{tail}")
