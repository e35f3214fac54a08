name: swap
description: robots at the ends of plus signs swap to the opposite ends, the pairs side by side closer than two radii; only the safety filter keeps them apart
backend: kinematic
duration: 60.0
rates: {physics_hz: 240, control_hz: 30}
robots: {count: 12, max_speed: 0.5}
formation: {shape: swap, spacing: 3.0}
coordinator: {c0: 0.05}
path: {type: line, points: [[0, 0], [0.5, 0]]}
tracker: {obstacle_distance: 0.0}
safety: {type: barrier}
recorder: {camera: top}
