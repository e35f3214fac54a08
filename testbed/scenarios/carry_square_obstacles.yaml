name: carry_square_obstacles
description: four robots in a square carry a plate past three obstacles beside the path
backend: pybullet
duration: 120.0
robots: {count: 4}
formation:
  shape: offsets
  offsets: [[0.5, 0.5], [0.5, -0.5], [-0.5, -0.5], [-0.5, 0.5]]
coordinator: {hold_error: 0.11}   # the waiting rule: above the 0.099 m the robots lag by beside the obstacles
path:
  type: polyline
  points: [[0, 0], [5, 0], [9, 3]]
  corner_radius: 2.0
tracker: {obstacle_distance: 0.6}
# 1.6–1.66 m beside the centre line: the plate (half-diagonal 0.99 m) passes them with room; on the
# diagonal leg the square's corner robot comes just within d_OA of the third one, so avoidance acts
obstacles:
  - {at: [2.5, 1.6], radius: 0.25}
  - {at: [4.0, -1.6], radius: 0.25}
  - {at: [8.0, 0.17], radius: 0.25}
payload: {mode: carry, size: [1.4, 1.4, 0.05], mass: 3.0, friction: 0.8}
recorder: {camera: top}
