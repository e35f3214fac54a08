"""Sweep planning in-process (``testbed.sweep.planning``): the grid and seeds parsed and checked, the
runs a plan makes, their ids. Nothing runs a simulation; these are what mutation testing judges the
module by (``tests/sweep/test_sweep.py`` runs sweeps, in subprocesses too, and is left out of it)."""

import math

import pytest

from testbed.errors import ScenarioError
from testbed.scenario import load_scenario
from testbed.sweep import planning
from testbed.sweep.planning import SweepError, parse_grid, parse_seeds, plan


def test_grid_values_split_only_at_top_level_commas():
    split = planning._split_top_level
    assert split("1,2") == ["1", "2"]
    assert split("[1, 2],[3, 4]") == ["[1, 2]", "[3, 4]"]
    assert split("{a: 1, b: 2},3") == ["{a: 1, b: 2}", "3"]
    assert split("[[1, 2], [3]],4") == ["[[1, 2], [3]]", "4"]        # depth counted, not just flagged
    assert split("'a,b',\"c,d\",e") == ["'a,b'", '"c,d"', "e"]
    assert split("'a\"b,c',d") == ["'a\"b,c'", "d"]                  # the other quote inside a quote is text
    assert split("x") == ["x"] and split("") == [""]


def test_parse_grid_reads_yaml_values_and_refuses_each_malformed_item():
    assert parse_grid([]) == {}
    assert parse_grid([" tracker.gamma = 1, 2 "]) == {"tracker.gamma": [1, 2]}
    assert parse_grid(["a=null,true,x"]) == {"a": [None, True, "x"]}
    assert parse_grid(["a=1=2"]) == {"a": ["1=2"]}                   # only the first '=' separates
    for items in (["a"], ["=1"], [" =1"], ["a=1", "a=2"], ["a="], ["a=  "], ["a=1,,2"], ["a=1, "], ["a=[1"],
                  ["a=*x"]):
        with pytest.raises(SweepError) as refused:
            parse_grid(items)
        assert str(refused.value).startswith("--grid "), items


def test_parse_seeds_is_a_count_or_a_list():
    assert parse_seeds("4") == 4 and parse_seeds(" 4") == 4
    assert parse_seeds("3,7,11") == [3, 7, 11] and parse_seeds("7,") == [7] and parse_seeds("1, ,2") == [1, 2]
    for text in ("x", ",", "1,x", "", "1.5,2"):
        with pytest.raises(SweepError) as refused:
            parse_seeds(text)
        assert str(refused.value).startswith(f"--seeds {text}: ")


def test_seed_lists():
    seeds = planning._seed_list
    assert seeds(None, 5) == [5]
    assert seeds(1, 5) == [0] and seeds(3, 5) == [0, 1, 2]
    assert seeds([4, 2], 5) == [4, 2] and seeds((9,), 5) == [9]
    for bad in (True, False, 0, -1, [], [1, 1], [1, 2.0], [True], ["1"], 2.5, object()):
        with pytest.raises(SweepError):
            seeds(bad, 5)


def test_check_grid_keeps_lists_sorts_keys_and_refuses_the_rest():
    check = planning._check_grid
    assert check(None) == {}
    assert check({}) == {}
    checked = check({"z.b": (1, 2), "a.c": [3]})
    assert checked == {"a.c": [3], "z.b": [1, 2]} and list(checked) == ["a.c", "z.b"]
    assert isinstance(checked["z.b"], list)
    assert check({"a": [1, 1.5, "1"]}) == {"a": [1, 1.5, "1"]}        # 1 and "1" are different values
    for bad in ([("a", [1])], "a=1", {1: [1]}, {"": [1]}, {"seed": [1, 2]}, {"a": "12"}, {"a": b"12"},
                {"a": {"x": 1}}, {"a": 3}, {"a": []}, {"a": [1, 2, 1]}, {"a": [[1, 2], [1, 2]]}):
        with pytest.raises(SweepError):
            check(bad)


def test_short_names_are_the_shortest_unique_tails():
    short = planning._short_names
    assert short([]) == {}
    assert short(["tracker.gamma", "coordinator.c0"]) == {"tracker.gamma": "gamma", "coordinator.c0": "c0"}
    assert short(["obstacles.0.radius", "obstacles.1.radius"]) == {"obstacles.0.radius": "0.radius",
                                                                    "obstacles.1.radius": "1.radius"}
    assert short(["path.points.1"]) == {"path.points.1": "points.1"}          # an index alone is no name
    assert short(["path.points.-1"]) == {"path.points.-1": "points.-1"}
    assert short(["a.x.r", "b.x.r"]) == {"a.x.r": "a.x.r", "b.x.r": "b.x.r"}
    assert short(["r", "a.r"]) == {"r": "r", "a.r": "a.r"}
    assert short(["7"]) == {"7": "7"}
    assert short(["points.1", "gamma"]) == {"points.1": "points.1", "gamma": "gamma"}


