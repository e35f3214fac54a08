"""Planning the formation's path p0(s) through obstacles (issue 15): footprint, Dubins curves, OMPL.

* ``footprint`` — the robots' discs and the payload's box as one rigid body; the numpy verifier
  ``clearance`` and the planner's shapely checker
* ``dubins``    — OMPL's Dubins connections as ``ReferencePath`` segments
* ``planner``   — ``plan_path``: OMPL search, simplification, rounding, verification → ``Plan``
"""

from testbed.planning.footprint import Footprint, clearance
from testbed.planning.planner import DUBINS_PLANNERS, PLANNERS, Plan, formation_poses, plan_path

__all__ = ["DUBINS_PLANNERS", "Footprint", "PLANNERS", "Plan", "clearance", "formation_poses", "plan_path"]
