"""Scenario fuzzing (issue 18): random mutations of every embedded scenario, and YAML oddities.

Each case is a YAML file. The property: loading it (``load_scenario`` and ``build.prepare``, the
checks ``python -m testbed validate`` makes) either gives a Scenario or raises
ScenarioError whose text is one line (the CLI prints it as ``error: FILE: field.path: what``
and exits 2) — never another exception, a hang or unbounded memory. Where the mutation
itself decides the answer, the error must also name the field: an unknown key inserted at
``a.b`` is reported at ``a.b.KEY``; a number, list or value of the wrong type put at a field
is reported at that field (or an element of it).

The cases are generated from a fixed seed (``SEED``), ``MUTATIONS_PER_SCENARIO`` per embedded
scenario plus the hand-written oddities of ``ODDITIES``. They all run in one worker
subprocess whose address space is limited to ``MEMORY_LIMIT_BYTES``, each case under a
``CASE_SECONDS`` CPU-time timer, so a hang or a memory blow-up is reported for its case instead of
taking the suite down. A few cases also go through ``python -m testbed validate`` to check
the exit code and the single stderr line end to end.

Run as a script (``python tests/scenario/test_fuzz_scenarios.py DIR``) this file is that worker.
"""

from __future__ import annotations

import json
import math
import os
import resource
import signal
import subprocess
import sys
import time
import zlib
from pathlib import Path

import numpy as np
import pytest
import yaml

SEED = 20261215
MUTATIONS_PER_SCENARIO = 16
CASE_SECONDS = 2.0   # CPU seconds (a timer on CPU time: a busy machine does not trip it)
MEMORY_LIMIT_BYTES = 2 << 30
SCENARIO_DIR = Path(__file__).resolve().parents[2] / "testbed" / "scenarios"
SCENARIOS = sorted(SCENARIO_DIR.glob("*.yaml"))

# -- mutations of parsed scenarios ---------------------------------------------------------------

UNKNOWN_KEYS = ["colour", "gama", "ünïcødé", "__class__", "1", "null_", "k" * 300, "x y", "🙂"]
WRONG_TYPES = {
    "text": "not a number ☃", "list": [1, 2], "mapping": {"k": 1}, "bool": True, "null": None,
    "int": 3, "float": 2.5, "nested": [[[1]]],
}
OUT_OF_RANGE = [-1, 0, -1e-12, 1e308, -1e308, math.inf, -math.inf, math.nan, 10**20, 2**63, 1e-320, 1e6]
UNICODE = ["名前", "e\u0301", "\u202eevil", "🙂" * 50, "a\u0000b", "\ufeffbom", "Ω≈ç√"]


def _nodes(value, path=()):
    """(path, value) for every node below the root (mapping values and list items)."""
    if isinstance(value, dict):
        for key, item in value.items():
            yield (*path, key), item
            yield from _nodes(item, (*path, key))
    elif isinstance(value, list):
        for i, item in enumerate(value):
            yield (*path, i), item
            yield from _nodes(item, (*path, i))


def _parent(data, path):
    for key in path[:-1]:
        data = data[key]
    return data


def _dotted(path) -> str:
    return ".".join(str(p) for p in path)


def _kind(value) -> str:
    if isinstance(value, bool):
        return "bool"
    if isinstance(value, (int, float)):
        return "number"
    return type(value).__name__


