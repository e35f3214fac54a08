# field: obstacles.0.at
obstacles: [{radius: 0.3}]
