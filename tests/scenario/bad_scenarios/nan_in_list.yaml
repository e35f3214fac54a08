# field: path.points.1.0
path: {type: polyline, points: [[0, 0], [.nan, 1], [3, 3]]}
