# field: path.points
path: {type: line, points: [[0, 0], [1, 0], [2, 0]]}
