name: paper_fig1
description: "Example IV.1 / Fig. 1: the unit triangle forms and follows a curved path under perfect tracking"
paper_figure: fig1
backend: ideal
duration: 40.0
robots:
  count: 3
  start: [[-0.6, 0.9, 0.0], [-0.9, -0.5, 0.0], [0.7, -0.4, 0.0]]
formation: {shape: polygon, side: 1.0, pair_weight: 0.5, leader_weight: 1.0}
coordinator: {c: 0.3, c0: 0.25}
path:
  type: polyline
  points: [[0, 0], [3, 0], [5, 2], [8, 2]]
  corner_radius: 1.5
recorder: {camera: top}
