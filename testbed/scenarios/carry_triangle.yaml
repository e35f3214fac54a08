name: carry_triangle
description: three robots carry a plate on their decks along an S-shaped path (the default)
backend: pybullet
duration: 90.0
robots: {count: 3}
formation: {shape: polygon, side: 1.0}
# the waiting rule (beyond the paper): the robots lag their references by 0.079 m at the leader's
# free rate; a robot stuck for more than that holds the leader and the virtual vehicles
coordinator: {hold_error: 0.085}
path:
  type: polyline
  points: [[0, 0], [4, 0], [4, 3], [8, 3]]
  corner_radius: 1.5
payload: {mode: carry, size: [1.4, 1.4, 0.05], mass: 2.0, friction: 0.8}
recorder: {camera: follow}
