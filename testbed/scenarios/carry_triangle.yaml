name: carry_triangle
description: three robots carry a plate along an S-shaped path (the default scenario)
backend: pybullet
duration: 120.0
robots: {count: 3}
formation: {shape: polygon, side: 1.0}
path:
  type: polyline
  points: [[0, 0], [3, 0], [3, 3], [6, 3], [6, 0], [8, 0]]
  corner_radius: 1.2
payload: {mode: carry, size: [1.4, 1.4, 0.05], mass: 2.0, friction: 0.8}
