# field: faults.0.type
backend: kinematic
faults: [{type: wheel_slip, robot: 0, at: 1.0}]
