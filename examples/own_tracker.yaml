# carry_triangle driven by a lab's own tracker (examples/my_lab/trackers.py); run it with
#   PYTHONPATH=examples formation-testbed run examples/own_tracker.yaml
name: own_tracker
description: carry_triangle with the tracker of examples/my_lab/trackers.py
backend: kinematic
duration: 90.0
robots: {count: 3}
formation: {shape: polygon, side: 1.0}
path:
  type: polyline
  points: [[0, 0], [4, 0], [4, 3], [8, 3]]
  corner_radius: 1.5
payload: {mode: carry, size: [1.4, 1.4, 0.05], mass: 2.0, friction: 0.8}
tracker: {type: "my_lab.trackers:make", gain: 1.5}
recorder: {camera: top, width: 320, height: 240}
