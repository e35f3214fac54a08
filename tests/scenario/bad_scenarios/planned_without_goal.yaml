# field: path.goal
path: {type: planned, start: [0, 0, 0]}
