"""The sweep's readable comparison table: one row per grid combination (its seeds together), the
columns a person compares controllers by (``COLUMNS``), as Markdown (``table.md`` in the sweep
directory) and as aligned text (what ``formation-testbed sweep`` prints at its end).

``examples/compare_controllers.py`` prints the same columns, one row per run.
"""

from __future__ import annotations

import math

# (heading, results.csv key, format): what the table shows of each run
COLUMNS = [
    ("completed", "completed", None),
    ("time to goal (s)", "sim_time", "{:.1f}"),
    ("mean ρ (m)", "tracking_error_mean", "{:.4f}"),
    ("max ρ (m)", "tracking_error_max", "{:.3f}"),
    ("max settled shape error (m)", "shape_error_max_settled", "{:.3f}"),
    ("min clearance (m, rim to obstacle)", "min_obstacle_clearance", "{:.3f}"),
    ("min separation (m, centres)", "min_robot_separation", "{:.3f}"),
    ("payload error (m)", "payload.final_position_error", "{:.3f}"),
]


def _number(value) -> float | None:
    if value is None or value == "" or isinstance(value, bool):
        return None
    try:
        number = float(value)
    except (TypeError, ValueError):
        return None
    return number if math.isfinite(number) else None


def cell(row: dict, key: str, fmt: str | None) -> str:
    """One run's value of ``key`` as the table shows it ("—" where there is none)."""
    value = row.get(key)
    if key == "sim_time" and not _truthy(row.get("completed")):
        return "—"                       # no goal reached: no time to it
    if key == "completed":
        return "yes" if _truthy(value) else f"no ({row.get('end_reason')})"
    number = _number(value)
    if number is None:
        return "—"
    if key == "payload.final_position_error" and row.get("payload.in_goal") in (False, "False", "false"):
        return fmt.format(number) + " (outside the goal)"
    return fmt.format(number)


def _truthy(value) -> bool:
    return value is True or value in ("True", "true", "1", 1)


def _combined(rows: list[dict], key: str, fmt: str | None) -> str:
    """The seeds of one grid combination in one cell: the run's cell for one seed; for several,
    ``completed`` as a count and a number as its mean with the range."""
    if len(rows) == 1:
        return cell(rows[0], key, fmt)
    if key == "completed":
        return f"{sum(_truthy(r.get('completed')) for r in rows)}/{len(rows)}"
    use = [r for r in rows if key != "sim_time" or _truthy(r.get("completed"))]
    values = [v for v in (_number(r.get(key)) for r in use) if v is not None]
    if not values:
        return "—"
    mean = sum(values) / len(values)
    text = fmt.format(mean)
    if min(values) != max(values):
        text += f" ({fmt.format(min(values))}–{fmt.format(max(values))})"
    return text


def comparison(rows: list[dict], grid_keys: list[str]) -> tuple[list[str], list[list[str]]]:
    """(headings, cells): one line per grid combination in the sweep's order, seeds combined
    (means with their min–max range, ``completed`` as a count); a combination whose runs all
    failed says so."""
    groups: dict[tuple, list[dict]] = {}
    for row in rows:
        groups.setdefault(tuple(str(row.get(k)) for k in grid_keys), []).append(row)
    seeds = max((len(g) for g in groups.values()), default=0)
    head = [*grid_keys, *(["runs ok"] if seeds > 1 else []), *(h for h, _, _ in COLUMNS)]
    lines = []
    for key, group in groups.items():
        ok = [r for r in group if r.get("status") == "ok"]
        if not ok:
            error = next((r.get("error") for r in group if r.get("error")), "failed")
            cells = [str(error)] + [""] * (len(COLUMNS) - 1)
        else:
            cells = [_combined(ok, k, fmt) for _, k, fmt in COLUMNS]
        lines.append([*key, *([f"{len(ok)}/{len(group)}"] if seeds > 1 else []), *cells])
    return head, lines


def markdown(head: list[str], lines: list[list[str]]) -> str:
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    out += ["| " + " | ".join(line) + " |" for line in lines]
    return "\n".join(out) + "\n"


def text(head: list[str], lines: list[list[str]], width: int = 0) -> str:
    """Aligned columns for a terminal; a table wider than ``width`` (0: no limit) is printed
    transposed, one block per grid combination, so it never wraps into nonsense."""
    widths = [max(len(h), *(len(line[i]) for line in lines)) for i, h in enumerate(head)] if lines else \
        [len(h) for h in head]
    total = sum(widths) + 2 * (len(widths) - 1)
    if not width or total <= width:
        rows = [head, ["-" * w for w in widths], *lines]
        return "\n".join("  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip() for r in rows) + "\n"
    label = max(len(h) for h in head)
    blocks = ["\n".join(f"{h.ljust(label)}  {c}" for h, c in zip(head, line)) for line in lines]
    return "\n\n".join(blocks) + "\n"
