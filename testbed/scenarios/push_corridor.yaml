name: push_corridor
description: two robots push a crate along an L-shaped corridor round its corner (planned)
backend: pybullet
duration: 60.0
robots: {count: 2}
formation: {shape: line, spacing: 0.45, axis: lateral, frame: path}
coordinator: {c0: 0.15, hold_error: 0.085}   # the waiting rule: above the robots' 0.075 m lag
# the corridor is 2 m wide: along +x to the corner, then up +y; the crate's path (the leader is
# the crate's centre) is planned for the crate and the two robots behind it as one body
path:
  type: planned
  start: [1.0, 0.0, 0]
  goal: [3.0, 2.6, 90]
  planner: bitstar
  time_limit: 20
  margin: 0.15
  corner_radius: 1.2
tracker: {obstacle_distance: 0.25}
obstacles:
  - box: {center: [1.6, -1.1], size: [5.4, 0.2]}    # the outer wall of the first leg
  - box: {center: [4.1, 1.95], size: [0.2, 6.3]}    # the outer wall of the second leg
  - box: {center: [0.35, 1.1], size: [3.3, 0.2]}    # the inner wall of the first leg, to the corner (2, 1)
  - box: {center: [1.9, 3.05], size: [0.2, 4.1]}    # the inner wall of the second leg
  - box: {center: [-1.1, 0.0], size: [0.2, 2.4]}    # the corridor's closed end behind the robots
payload: {mode: push, size: [0.4, 0.8, 0.3], mass: 3.0, friction: 0.5, goal_radius: 0.2}
recorder: {camera: top}
