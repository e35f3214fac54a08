"""Mutation testing (issue 18): ``python -m tools.mutation [PATTERN ...]`` from the repository root.

Runs mutmut 3 (``pip install -e .[mutation]``) as configured in pyproject.toml's [tool.mutmut]
— which modules are mutated and which fast tests judge them — with the ``mutation``
Hypothesis profile, then prints the score: killed / (mutants − equivalents), the equivalent
mutants being those listed in tools/mutation_equivalents.md with the reason each cannot be
killed. PATTERNs (fnmatch on mutant names, e.g. ``'controllers.tracking*'``) run a subset;
``--score [PATTERN ...]`` prints the score of the last run without running anything.
mutmut keeps its results in mutants/ and reruns only what changed; delete mutants/ for a
fresh run. Not part of the suite: it takes tens of minutes (see the README).
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
EQUIVALENTS = ROOT / "tools" / "mutation_equivalents.md"


def equivalents() -> set[str]:
    """Mutant names listed in mutation_equivalents.md (each on a line starting with "- `name`")."""
    return set(re.findall(r"^- `([\w.ǁ]+__mutmut_\d+)`", EQUIVALENTS.read_text(), re.MULTILINE))


def results() -> dict[str, str]:
    out = subprocess.run([sys.executable, "-m", "mutmut", "results", "--all", "true"], cwd=ROOT,
                         capture_output=True, text=True, check=True).stdout
    rows = (line.strip().rsplit(": ", 1) for line in out.splitlines() if ": " in line)
    return {name: status for name, status in rows}


def score(status: dict[str, str], patterns=()) -> str:
    import fnmatch

    if patterns:
        status = {k: v for k, v in status.items() if any(fnmatch.fnmatch(k, p) for p in patterns)}
    unrun = sum(v == "not checked" for v in status.values())
    status = {k: v for k, v in status.items() if v != "not checked"}
    known = equivalents()
    caught = ("killed", "timeout", "segfault")     # a mutant that loops, or crashes the tests, is caught too
    counted = {k: v for k, v in status.items() if k not in known or v in caught}
    tally = Counter(counted.values())
    killed = sum(tally[c] for c in caught)
    total = len(counted)
    lines = [f"{len(status)} mutants run ({unrun} not run), {len(status) - total} of them listed as equivalent; the rest: "
             + ", ".join(f"{n} {s}" for s, n in sorted(tally.items())),
             f"mutation score: {killed}/{total} = {killed / max(total, 1):.1%} of non-equivalent mutants"]
    by_module = {}
    for name, status_ in status.items():
        module = name.split(".x", 1)[0]
        row = by_module.setdefault(module, Counter())
        row["mutants"] += 1
        if name in known and status_ not in caught:
            row["equivalent"] += 1
        elif status_ in caught:
            row["killed"] += 1
    for module, row in sorted(by_module.items()):
        judged = row["mutants"] - row["equivalent"]
        lines.append(f"  {module}: {row['mutants']} mutants, {row['equivalent']} equivalent, "
                     f"{row['killed']}/{judged} killed = {row['killed'] / max(judged, 1):.1%}")
    survivors = sorted(k for k, v in counted.items() if v not in caught)
    if survivors:
        lines.append("not killed (mutmut show NAME): " + " ".join(survivors))
    return "\n".join(lines)


def unplain_test_ids() -> list[str]:
    """Test ids in mutmut's selection that pytest cannot find again by name in the same process.

    mutmut runs each mutant's tests by id in a process forked after collecting them once; there an
    id that pytest escaped (non-ASCII, a newline, a backslash) or one with a '/' in its parameters
    is "not found", pytest exits 4 and mutmut calls the mutant "suspicious" without judging it.
    """
    import tomllib

    selection = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["mutmut"]["pytest_add_cli_args_test_selection"]
    out = subprocess.run([sys.executable, "-m", "pytest", "--collect-only", "-q", "-p", "no:cacheprovider", *selection],
                         cwd=ROOT, capture_output=True, text=True).stdout
    ids = [line for line in out.splitlines() if "::" in line]
    return [i for i in ids if "\\" in i or not i.isascii() or "/" in i.split("::", 1)[1]]


def main(argv: list[str]) -> int:
    if argv[:1] == ["--score"]:          # the score of the last run, without running
        print(score(results(), argv[1:]))
        return 0
    bad = unplain_test_ids()
    if bad:
        print("error: give these parametrized tests plain ids (ids=[...]): mutmut cannot run them by name:\n  "
              + "\n  ".join(bad), file=sys.stderr)
        return 2
    env = dict(os.environ, HYPOTHESIS_PROFILE="mutation", OPENBLAS_NUM_THREADS="1")
    subprocess.run([sys.executable, "-m", "mutmut", "run", "--max-children", str(os.cpu_count() or 1), *argv],
                   cwd=ROOT, env=env)
    print(score(results(), argv))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
