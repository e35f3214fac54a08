"""The Foxglove layout shipped with the package (``testbed/interop/foxglove_layout.json``), built with
the Foxglove SDK's own layout classes (``foxglove.layouts``, in the ``[test]`` extra).

    python -m tools.foxglove_layout          # rewrite the shipped file
    python -m tools.foxglove_layout --check  # exit 1 if the shipped file is not what this builds

Open a run.mcap in Foxglove, then Layouts → Import from file… → the shipped file (its path:
``python -c "from testbed.interop.layout import LAYOUT; print(LAYOUT)"``). A 3D view of
/formation/markers in the world frame (robots, payload, obstacles, walls, path, goal region) beside
plots of F, the shape error, the leader's arc length and the first three robots' ρ_i (the default
scenario's three; add /robot_I/rho.vector.x for more), and the safety filter's and the faults'
activity as state transitions.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from testbed.interop import topics

TARGET = Path(__file__).parents[1] / "testbed" / "interop" / "foxglove_layout.json"
ROBOTS_PLOTTED = 3


def layout():
    import foxglove.layouts as fl

    scene = fl.ThreeDeePanel(title="formation", config=fl.ThreeDeeConfig(
        fixed_frame=topics.FRAME,
        camera_state=fl.ThreeDeeCameraState(perspective=True, distance=14.0, phi=50.0, theta_offset=-30.0,
                                            target=(2.0, 0.0, 0.0)),
        topics={topics.MARKERS: fl.BaseRendererRosMarkerTopicSettings(visible=True)}))
    formation = fl.PlotPanel(title="formation", config=fl.PlotConfig(show_legend=True, paths=[
        fl.PlotSeries(value=f"{topics.FORMATION_VALUE}.data", label="F"),
        fl.PlotSeries(value=f"{topics.SHAPE_ERROR}.data", label="shape error (m)"),
    ]))
    tracking = fl.PlotPanel(title="tracking error ρ_i (m)", config=fl.PlotConfig(show_legend=True, paths=[
        fl.PlotSeries(value=f"{topics.rho(i)}.vector.x", label=f"ρ_{i}") for i in range(ROBOTS_PLOTTED)
    ]))
    leader = fl.PlotPanel(title="leader", config=fl.PlotConfig(show_legend=True, paths=[
        fl.PlotSeries(value=f"{topics.LEADER_S0}.data", label="s0 (m)"),
        fl.PlotSeries(value=f"{topics.SAFETY_CORRECTION}.data", label="safety correction"),
    ]))
    states = fl.StateTransitionsPanel(title="safety and faults", config=fl.StateTransitionsConfig(show_legend=True, paths=[
        fl.StateTransitionsSeries(value=f"{topics.SAFETY_ACTIVE}.data", label="safety filter active"),
        fl.StateTransitionsSeries(value=f"{topics.FAULTS_ACTIVE}.data[0]", label="fault 0 active"),
    ]))
    plots = fl.SplitContainer(direction="column", items=[
        fl.SplitItem(content=formation), fl.SplitItem(content=tracking), fl.SplitItem(content=leader),
        fl.SplitItem(proportion=0.6, content=states)])
    return fl.Layout(content=fl.SplitContainer(direction="row", items=[
        fl.SplitItem(proportion=3, content=scene), fl.SplitItem(proportion=2, content=plots)]))


def layout_text() -> str:
    """The layout as the shipped file's text (the SDK's JSON, indented)."""
    return json.dumps(json.loads(layout().to_json()), indent=2, ensure_ascii=False) + "\n"


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    text = layout_text()
    if argv == ["--check"]:
        same = TARGET.exists() and TARGET.read_text(encoding="utf-8") == text
        print(f"{TARGET}: {'up to date' if same else 'stale: python -m tools.foxglove_layout'}")
        return 0 if same else 1
    TARGET.write_text(text, encoding="utf-8")
    print(TARGET)
    return 0


if __name__ == "__main__":
    sys.exit(main())
