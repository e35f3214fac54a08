"""The example scripts do what they say: they are what researchers copy."""

import importlib.util
import json
from pathlib import Path

import cv2
import pytest

EXAMPLES = Path(__file__).parents[2] / "examples"


def load(name):
    spec = importlib.util.spec_from_file_location(name, EXAMPLES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.slow
def test_gain_study_shows_tracking_error_falling_with_gamma(tmp_path):
    rows = load("gain_study").main(["--gammas", "1", "2", "4", "--duration", "15", "--out", str(tmp_path)])
    errors = [r["tracking_error_mean"] for r in rows]
    assert errors[0] > errors[1] > errors[2]
    assert cv2.imread(str(tmp_path / "gain_study.png")) is not None
    assert len((tmp_path / "gain_study.csv").read_text().splitlines()) == 4


def test_custom_formation_forms_the_v_and_keeps_it(tmp_path):
    F, shape_error = load("custom_formation").main(["--seconds", "40", "--out", str(tmp_path)])
    assert F[0] > 1.0 and F[-1] <= 1e-8
    assert shape_error < 0.02
    assert cv2.imread(str(tmp_path / "custom_formation.png")) is not None


@pytest.mark.slow
def test_own_tracker_from_its_own_module_runs_from_yaml_with_video_and_a_sweep_against_paper(tmp_path):
    result, table = load("own_tracker").main(["--duration", "10", "--set", "recorder.speed=4", "--out", str(tmp_path)])
    own = "my_lab.trackers:make"
    saved = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert saved["controllers"]["tracker"] == own
    capture = cv2.VideoCapture(str(tmp_path / "run" / "video.mp4"))
    assert capture.read()[0]
    rows = {row["tracker.type"]: row for row in table.rows}
    assert sorted(rows) == sorted(["paper", own]) and all(r["status"] == "ok" for r in rows.values())
    # the paper's v = γ ρ cos Δφ needs ρ = v/γ = 0.1 m to move at the leader's 0.2 m/s (it lags its
    # reference); the own tracker commands the reference velocity itself, so it has no such lag
    assert rows[own]["tracking_error_mean"] < 0.1 * rows["paper"]["tracking_error_mean"]


@pytest.mark.slow
def test_learn_gains_improves_the_return_of_the_paper_tracker_on_paper_fig2():
    """Cross-entropy search from the scenario's gains: the mean gains' return rises generation by generation."""
    curve = load("learn_gains").main(["--generations", "2", "--population", "6"])
    assert len(curve) == 2
    assert curve[-1] > curve[0]
