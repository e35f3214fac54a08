# field: path.goal
# the doorway of carry_doorway walled up: no path exists, the planner gives up at time_limit
name: walled_up
backend: kinematic
robots: {count: 3}
formation: {shape: line, spacing: 0.6, axis: along, frame: path}
path: {type: planned, start: [1.0, 0.6, 0], goal: [6.5, 3.4, 0], planner: rrtstar, time_limit: 0.5, margin: 0.05}
obstacles:
  - box: {center: [4.0, 2.0], size: [10.0, 0.2]}
  - box: {center: [4.0, -0.8], size: [9.8, 0.2]}
  - box: {center: [4.0, 4.8], size: [9.8, 0.2]}