def test_values_are_written_short_in_run_ids():
    fmt = planning._format_value
    assert (fmt(True), fmt(False), fmt(None)) == ("true", "false", "null")
    assert (fmt(0.1), fmt(2.0), fmt(3), fmt("top")) == ("0.1", "2.0", "3", "top")
    assert fmt([5, 0]) == "5,0" and fmt((1, 2.5)) == "1,2.5" and fmt([]) == ""
    assert fmt([True, 1]) == "true,1"                                          # bools are ints: written as such
    assert fmt(["a", 1]) == '["a",1]' and fmt({"b": 1, "a": [2]}) == '{"b":1,"a":[2]}'
    assert fmt(float("inf")) == "inf" and fmt([float("nan")]) == "nan"


def test_run_ids_are_readable_safe_and_hashed_when_altered_or_long():
    short = {"k": "k", "j": "j"}
    assert planning._run_id(short, {"k": 2, "j": "a.b,c+d=e-f"}, 3) == "k=2_j=a.b,c+d=e-f_seed=3"
    odd = planning._run_id(short, {"k": "a/b"}, 0)
    assert odd == "k=a-b_seed=0-" + planning._digest({"k": "a/b"}, 0)
    fits = "x" * (120 - len("k=_seed=0"))
    assert planning._run_id(short, {"k": fits}, 0) == f"k={fits}_seed=0"       # 120 characters: kept
    long = planning._run_id(short, {"k": fits + "x"}, 0)
    assert long == f"k={fits}x_seed=0"[:100] + "-" + planning._digest({"k": fits + "x"}, 0) and len(long) == 109


def test_digests_and_canonical_forms():
    assert planning._canonical({"b": 1, "a": [1, 2]}) == '{"a":[1,2],"b":1}'
    assert planning._digest({"a": 1}, 0) == planning._digest({"a": 1}, 0) != planning._digest({"a": 1}, 1)
    assert len(planning._digest({"a": 1}, 0)) == 8 and int(planning._digest({"a": 1}, 0), 16) >= 0
    assert planning._digest({"a": 1, "b": 2}, 0) == planning._digest({"b": 2, "a": 1}, 0)
    jsonable = planning._jsonable
    assert jsonable(float("inf")) == "inf" and jsonable(-math.inf) == "-inf" and jsonable(float("nan")) == "nan"
    assert jsonable({1: (2, None), "x": [True, 1.5]}) == {"1": [2, None], "x": [True, 1.5]}
    assert jsonable(2.5) == 2.5 and jsonable("s") == "s" and jsonable(complex(1, 2)) == "(1+2j)"
    value = {"a": [1, {"b": 2}]}
    copy = planning._deep_copy(value)
    assert copy == value and copy is not value and copy["a"] is not value["a"] and copy["a"][1] is not value["a"][1]


def test_one_line_errors():
    assert planning._one_line(ScenarioError("a.b", "bad")) == "a.b: bad"
    assert planning._one_line(ValueError("x\n  y\tz")) == "ValueError: x y z"
    long = planning._one_line(RuntimeError("w " * 400))
    assert len(long) == 500 and long.endswith("...") and long.startswith("RuntimeError: w w")
    exact = "e" * (500 - len("OSError: "))
    assert planning._one_line(OSError(exact)) == f"OSError: {exact}"
    over = planning._one_line(OSError(exact + "f"))
    assert len(over) == 500 and over.endswith("e...")
    assert planning._failed("boom") == {"status": "failed", "metrics": None, "error": "boom"}


def test_a_plan_is_one_run_per_grid_point_and_seed_in_order():
    p = plan("paper_fig2", grid={"tracker.gamma": [1, 2], "coordinator.c0": [0.1, 0.2]}, seeds=2)
    assert p.label == "paper_fig2" and p.seeds == [0, 1] and list(p.grid) == ["coordinator.c0", "tracker.gamma"]
    assert [(r.point, r.seed) for r in p.runs] == [
        ({"coordinator.c0": c0, "tracker.gamma": g}, s) for c0 in (0.1, 0.2) for g in (1, 2) for s in (0, 1)]
    assert p.runs[0].id == "c0=0.1_gamma=1_seed=0"
    for r in p.runs:
        assert r.error is None and r.scenario.seed == r.seed
        assert r.scenario.tracker.gamma == r.point["tracker.gamma"] and r.scenario.coordinator.c0 == r.point["coordinator.c0"]
        assert r.scenario.recorder.video is False                        # a sweep is for numbers
    assert p.base.recorder.video is False and p.base.name == "paper_fig2"


