name: push_line
description: two robots side by side push a crate along a straight line into a goal region
backend: pybullet
duration: 60.0
robots: {count: 2}
formation: {shape: line, spacing: 0.45, axis: lateral, frame: path}
coordinator: {c0: 0.15, hold_error: 0.075}   # the waiting rule: above the robots' 0.062 m lag
path: {type: line, points: [[0, 0], [4, 0]]}
# replan_error (beyond the paper): a crate knocked more than 5 cm across its path gets a new
# path from where it is to the goal (testbed/planning/recovery.py)
payload: {mode: push, size: [0.4, 0.8, 0.3], mass: 3.0, friction: 0.5, goal_radius: 0.15, replan_error: 0.05}
recorder: {camera: follow}
