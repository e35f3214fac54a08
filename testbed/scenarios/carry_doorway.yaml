name: carry_doorway
description: three robots in a column carry a 1.5 m plate through a 1 m doorway, turning to pass it (planned)
backend: pybullet
duration: 60.0
robots: {count: 3}
formation: {shape: line, spacing: 0.6, axis: along, frame: path}
coordinator: {c0: 0.15, hold_error: 0.065}   # the waiting rule: above the robots' 0.054 m lag
# two rooms joined by a doorway x ∈ [3.5, 4.5] in the wall y ∈ [1.9, 2.1]; the plate is 1.5 m along
# the column, so side-on it does not fit the doorway: the path has to turn the formation through the
# door and back (the Dubins turning radius is corner_radius)
path:
  type: planned
  start: [2.2, 0.6, 0]
  goal: [5.8, 3.4, 0]
  planner: bitstar
  time_limit: 20
  margin: 0.12
  corner_radius: 0.8
tracker: {gamma: 3.0, obstacle_distance: 0.1}
obstacles:
  - box: {center: [1.05, 2.0], size: [4.9, 0.2]}    # the wall, left of the doorway
  - box: {center: [6.95, 2.0], size: [4.9, 0.2]}    # and right of it
  - box: {center: [4.0, -0.8], size: [9.8, 0.2]}    # the near room's far side
  - box: {center: [4.0, 4.8], size: [9.8, 0.2]}     # the far room's far side
  - box: {center: [-0.8, 2.0], size: [0.2, 5.4]}    # the rooms' ends
  - box: {center: [8.8, 2.0], size: [0.2, 5.4]}
payload: {mode: carry, size: [1.5, 0.4, 0.05], mass: 2.0, friction: 0.8, goal_radius: 0.2}
recorder: {camera: top}
