# field: path.points
path: {type: polyline, points: [[0, 0]]}