def mutate(data: dict, rng: np.random.Generator) -> tuple[dict, str, dict]:
    """One random mutation of a (copied) scenario: (data, description, expectation).

    expectation: {"error_at": dotted path} when the error must name that field (or an element
    of it), {} when validating or any one-line error is right.
    """
    data = json.loads(json.dumps(data))   # a deep copy of plain YAML data
    nodes = list(_nodes(data))
    kind = rng.choice(["drop", "retype", "range", "unknown", "unicode"], p=[0.2, 0.25, 0.25, 0.2, 0.1])
    if kind == "drop":
        path, _ = nodes[rng.integers(len(nodes))]
        parent = _parent(data, path)
        del parent[path[-1]]
        return data, f"drop {_dotted(path)}", {}
    if kind == "unknown":
        mappings = [()] + [p for p, v in nodes if isinstance(v, dict)]
        path = mappings[rng.integers(len(mappings))]
        key = UNKNOWN_KEYS[rng.integers(len(UNKNOWN_KEYS))]
        target = _parent(data, (*path, None))
        target[key] = 1
        return data, f"unknown key {_dotted((*path, key))}", {"error_at": _dotted((*path, key)), "exact": True}
    leaves = [(p, v) for p, v in nodes if not isinstance(v, (dict, list))]
    if kind == "range":
        numbers = [(p, v) for p, v in leaves if _kind(v) == "number"]
        path, _ = numbers[rng.integers(len(numbers))]
        value = OUT_OF_RANGE[rng.integers(len(OUT_OF_RANGE))]
        _parent(data, path)[path[-1]] = value
        expect = {"error_at": _dotted(path)} if isinstance(value, float) and not math.isfinite(value) else {}
        return data, f"{_dotted(path)} = {value!r}", expect
    if kind == "unicode":
        texts = [(p, v) for p, v in leaves if isinstance(v, str)]
        path, _ = texts[rng.integers(len(texts))]
        value = UNICODE[rng.integers(len(UNICODE))]
        _parent(data, path)[path[-1]] = value
        return data, f"{_dotted(path)} = {value!r}", {}
    path, old = leaves[rng.integers(len(leaves))]
    names = [n for n, v in WRONG_TYPES.items() if _kind(v) != _kind(old) and not (_kind(old) == "number" and n in ("int", "float"))]
    name = names[rng.integers(len(names))]
    _parent(data, path)[path[-1]] = WRONG_TYPES[name]
    # a mapping is never a valid leaf; anything but a number is never a valid number
    expect = {"error_at": _dotted(path)} if name == "mapping" or (_kind(old) == "number" and name != "null") else {}
    return data, f"{_dotted(path)} = {name} {WRONG_TYPES[name]!r}", expect


# -- YAML oddities (text, not data) --------------------------------------------------------------

def _bomb(levels: int, width: int) -> str:
    lines = ["a0: &a0 [lol]"]
    for k in range(1, levels):
        lines.append(f"a{k}: &a{k} [" + ", ".join([f"*a{k - 1}"] * width) + "]")
    return "\n".join(lines) + f"\nname: *a{levels - 1}\n"


