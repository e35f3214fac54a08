"""The generated parts of the documentation site: ``python -m tools.docs_pages`` rewrites them.

Two pages hold a block made from the code or the data rather than written by hand, between
``<!-- NAME:begin -->`` and ``<!-- NAME:end -->`` markers; the prose around a block is kept:

    docs/scenario-fields.md   fields       every scenario field, from ``testbed.scenario.field_reference``
    docs/performance.md       results      the benchmark table, from ``benchmarks/results.json``

``tests/test_docs.py`` fails when a block differs from what this module makes of today's code
and data, so a new field or a new benchmark run shows up as a stale page until it is regenerated.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
RESULTS = ROOT / "benchmarks" / "results.json"


def fields_block() -> str:
    from testbed.scenario import field_reference

    return field_reference()


def _cell(text) -> str:
    return str(text).replace("|", "/").replace("\n", " ").strip()


def _value(value: float) -> str:
    return f"{value:.3g}" if abs(value) < 1e4 else f"{value:,.0f}"


def results_block(results: dict | None = None) -> str:
    """The rows of ``benchmarks/results.json`` as a table, with the machine and date line above it."""
    report = results if results is not None else json.loads(RESULTS.read_text())
    m = report["machine"]
    lines = [f"Machine: {m['cpu']}, {m['cores']} cores, Python {m['python']}; the full run took "
             f"{report['seconds']:.0f} s{' (a quick run)' if report['quick'] else ''}.", "",
             "| section | figure | value | unit | target | note |", "|---|---|---|---|---|---|"]
    for r in report["rows"]:
        lines.append(f"| {r['section']} | {_cell(r['name'])} | {_value(r['value'])} | {_cell(r['unit'])} | "
                     f"{_cell(r['target'] or '')} | {_cell(r['note'])} |")
    return "\n".join(lines)


PAGES = {DOCS / "scenario-fields.md": {"fields": fields_block}, DOCS / "performance.md": {"results": results_block}}


def split(text: str, name: str) -> tuple[str, str, str]:
    """(before, block, after) of the block ``name`` in a page's text."""
    begin, end = f"<!-- {name}:begin -->\n", f"\n<!-- {name}:end -->"
    head, rest = text.split(begin, 1)
    block, tail = rest.split(end, 1)
    return head + begin, block, end + tail


def rendered(path: Path) -> str:
    """The page's text with each of its generated blocks made afresh."""
    text = path.read_text()
    for name, make in PAGES[path].items():
        head, _, tail = split(text, name)
        text = head + make() + tail
    return text


def main() -> int:
    for path in PAGES:
        text = rendered(path)
        if text != path.read_text():
            path.write_text(text)
            print(f"rewrote {path.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
