# field: path.planner
formation: {frame: path}
path: {type: planned, start: [0, 0, 0], goal: [3, 0, 0], planner: rrtconnect}
