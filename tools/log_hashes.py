"""sha256 of every log array of short runs of every embedded scenario (issue 29: the moves leave
logs bitwise unchanged). ``python -m tools.log_hashes [OUT.json]`` prints/writes
``{case: {array: sha256}}``; compare two files with ``python -m tools.log_hashes --compare A B``.

Each embedded scenario runs on its own backend, shortened; the pybullet ones run once more on the
kinematic backend, and a few cases switch on the realism stages (faults, the EKF, delayed lossy
links, the plate correction) that are off in every embedded scenario.
"""

from __future__ import annotations

import hashlib
import json
import sys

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


def main(argv) -> int:
    if argv[:1] == ["--compare"]:
        a, b = (json.loads(open(p).read()) for p in argv[1:3])
        bad = [k for k in sorted(set(a) | set(b)) if a.get(k) != b.get(k)]
        print(f"{len(a)} cases, {len(bad)} differ" + (": " + ", ".join(bad) if bad else ""))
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
