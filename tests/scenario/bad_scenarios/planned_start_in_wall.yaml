# field: path.start
backend: kinematic
robots: {count: 2}
formation: {shape: line, spacing: 0.6, frame: path}
path: {type: planned, start: [0.0, 0.0, 0], goal: [3.0, 0.0, 0], time_limit: 1}
obstacles:
  - box: {center: [0.0, 0.5], size: [1.0, 0.2]}
