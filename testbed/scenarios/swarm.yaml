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
recorder: {camera: top, workers: 2}
