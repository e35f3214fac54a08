"""The documentation site (issue 29): its generated pages are today's, and it builds strictly.

docs/scenario-fields.md holds the field reference made from the scenario schema and docs/performance.md
the table made from benchmarks/results.json (``python -m tools.docs_pages`` rewrites both); a page whose
generated block differs from what the code and the data give now is stale and fails here. The site
itself is built with ``mkdocs build --strict`` (a broken link, a missing page or an API entry that no
longer resolves fails it), into a temporary directory.
"""

import os
import subprocess
import sys

import numpy as np
import pytest

from testbed.scenario import field_reference
from tools import docs_pages

ROOT = docs_pages.ROOT


def _block(page, name):
    return docs_pages.split((docs_pages.DOCS / page).read_text(), name)[1]


def test_the_scenario_fields_page_is_the_field_reference_of_the_schema():
    assert _block("scenario-fields.md", "fields") == field_reference(), \
        "docs/scenario-fields.md is stale: python -m tools.docs_pages"


def test_the_performance_page_is_the_table_of_results_json():
    assert _block("performance.md", "results") == docs_pages.results_block(), \
        "docs/performance.md is stale: python -m tools.docs_pages"


def test_the_results_table_has_one_row_per_figure_with_its_value_unit_target_and_note():
    report = {"machine": {"cpu": "cpu x", "cores": 2, "python": "3.11"}, "quick": True, "seconds": 12.4,
              "rows": [{"section": "a", "name": "ratio | one", "value": 1.23456, "unit": "ratio", "target": "≤ 1.2",
                        "note": "n1"},
                       {"section": "b", "name": "rate", "value": 2970000.0, "unit": "steps/s", "target": None,
                        "note": ""}]}
    lines = docs_pages.results_block(report).split("\n")
    assert lines[0] == "Machine: cpu x, 2 cores, Python 3.11; the full run took 12 s (a quick run)."
    assert lines[4:] == ["| a | ratio / one | 1.23 | ratio | ≤ 1.2 | n1 |", "| b | rate | 2,970,000 | steps/s |  |  |"]


def test_the_generator_rewrites_only_the_block_between_its_markers(tmp_path, monkeypatch):
    page = tmp_path / "p.md"
    page.write_text("# Title\n\nprose\n<!-- fields:begin -->\nold\n<!-- fields:end -->\nmore prose\n")
    monkeypatch.setattr(docs_pages, "PAGES", {page: {"fields": lambda: "new\nrows"}})
    assert docs_pages.rendered(page) == "# Title\n\nprose\n<!-- fields:begin -->\nnew\nrows\n<!-- fields:end -->\nmore prose\n"


@pytest.mark.slow
def test_mkdocs_builds_the_site_strictly_with_every_page_of_docs(tmp_path):
    site = tmp_path / "site"
    env = dict(os.environ, NO_MKDOCS_2_WARNING="1")
    proc = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(site)], cwd=ROOT,
                          capture_output=True, text=True, env=env, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    home = (site / "index.html").read_text()
    for page in docs_pages.DOCS.rglob("*.md"):     # each page is built and in the nav (by name, or under "Topics")
        relative = page.relative_to(docs_pages.DOCS).with_suffix("")
        url = relative.parent.as_posix() + "/" if relative.name == "index" else relative.as_posix() + "/"
        assert (site / url / "index.html").exists(), f"{page} was not built"
        assert url == "./" or f'href="{url}"' in home, f"{page} is not in the nav"
    assert "FormationConstraint" in (site / "api" / "controllers" / "index.html").read_text()   # API from docstrings


# -- testbed.docs: the README's picture from real videos ---------------------------------------------


def test_the_pictures_are_the_frames_at_the_asked_fractions_of_the_video(tmp_path):
    """``frames_at`` picks frame round(f · (n − 1)) for each fraction f: the first, the middle and the
    last frame of a 9-frame clip whose frame i is filled with grey level 20 i."""
    from testbed.docs import frames_at
    from testbed.recording.video import VideoWriter

    path = tmp_path / "clip.mp4"
    with VideoWriter(path, fps=10, size=(64, 48)) as writer:
        for i in range(9):
            writer.write(np.full((48, 64, 3), 20 * i, dtype=np.uint8))
    picked = frames_at(path, (0.0, 0.5, 1.0))
    assert [index for index, _ in picked] == [0, 4, 8]
    for index, frame in picked:
        assert abs(float(frame.mean()) - 20 * index) < 3    # its own frame, not a neighbour's (20 apart)


def test_a_quantized_docs_frame_keeps_every_robot_colour(tmp_path):
    """docs/cameras' 256-colour PNGs: on a frame like a video's (the painted ground of a follow
    camera, with the status and legend boxes), small patches of the 16 robot colours and the
    overlay colours come back within 12 levels of each channel (median cut moved some by 40 and
    more)."""
    import cv2

    from testbed.docs import save_quantized
    from testbed.recording.camera import Camera
    from testbed.recording.ground import GroundPainter
    from testbed.recording.overlay import HEADING_BGR, ROBOT_BGR, OverlayStyle

    image = GroundPainter().paint(Camera.follow((1.3, 0.4, 0.1), distance_m=3.5, azimuth_deg=-60, elevation_deg=35,
                                                width_px=640, height_px=480))
    image[:40] //= 3
    style = OverlayStyle()
    colours = list(ROBOT_BGR) + [HEADING_BGR, style.path_color, style.leader_color, style.reference_color,
                                 style.edge_color, style.circle_color, style.goal_color]
    patches = []
    for k, colour in enumerate(colours):
        x, y = 40 + 36 * (k % 16), 120 + 60 * (k // 16)
        cv2.circle(image, (x, y), 7, colour, -1)   # a robot's size in a 12-robot frame
        patches.append(((slice(y - 3, y + 4), slice(x - 3, x + 4)), colour))
    save_quantized(image, tmp_path / "q.png")
    back = cv2.imread(str(tmp_path / "q.png"))
    for where, colour in patches:
        assert np.abs(back[where].astype(int) - colour).max() <= 12, colour

