"""The paper's scheme as plain numpy (Egerstedt & Hu, "Formation Constrained Multi-Agent Control").

Simulator-free on purpose: the coordination strategy is model independent, so the same
coordinator and tracker can drive simulated or real robots. Nothing here imports pybullet.

* ``formation``   — formation constraint functions F and ∇F (Definition II.1, §II, §IV)
* ``paths``       — reference paths p0(s) for the virtual leader (§II)
* ``coordinator`` — virtual leader and virtual vehicles, ṡ_i and ṡ0 (§II)
* ``tracking``    — Algorithm III.1 with the ε-smoothed heading and obstacle avoidance (§III, §IV.A)
"""

from controllers.angles import wrap_angle
from controllers.coordinator import Coordinator, Reference, descend
from controllers.formation import (
    FormationConstraint,
    FormationError,
    absolute_position,
    check_realizable,
    complete_graph,
    from_offsets,
    grid,
    line,
    nearest_neighbour_graph,
    paper_triangle,
    polygon_chain,
    regular_polygon,
    rigid_body,
)
from controllers.paths import PathError, ReferencePath, arc, circle, polyline, straight
from controllers.tracking import Tracker, TrackingCommand, clearance, obstacle_avoidance, saturate

__all__ = [
    "Coordinator", "Reference", "descend",
    "FormationConstraint", "FormationError", "absolute_position", "check_realizable",
    "complete_graph", "from_offsets", "grid", "line", "nearest_neighbour_graph",
    "paper_triangle", "polygon_chain", "regular_polygon", "rigid_body",
    "PathError", "ReferencePath", "arc", "circle", "polyline", "straight",
    "Tracker", "TrackingCommand", "clearance", "obstacle_avoidance", "saturate", "wrap_angle",
]