BASE = "name: odd\nbackend: kinematic\nduration: 5.0\n"
ODDITIES = {
    # name: (text or bytes, expectation, known class of issue 16 item 9 or None)
    "anchor_and_alias_reused_point": (BASE + "path: {type: line, points: [&p [0, 0], [4, 0]]}\n"
                                      "obstacles: [{at: *p, radius: 0.2}]\n", {}, None),
    "merge_key": (BASE + "base: &g {c: 0.5}\ncoordinator: {<<: *g, c0: 0.1}\n", {"error_at": "base", "exact": True}, None),
    "merge_key_into_section": ("name: odd\nbackend: kinematic\ncoordinator: &g {c: 0.5}\ntracker: {<<: *g}\n",
                               {"error_at": "tracker.c", "exact": True}, None),
    "alias_of_a_section_where_it_does_not_fit": (BASE + "coordinator: &c {c: 0.5}\nformation: *c\n",
                                                 {"error_at": "formation.c", "exact": True}, None),
    "small_alias_bomb": (_bomb(4, 4), {"error_at": "a0", "exact": True}, None),   # expands to 64 items
    "alias_bomb": (_bomb(9, 9), {"error_at": "(yaml)"}, None),
    "nesting_50_deep": (BASE + "robots: " + "[" * 50 + "]" * 50 + "\n", {"error_at": "(yaml)"}, None),   # > 32 levels
    "nesting_20_deep": (BASE + "robots: " + "[" * 20 + "]" * 20 + "\n", {"error_at": "robots", "exact": True}, None),
    "nesting_2000_deep": (BASE + "robots: " + "[" * 2000 + "]" * 2000 + "\n", {"error_at": "(yaml)"}, None),
    "mapping_nesting_2000_deep": (BASE + "robots: " + "{a: " * 2000 + "1" + "}" * 2000 + "\n", {"error_at": "(yaml)"}, None),
    "python_object_tag": (BASE + "seed: !!python/object/apply:os.system ['echo pwned']\n", {"error_at": "(yaml)"}, None),
    "python_name_tag": (BASE + "seed: !!python/name:os.system\n", {"error_at": "(yaml)"}, None),
    "custom_tag": (BASE + "seed: !secret 3\n", {"error_at": "(yaml)"}, None),
    "binary_tag": (BASE + "description: !!binary aGVsbG8=\n", {"error_at": "description", "exact": True}, None),
    "set_tag": (BASE + "robots: !!set {count, start}\n", {}, None),
    "timestamp": (BASE + "duration: 2001-12-14\n", {"error_at": "duration", "exact": True}, None),
    "str_tag_on_number": (BASE + "duration: !!str 5\n", {"error_at": "duration", "exact": True}, None),
    "float_tag_on_text": (BASE + "duration: !!float '7'\n", {}, None),
    "huge_integer": (BASE + "seed: " + "9" * 400 + "\n", {}, None),
    "huge_float": (BASE + "duration: 1e400\n", {"error_at": "duration", "exact": True}, None),
    "huge_integer_for_a_float_field": (BASE + "duration: " + "9" * 400 + "\n", {"error_at": "duration", "exact": True}, None),
    "huge_integer_in_a_list": (BASE + "path: {type: line, points: [[0, 0], [" + "9" * 400 + ", 0]]}\n",
                               {"error_at": "path.points.1.0", "exact": True}, None),
    "huge_count": (BASE + "robots: {count: " + "9" * 30 + "}\n", {"error_at": "robots.count"}, None),
    "nan_spellings": (BASE + "coordinator: {c: .NaN}\n", {"error_at": "coordinator.c", "exact": True}, None),
    "sexagesimal_yaml11": (BASE + "duration: 1:30\n", {}, None),
    "octal_yaml11": (BASE + "seed: 0o17\n", {}, None),
    "unicode_keys_and_values": (BASE + "description: \"名前 🙂 \\u202e\"\nrobots: {cöunt: 3}\n",
                                {"error_at": "robots.cöunt", "exact": True}, None),
    "unicode_name": ("name: 名前\nbackend: kinematic\n", {"error_at": "name", "exact": True}, None),
    "byte_order_mark": ("\ufeff" + BASE, {}, None),
    "nul_character": (BASE.replace("odd", "o\x00dd"), {"error_at": "(yaml)"}, None),
    "invalid_utf8": (BASE.encode() + b"description: \xff\xfe\n", {"error_at": "(file)"}, None),
    "latin1_bytes": (b"name: caf\xe9\n", {"error_at": "(file)"}, None),
    "empty_file": ("", {}, None),
    "only_a_comment": ("# nothing here\n", {}, None),
    "only_whitespace": ("\n\n   \n", {}, None),
    "top_level_list": ("- name: odd\n", {"error_at": "(top level)", "exact": True}, None),
    "top_level_scalar": ("42\n", {"error_at": "(top level)", "exact": True}, None),
    "two_documents": (BASE + "---\n" + BASE, {"error_at": "(yaml)"}, None),
    "document_end_marker": (BASE + "...\n", {}, None),
    "tabs_for_indentation": (BASE + "robots:\n\tcount: 3\n", {"error_at": "(yaml)"}, None),
    "duplicate_keys": (BASE + "duration: 6.0\n", {}, None),
    "unhashable_key": (BASE + "? [a, b]\n: 1\n", {"error_at": "(yaml)"}, None),
    "null_key": (BASE + "~: 1\n", {"error_at": "None", "exact": True}, None),
    "boolean_key": (BASE + "robots: {true: 1}\n", {"error_at": "robots.True", "exact": True}, None),
    "integer_key": (BASE + "robots: {3: 1}\n", {"error_at": "robots.3", "exact": True}, None),
    "very_long_name": ("name: " + "n" * 100_000 + "\nbackend: kinematic\n", {"error_at": "name", "exact": True}, None),
    "very_long_list": (BASE + "recorder: {snapshots: [" + ", ".join(["1.0"] * 5_000) + "]}\n", {}, None),
    "unterminated_flow": (BASE + "robots: {count: 3\n", {"error_at": "(yaml)"}, None),
    "crlf_line_ends": (BASE.replace("\n", "\r\n"), {}, None),
    "yes_no_booleans": (BASE + "formation: {normalize_weights: yes}\n", {}, None),
    "bool_for_count": (BASE + "robots: {count: true}\n", {"error_at": "robots.count", "exact": True}, None),
    "negative_zero": (BASE + "duration: -0.0\n", {"error_at": "duration", "exact": True}, None),
    "obstacle_list_of_aliases": (BASE + "path: {type: line, points: [[0, 0], [4, 0]]}\n"
                                 "obstacles: [&o {at: [2, 2], radius: 0.2}, *o, *o]\n", {}, None),
}


