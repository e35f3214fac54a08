# field: faults.0.robot
faults: [{type: stall, robot: 3, at: 1.0, duration: 2.0}]
