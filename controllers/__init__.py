"""The paper's scheme as plain numpy (Egerstedt & Hu, "Formation Constrained Multi-Agent Control").

Simulator-free on purpose: the coordination strategy is model independent, so the same
coordinator and tracker can drive simulated or real robots. Nothing here imports pybullet.

* ``formation``   — formation constraint functions F and ∇F (Definition II.1, §II, §IV)
* ``paths``       — reference paths p0(s) for the virtual leader (§II)
* ``coordinator`` — virtual leader and virtual vehicles, ṡ_i and ṡ0 (§II)
* ``tracking``    — Algorithm III.1 with the ε-smoothed heading and obstacle avoidance (§III, §IV.A)

Baselines to compare against (not the paper's; each module cites its source):

* ``kanayama``        — Kanayama et al. 1990 unicycle reference tracking
* ``proportional``    — feed-forward + proportional velocity through a look-ahead point
* ``leader_follower`` — Desai, Ostrowski & Kumar 2001 l–ψ leader–follower coordination
* ``avoidance``       — the paper's eq. (1) obstacle term, for trackers other than Algorithm III.1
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