# Random cases that hit a known class of issue 16 item 9 (the case ids follow from SEED and the
# embedded scenarios: a scenario edited upstream shifts them, and the strict xfails say so)
KNOWN: dict[str, str] = {
    # found in the planned scenarios the day they landed (not yet fixed): a far start or obstacle
    # makes the planner raise or plan for seconds
    "carry_doorway-07": "planning: payload.size.1 = -1 plans for > 2 CPU s",
    "carry_doorway-10": "planning: path.start.1 = 2**63: OMPL RuntimeError (extent fraction)",
    "push_corridor-00": "planning: path.start.0 = 1e6 plans for > 2 CPU s",
    "push_corridor-03": "planning: an obstacle at 1e308: OMPL RuntimeError (extent fraction)",
    "push_corridor-07": "planning: an obstacle 1e6 m wide plans for > 2 CPU s",
}


def generate_cases() -> list[dict]:
    """Every case, deterministically from SEED: name, bytes, expectation, known class."""
    cases = []
    for source in SCENARIOS:
        # one generator per scenario, so a scenario added upstream does not shift the others' cases
        rng = np.random.default_rng([SEED, zlib.crc32(source.stem.encode())])
        original = yaml.safe_load(source.read_text())
        for k in range(MUTATIONS_PER_SCENARIO):
            data, what, expect = mutate(original, rng)
            text = yaml.safe_dump(data, sort_keys=False, allow_unicode=True)
            name = f"{source.stem}-{k:02d}"
            cases.append(dict(id=name, what=what, text=text.encode(), expect=expect, known=KNOWN.get(name)))
    for name, (text, expect, known) in ODDITIES.items():
        cases.append(dict(id=name, what=name, text=text if isinstance(text, bytes) else text.encode(),
                          expect=expect, known=known))
    return cases


CASES = generate_cases()


# -- the worker: one subprocess, bounded memory, one timer per case ------------------------------


class CaseTimeout(Exception):
    pass


def _alarm(signum, frame):
    raise CaseTimeout()


def worker(directory: Path) -> None:
    """Load and prepare (what ``validate`` checks) every case_*.yaml in ``directory``; one JSON line per case."""
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_LIMIT_BYTES, MEMORY_LIMIT_BYTES))
    from testbed.build import prepare
    from testbed.scenario import ScenarioError, load_scenario

    signal.signal(signal.SIGPROF, _alarm)
    for path in sorted(directory.glob("case_*.yaml")):
        start = time.process_time()
        result = {"file": path.name}
        signal.setitimer(signal.ITIMER_PROF, CASE_SECONDS)
        try:
            scenario = load_scenario(path)
            try:
                prepare(scenario)   # the checks across fields and the plug-ins' own, as validate does
            except ScenarioError as exc:
                raise exc.with_source(str(path)) from None
        except ScenarioError as exc:
            result.update(status="error", message=str(exc), field=exc.field_path)
        except CaseTimeout:
            result.update(status="timeout", message=f"still running after {CASE_SECONDS} s of CPU time")
        except BaseException as exc:   # noqa: BLE001 — what the fuzzer is looking for
            result.update(status="crash", message=f"{type(exc).__name__}: {str(exc)[:300]}")
        else:
            result.update(status="ok")
        finally:
            signal.setitimer(signal.ITIMER_PROF, 0)
        result["seconds"] = time.process_time() - start
        print(json.dumps(result), flush=True)


@pytest.fixture(scope="module")
def outcomes(tmp_path_factory):
    directory = tmp_path_factory.mktemp("fuzz")
    for k, case in enumerate(CASES):
        (directory / f"case_{k:04d}.yaml").write_bytes(case["text"])
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    proc = subprocess.run([sys.executable, __file__, str(directory)], capture_output=True, text=True, env=env,
                          timeout=60 + 2 * CASE_SECONDS * len(CASES) ** 0.5)
    results = {}
    for line in proc.stdout.splitlines():
        row = json.loads(line)
        results[int(row["file"][5:9])] = row
    died = f"the worker died (exit {proc.returncode}) during this case: {proc.stderr.strip()[-300:]}"
    return [results.get(k, {"status": "crash", "message": died}) for k in range(len(CASES))], directory


