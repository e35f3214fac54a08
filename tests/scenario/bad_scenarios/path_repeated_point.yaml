# field: path.points
path: {type: polyline, points: [[0, 0], [2, 0], [2, 0], [4, 2]]}
