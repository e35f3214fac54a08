"""sha256 of every log array of short runs of every embedded scenario (issue 29: the moves leave
logs bitwise unchanged). ``python -m tools.log_hashes [OUT.json]`` prints/writes
``{case: {array: sha256}}``; compare two files with ``python -m tools.log_hashes --compare A B``,
or commits of this checkout with ``python -m tools.log_hashes --commits A B ...`` (each commit's
tree taken with ``git archive`` into a temporary directory and run there by this file's cases,
so every commit runs the same cases; each commit compared with the one before it).

Each embedded scenario runs on its own backend, shortened; the pybullet ones run once more on the
kinematic backend, and a few cases switch on the realism stages (faults, the EKF, delayed lossy
links, the plate correction) that are off in every embedded scenario.
"""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

SHORT = {"pybullet": 2.0, "kinematic": 8.0, "ideal": 8.0}

REALISM = {
    "faults": ["faults=[{type: stall, robot: 0, at: 1.0, duration: 2.0}, {type: wheel_noise, robot: 1, std: 0.1},"
               " {type: sensor_dropout, robot: 2, at: 0.5, duration: 1.0}]"],
    "ekf_links": ["sensing.estimator=ekf", "communication.delay=0.1", "communication.loss=0.2",
                  "communication.model=gilbert_elliott", "communication.burst=2"],
}


def cases():
    """(name, scenario source, overrides) of every case."""
    from testbed.scenario import load_scenario, scenario_library

    out = []
    for name in sorted(scenario_library()):
        backend = load_scenario(name).backend
        out.append((name, name, [f"duration={SHORT[backend]}", "recorder.video=false"]))
        if backend == "pybullet":
            out.append((f"{name}@kinematic", name,
                        ["backend=kinematic", f"duration={SHORT['kinematic']}", "recorder.video=false"]))
    for key, sets in REALISM.items():
        out.append((f"carry_triangle@kinematic+{key}", "carry_triangle",
                    ["backend=kinematic", "duration=8.0", "recorder.video=false", *sets]))
    out.append(("carry_triangle+faults", "carry_triangle", ["duration=2.0", "recorder.video=false",
               "faults=[{type: wheel_slip, robot: 0, at: 0.5}, {type: push, at: 1.0, duration: 0.5, force: [5, 0, 0]}]"]))
    return out


def hashes_of(log) -> dict:
    return {key: hashlib.sha256(np.ascontiguousarray(log[key]).tobytes()).hexdigest() + f":{log[key].dtype}{log[key].shape}"
            for key in sorted(log)}


def run_case(source, sets) -> dict:
    from testbed.runner import run
    from testbed.scenario import load_scenario, parse_overrides

    scenario = load_scenario(source, parse_overrides(sets))
    return hashes_of(run(scenario=scenario, plots=False, handle_signals=False).log)


def compare(a: dict, b: dict) -> list[str]:
    """The cases whose arrays differ (or that only one side has)."""
    bad = [k for k in sorted(set(a) | set(b)) if a.get(k) != b.get(k)]
    print(f"{len(a)} cases ({sum(map(len, a.values()))} arrays), {len(bad)} differ" + (": " + ", ".join(bad) if bad else ""))
    return bad


def hashes_at(commit: str) -> dict:
    """The hashes of every case run on ``commit``'s tree (this file's cases, the commit's code)."""
    root = Path(__file__).resolve().parents[1]
    with tempfile.TemporaryDirectory(prefix="log_hashes-") as tmp:
        tree = subprocess.run(["git", "-C", str(root), "archive", commit], check=True, capture_output=True).stdout
        subprocess.run(["tar", "-x", "-C", tmp], input=tree, check=True)
        (Path(tmp) / "tools").mkdir(exist_ok=True)
        (Path(tmp) / "tools" / "log_hashes.py").write_text(Path(__file__).read_text())
        out = Path(tmp) / "hashes.json"
        subprocess.run([sys.executable, "-m", "tools.log_hashes", str(out)], cwd=tmp, check=True,
                       env={**os.environ, "PYTHONPATH": tmp}, stdout=subprocess.DEVNULL)
        return json.loads(out.read_text())


def main(argv) -> int:
    if argv[:1] == ["--compare"]:
        a, b = (json.loads(open(p).read()) for p in argv[1:3])
        return 1 if compare(a, b) else 0
    if argv[:1] == ["--commits"]:
        runs = [(c, hashes_at(c)) for c in argv[1:]]
        bad = False
        for (c0, a), (c1, b) in zip(runs, runs[1:]):
            print(f"{c0} -> {c1}: ", end="")
            bad |= bool(compare(a, b))
        return 1 if bad else 0
    result = {}
    for name, source, sets in cases():
        result[name] = run_case(source, sets)
        print(name, hashlib.sha256(json.dumps(result[name]).encode()).hexdigest()[:16], flush=True)
    if argv:
        with open(argv[0], "w") as f:
            json.dump(result, f, indent=1, sort_keys=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
