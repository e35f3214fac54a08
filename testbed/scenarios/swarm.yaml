name: swarm
description: 400 kinematic robots in a 20 × 20 grid (neighbour graph) follow a wide turn
backend: kinematic
duration: 160.0
rates: {physics_hz: 240, control_hz: 30}
robots: {count: 400, max_speed: 0.8}
formation: {shape: grid, spacing: 1.0, normalize_weights: true}
coordinator: {c0: 0.3, alpha0: 0.005}   # ρ_a sums 400 errors: α0 ~ 1/m keeps the leader moving
path:
  type: polyline
  points: [[0, 0], [15, 0], [25, 10]]
  corner_radius: 8.0
# Straight down over the formation, not over all the ground it covers (a top view's 52 × 37 m,
# 11 px/m at 640 × 480): the grid (19.3 m; it translates without turning) and 1.25 m above and
# below it at 45 px/m, where each 0.3 m robot covers ≥ 140 px (100 px needs ~38 px/m), with room
# for the status line above the grid and for the legend and its 5 m scale bar beside it.
recorder: {camera: overhead, view_height: 21.8, width: 1600, height: 992, workers: 2}
