"""The benchmark suite: ``python -m benchmarks [--quick]`` prints a table; a full run writes benchmarks/results.json.

Figures are ratios or rates measured side by side in one run, because the machines are shared
and noisy: loop overhead is the full control loop against bare ``stepSimulation`` of an
identical world replaying the same wheel speeds, the two interleaved chunk by chunk.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

from benchmarks import sections
from testbed.benchmark.provenance import machine

HERE = Path(__file__).parent


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks", description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repeats and shorter runs (a few minutes: about 160 CPU s; the ros2 section runs on the wall clock)")
    parser.add_argument("--only", nargs="+", choices=list(sections.SECTIONS), help="run only these sections")
    parser.add_argument("--out", type=Path, help="where to write the results (default: benchmarks/results.json for "
                        "a full run; a --quick run writes only to a path given here)")
    args = parser.parse_args(argv)

    rows = []
    started = time.monotonic()
    for name, section in sections.SECTIONS.items():
        if args.only and name not in args.only:
            continue
        t0 = time.monotonic()
        for row in section(quick=args.quick):
            row["section"] = name
            rows.append(row)
            print(sections.format_row(row), flush=True)
        print(f"  ({name}: {time.monotonic() - t0:.1f} s)", flush=True)
    report = {"machine": machine(), "quick": args.quick, "seconds": time.monotonic() - started, "rows": rows}
    # the tracked results.json holds full runs only: a quick (or partial) run writes where it is told
    out = args.out if args.out is not None else (None if args.quick or args.only else HERE / "results.json")
    if out is not None:
        tmp = out.with_name(out.name + ".tmp")
        tmp.write_text(json.dumps(report, indent=2) + "\n")
        os.replace(tmp, out)
    print(f"\n{len(rows)} figures in {report['seconds']:.0f} s on {report['machine']['cpu']} "
          f"({report['machine']['cores']} cores); " + (f"written to {out}" if out is not None else
                                                     "not written (a quick or partial run; --out PATH to keep it)"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
