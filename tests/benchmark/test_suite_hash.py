"""suite_hash freezes a suite: a change to the file or to a task's scenario file changes it, and
results of different hashes are refused on one leaderboard, in one line naming both hashes."""

import json

import pytest

from testbed import cli
from testbed.benchmark import BenchmarkError, Controller, load_suite, merge, read_results, run_benchmark
from tests.benchmark.conftest import TINY, write_suite

V1_TASKS = ["carry_triangle", "carry_square_obstacles", "carry_doorway", "push_line", "push_turn", "push_corridor",
            "paper_fig2", "swap"]
V1_CONDITIONS = ["nominal", "standard", "robot_fails", "degraded_links"]


def test_the_shipped_suites_have_the_issues_cells_and_different_hashes():
    v1, lite = load_suite("v1"), load_suite("v1-lite")
    for suite in (v1, lite):
        assert list(suite.tasks) == V1_TASKS and list(suite.conditions) == V1_CONDITIONS
        links = suite.conditions["degraded_links"].overrides
        assert links == {"communication.delay": 0.2, "communication.loss": 0.3,
                         "communication.model": "gilbert_elliott", "communication.burst": 10}
        assert suite.conditions["standard"].faults == "standard"
        assert suite.conditions["robot_fails"].faults == "robot_fails"
        assert suite.conditions["nominal"].faults == "none" and not suite.conditions["nominal"].overrides
    assert len(v1.hash) == 16 and v1.hash != lite.hash
    assert all(lite.draws_of(c) < v1.draws_of(c) for c in V1_CONDITIONS)
    assert load_suite("v1").hash == v1.hash   # the same content, the same hash


def test_a_changed_suite_file_changes_the_hash_and_its_layout_does_not(tmp_path):
    base = load_suite(write_suite(tmp_path / "a")).hash
    assert load_suite(write_suite(tmp_path / "b", "# a comment\n" + TINY.replace("draws: 2", "draws:   2"))).hash == base
    for old, new in (("draws: 2", "draws: 3"), ("communication.delay: 0.2", "communication.delay: 0.25"),
                     ("duration: 30", "duration: 31"), ("faults: robot_fails", "faults: standard")):
        assert old in TINY
        assert load_suite(write_suite(tmp_path / "c", TINY.replace(old, new))).hash != base, new


def test_a_changed_scenario_file_of_a_task_changes_the_hash(tmp_path):
    (tmp_path / "line.yaml").write_text("name: line\nbackend: kinematic\npath: {type: line, points: [[0, 0], [2, 0]]}\n")
    text = TINY.replace("scenario: swap, set: {duration: 30}", "scenario: line.yaml")
    first = load_suite(write_suite(tmp_path, text))
    assert first.tasks["swap"].scenario.name == "line"   # a file beside the suite
    (tmp_path / "line.yaml").write_text("name: line\nbackend: kinematic\npath: {type: line, points: [[0, 0], [3, 0]]}\n")
    assert load_suite(tmp_path / "tiny.yaml").hash != first.hash


def _one_trial_suite(directory, draws=1):
    return write_suite(directory, TINY.replace("draws: 2", f"draws: {draws}").split("conditions:")[0]
                       + "conditions:\n  nominal: {}\n")


@pytest.mark.slow
def test_results_of_different_hashes_refuse_to_merge_in_one_line_naming_both(tmp_path, capsys):
    one = Controller("paper", "paper")
    a = run_benchmark(_one_trial_suite(tmp_path / "sa"), out=tmp_path / "a", controllers_=[one], workers=1)
    b = run_benchmark(_one_trial_suite(tmp_path / "sb", draws=2), out=tmp_path / "b", controllers_=[one], workers=1)
    ha, hb = a.results["suite_hash"], b.results["suite_hash"]
    assert ha != hb
    with pytest.raises(BenchmarkError) as refused:
        merge([read_results(tmp_path / "a"), read_results(tmp_path / "b")])
    assert ha in str(refused.value) and hb in str(refused.value) and "\n" not in str(refused.value)
    assert merge([read_results(tmp_path / "a"), read_results(tmp_path / "a")]) == a.results["cells"]

    before = {p: p.read_bytes() for p in (tmp_path / "a").iterdir() if p.is_file()}
    for argv in (["--suite", str(tmp_path / "sb" / "tiny.yaml"), "--out", str(tmp_path / "a")],     # into a's directory
                 ["--suite", str(tmp_path / "sb" / "tiny.yaml"), "--merge", str(tmp_path / "a"), "--out",
                  str(tmp_path / "c")]):                                                           # or beside a's cells
        assert cli.main(["benchmark", *argv, "--coordinator", "paper", "--tracker", "paper", "--quiet"]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and err.startswith("error: ") and ha in err and hb in err, err
    assert {p: p.read_bytes() for p in (tmp_path / "a").iterdir() if p.is_file()} == before
    assert not (tmp_path / "c").exists()
    json.loads((tmp_path / "a" / "results.json").read_text())


def test_a_changed_fault_set_changes_the_hash_of_the_suites_drawing_from_it(tmp_path, monkeypatch):
    from testbed.realism import fault_sets

    path = write_suite(tmp_path)
    base = load_suite(path).hash
    harder = {**fault_sets.STANDARD, "faults": [{**f, "force": 20.0} if f["type"] == "push" else f
                                               for f in fault_sets.STANDARD["faults"]]}
    monkeypatch.setitem(fault_sets.NAMED, "standard", harder)
    assert load_suite(path).hash != base
    # a suite whose conditions draw no standard faults does not depend on it
    nominal_only = write_suite(tmp_path / "n", TINY.split("conditions:")[0] + "conditions:\n  nominal: {}\n")
    monkeypatch.setitem(fault_sets.NAMED, "standard", fault_sets.STANDARD)
    before = load_suite(nominal_only).hash
    monkeypatch.setitem(fault_sets.NAMED, "standard", harder)
    assert load_suite(nominal_only).hash == before
