"""``python -m benchmarks --quick`` never rewrites the tracked results.json (issue 16)."""

import json

import benchmarks.__main__ as bench
from benchmarks import sections


def test_quick_writes_only_where_told_and_a_full_run_writes_results_json(tmp_path, monkeypatch):
    tracked = tmp_path / "results.json"
    tracked.write_text('{"tracked": true}\n')
    monkeypatch.setattr(bench, "HERE", tmp_path)
    monkeypatch.setattr(sections, "SECTIONS", {"one": lambda quick: iter([sections.row("a figure", 1.0, "ratio")])})
    assert bench.main(["--quick"]) == 0
    assert json.loads(tracked.read_text()) == {"tracked": True}          # untouched
    assert bench.main(["--quick", "--out", str(tmp_path / "quick.json")]) == 0
    assert json.loads((tmp_path / "quick.json").read_text())["quick"] is True
    assert bench.main([]) == 0                                            # a full run replaces it
    report = json.loads(tracked.read_text())
    assert report["quick"] is False and report["rows"][0]["name"] == "a figure"
    assert not list(tmp_path.glob("*.tmp"))
