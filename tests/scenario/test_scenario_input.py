"""Bad input: every broken scenario gives exit code 2, one stderr line naming the field, no traceback,
and no results directory. The corpus is tests/scenario/bad_scenarios/*.yaml; each file's first line names the field."""

import subprocess
import sys
from pathlib import Path

import pytest

from testbed.build import prepare
from testbed.errors import ScenarioError
from testbed.scenario import load_scenario

CORPUS = sorted((Path(__file__).parent / "bad_scenarios").glob("*.yaml"))


def test_the_corpus_is_large_enough():
    assert len(CORPUS) >= 25


@pytest.mark.slow
@pytest.mark.parametrize("path", CORPUS, ids=[p.stem for p in CORPUS])
def test_bad_scenario_is_refused_with_one_line_naming_the_field(path, tmp_path):
    field = path.read_text().splitlines()[0].removeprefix("# field: ").strip()
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-m", "testbed", "run", str(path), "--out", str(out)],
                          capture_output=True, text=True, cwd=tmp_path, timeout=120)
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2, proc.stderr
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith(f"error: {path}: {field}: "), lines[0]
    assert "Traceback" not in proc.stderr + proc.stdout
    assert not out.exists() and not (tmp_path / "results").exists()


@pytest.mark.parametrize("path", CORPUS, ids=[p.stem for p in CORPUS])
def test_loading_and_preparing_a_bad_scenario_raises_naming_the_field(path):
    """The same corpus in this process, through what ``validate`` calls (load, then prepare): the
    error names the field the file's first line gives, and no other exception escapes."""
    field = path.read_text().splitlines()[0].removeprefix("# field: ").strip()
    with pytest.raises(ScenarioError) as caught:
        prepare(load_scenario(path))
    assert caught.value.field_path == field, str(caught.value)


def test_validate_reports_each_bad_file_and_passes_good_ones(tmp_path):
    good = Path(__file__).parents[2] / "testbed" / "scenarios" / "paper_fig2.yaml"
    bad = CORPUS[:3]
    proc = subprocess.run([sys.executable, "-m", "testbed", "validate", str(good), *map(str, bad)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert len(proc.stderr.strip().splitlines()) == len(bad)
    assert f"ok: {good}" in proc.stdout


def test_a_bad_override_names_the_field_and_writes_nothing(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "testbed", "run", "paper_fig2", "--set", "tracker.k=-3",
                           "--out", str(tmp_path / "out")], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert proc.stderr.strip() == "error: paper_fig2: tracker.k: must be > 0, got -3"
    assert not (tmp_path / "out").exists()


def test_an_existing_results_directory_is_never_overwritten(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    keep = out / "metrics.json"
    keep.write_text("precious")
    proc = subprocess.run([sys.executable, "-m", "testbed", "run", "paper_fig2", "--no-video", "--out", str(out)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert proc.stderr.startswith("error: --out:") and len(proc.stderr.strip().splitlines()) == 1
    assert keep.read_text() == "precious" and sorted(p.name for p in out.iterdir()) == ["metrics.json"]
