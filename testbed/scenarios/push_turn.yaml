name: push_turn
description: two robots push a crate round a 90° bend into a goal region
backend: pybullet
duration: 90.0
robots: {count: 2}
formation: {shape: line, spacing: 0.6, axis: lateral, frame: path}
coordinator: {c0: 0.12, hold_error: 0.07}   # the waiting rule: above the robots' 0.059 m lag
path:
  type: polyline
  points: [[0, 0], [3, 0], [3, 3]]
  corner_radius: 2.0
# replan_error (beyond the paper): a crate more than 5 cm across its path gets a new path from
# where it is to the goal (testbed/planning/recovery.py); the turn itself takes it ~0.2 m off
payload: {mode: push, size: [0.4, 1.0, 0.3], mass: 3.0, friction: 0.5, goal_radius: 0.2, replan_error: 0.05}
recorder: {camera: top}
