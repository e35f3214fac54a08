"""The README's promise for the three shipped scenarios that need an extra: without it they stop
at once, one line naming the extra, exit 2, nothing written (the package import fails as if not
installed: its ``sys.modules`` entry set to None)."""

import sys

import pytest

from testbed import build
from testbed.cli import main

CASES = [("swap", "daqp", "[safety]"), ("swap", "osqp", "[safety]"), ("swap", "scipy", "[safety]"),
         ("carry_doorway", "ompl", "[planning]"), ("push_corridor", "ompl", "[planning]"),
         ("carry_doorway", "shapely", "[planning]")]


@pytest.mark.parametrize("scenario, module, extra", CASES)
def test_a_shipped_scenario_without_its_extra_stops_at_once_naming_it(tmp_path, capsys, monkeypatch, scenario,
                                                                        module, extra):
    monkeypatch.setitem(sys.modules, module, None)
    monkeypatch.setattr(build, "_PLANS", {})   # a path planned earlier in this process would not import OMPL
    for argv in (["validate", scenario], ["run", scenario, "--no-video", "--quiet", "--out", str(tmp_path / "run")]):
        code = main(argv)
        err = capsys.readouterr().err
        assert code == 2 and err.startswith(f"error: {scenario}: ") and err.count("\n") == 1, err
        assert f"pip install 'formation-testbed{extra}'" in err, err
    assert not (tmp_path / "run").exists()