def test_a_plan_of_seeds_alone_uses_the_base_and_video_only_when_asked_for():
    assert load_scenario("paper_fig2").backend != "pybullet"
    p = plan("paper_fig2", seeds=[3, 5], overrides=["duration=4"], backend="pybullet")
    assert [(r.point, r.seed, r.id) for r in p.runs] == [({}, 3, "seed=3"), ({}, 5, "seed=5")]
    assert p.base.duration == 4 and p.base.backend == "pybullet" and all(r.scenario.duration == 4 for r in p.runs)
    assert all(r.scenario.backend == "pybullet" for r in p.runs)
    assert plan(load_scenario("paper_fig2"), seeds=1, backend="pybullet").base.backend == "pybullet"
    asked = plan("paper_fig2", seeds=1, overrides={"recorder.video": True})
    assert asked.base.recorder.video is True
    assert plan("paper_fig2", grid={"recorder.video": [True, False]}).runs[0].scenario.recorder.video is True
    assert plan("paper_fig2", grid={"recorder": [{"video": True}]}).runs[0].scenario.recorder.video is True
    only_grid = plan("paper_fig2", grid={"tracker.gamma": [2]})
    assert only_grid.seeds == [only_grid.base.seed] and only_grid.runs[0].seed == only_grid.base.seed


def test_a_plan_from_a_scenario_object_is_the_same_as_from_its_name():
    scenario = load_scenario("paper_fig2")
    by_object = plan(scenario, grid={"tracker.gamma": [1, 2]}, seeds=1)
    by_name = plan("paper_fig2", grid={"tracker.gamma": [1, 2]}, seeds=1)
    assert by_object.label == scenario.name
    assert [(r.id, r.scenario) for r in by_object.runs] == [(r.id, r.scenario) for r in by_name.runs]
    assert by_object.base == by_name.base


def test_a_plan_refuses_bad_input_before_anything_runs():
    with pytest.raises(SweepError) as nothing:
        plan("paper_fig2")                                                # nothing to sweep
    assert str(nothing.value).startswith("nothing to sweep")
    with pytest.raises(SweepError) as unknown:
        plan("paper_fig2", grid={"tracker.gama": [1]})
    assert str(unknown.value).startswith("paper_fig2: grid tracker.gama: unknown field")
    with pytest.raises(SweepError) as deeper:
        plan("paper_fig2", grid={"obstacles.9.radius": [0.1]})
    assert str(deeper.value).startswith("paper_fig2: grid obstacles.9.radius: obstacles.9: ")
    with pytest.raises(SweepError) as clash:
        plan("paper_fig2", grid={"tracker.gamma": [1]}, overrides=["tracker.gamma=2"])
    assert str(clash.value).startswith("grid tracker.gamma: also set by an override (tracker.gamma)")
    for grid, overrides in (({"tracker.gamma": [1]}, ["tracker.gamma=2"]),
                            ({"tracker.gamma": [1]}, ["tracker=paper"]),    # an override above the key
                            ({"tracker": [{"gamma": 1}]}, ["tracker.gamma=2"]),  # ... or below it
                            ({"tracker.gama": [1]}, None), ({"obstacles.9.radius": [0.1]}, None)):
        with pytest.raises(SweepError):
            plan("paper_fig2", grid=grid, overrides=overrides)
    with pytest.raises(ScenarioError) as bad_override:
        plan("paper_fig2", seeds=1, overrides=["tracker.gamma=-1"])
    assert bad_override.value.source == "paper_fig2"
    with pytest.raises(ScenarioError) as bad_object:
        plan(load_scenario("paper_fig2"), seeds=1, overrides=["tracker.gamma=-1"])
    assert bad_object.value.source == "paper_fig2" and bad_object.value.field_path == "tracker.gamma"
    with pytest.raises(ScenarioError) as bad_base:                       # valid fields, refused by prepare
        plan("paper_fig2", seeds=1, overrides=["formation.spacing=0.1", "formation.shape=line"])
    assert bad_base.value.source == "paper_fig2"


def test_a_grid_value_that_makes_one_run_invalid_fails_that_run_only():
    p = plan("paper_fig2", grid={"tracker.gamma": [1, -1]}, seeds=1)
    good, bad = p.runs
    assert good.error is None and good.scenario is not None
    assert bad.scenario is None and bad.error.startswith("paper_fig2: tracker.gamma: ")


def test_run_ids_that_collide_get_the_hash_of_their_exact_point():
    # 0.1 and "0.1" both write as 0.1: the ids would collide, so both get their own hash
    p = plan("paper_fig2", grid={"name": [0.1, "0.1", "x"]}, seeds=1)
    ids = [r.id for r in p.runs]
    assert len(set(ids)) == 3
    assert ids[0] == "name=0.1_seed=0-" + planning._digest({"name": 0.1}, 0)
    assert ids[1] == "name=0.1_seed=0-" + planning._digest({"name": "0.1"}, 0)
    assert ids[2] == "name=x_seed=0"
    assert [(r.point, r.seed) for r in p.runs] == [({"name": v}, 0) for v in (0.1, "0.1", "x")]
