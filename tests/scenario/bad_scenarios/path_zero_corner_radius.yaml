# field: path.corner_radius
path: {type: polyline, points: [[0, 0], [4, 0], [4, 4]], corner_radius: 0}