def test_the_fuzz_corpus_covers_every_embedded_scenario_and_every_mutation_kind():
    assert len(SCENARIOS) >= 10
    kinds = {case["what"].split(" ")[0] for case in CASES if case["known"] is None and "-" in case["id"]}
    assert {"drop", "unknown"} <= kinds
    whats = " ".join(case["what"] for case in CASES)
    assert all(t in whats for t in ("= text", "= mapping", "= null", "= inf", "= -1"))
    assert len(CASES) == len(SCENARIOS) * MUTATIONS_PER_SCENARIO + len(ODDITIES)


def _known(reason: str):
    """The mark of a known case. Strict, except for those that plan too long: the planner stops on
    the wall clock (OMPL's termination condition, ``path.time_limit``), so the CPU it spends first
    depends on the machine's load — on a clean clone at load 15-20 (2026-12-22) push_corridor-00
    gave up within 2 CPU s and passed. Such a case fails on a quiet machine and may pass on a
    busy one; the failure it stands for is the same either way."""
    return pytest.mark.xfail(strict=not reason.endswith("plans for > 2 CPU s"), reason=reason)


def _params() -> list:
    return [pytest.param(k, id=case["id"], marks=[_known(case["known"])] if case["known"] else [])
            for k, case in enumerate(CASES)]


@pytest.mark.slow
@pytest.mark.parametrize("index", _params())
def test_a_mutated_scenario_validates_or_gives_one_error_line(outcomes, index):
    results, directory = outcomes
    case, result = CASES[index], results[index]
    where = f"{case['what']} (file {directory / result.get('file', '?')})"
    assert result["status"] in ("ok", "error"), f"{where}: {result['status']}: {result['message']}"
    assert result["seconds"] < CASE_SECONDS
    expect = case["expect"]
    if result["status"] == "error":
        message = result["message"]
        assert "\n" not in message and "\r" not in message, f"{where}: not one line: {message!r}"
        assert message.startswith(str(directory)) and f": {result['field']}: " in message, message
        assert "Traceback" not in message
    if "error_at" in expect:
        assert result["status"] == "error", f"{where}: validated, expected an error at {expect['error_at']}"
        field = result["field"]
        named = field == expect["error_at"] if expect.get("exact") else (
            field == expect["error_at"] or field.startswith(expect["error_at"] + "."))
        assert named, f"{where}: error names {field!r}, not {expect['error_at']!r}: {result['message']}"


CLI_CASES = ["mapping_nesting_2000_deep", "python_object_tag", "invalid_utf8", "huge_integer_in_a_list",
             "carry_triangle-00"]


@pytest.mark.parametrize("name", [pytest.param(n, marks=[pytest.mark.xfail(strict=True, reason=f"issue 16 item 9: {c['known']}")]
                                               if (c := next(c for c in CASES if c["id"] == n))["known"] else [])
                                  for n in CLI_CASES])
def test_validate_on_the_command_line_exits_0_or_2_with_one_line_in_bounded_memory(name, tmp_path):
    case = next(c for c in CASES if c["id"] == name)
    path = tmp_path / "case.yaml"
    path.write_bytes(case["text"])

    def limit():
        resource.setrlimit(resource.RLIMIT_AS, (MEMORY_LIMIT_BYTES, MEMORY_LIMIT_BYTES))
        resource.setrlimit(resource.RLIMIT_CPU, (30, 30))

    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    proc = subprocess.run([sys.executable, "-m", "testbed", "validate", str(path)], capture_output=True, text=True,
                          preexec_fn=limit, env=env, timeout=60)
    assert "Traceback" not in proc.stderr
    if proc.returncode == 0:
        assert proc.stdout.startswith(f"ok: {path}") and not proc.stderr
    else:
        assert proc.returncode == 2, proc.stderr
        lines = proc.stderr.splitlines()
        assert len(lines) == 1 and lines[0].startswith(f"error: {path}: "), proc.stderr


if __name__ == "__main__":
    worker(Path(sys.argv[1]))
