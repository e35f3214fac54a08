# field: obstacles.0.at
obstacles: [{at: [1, 2, 3], radius: 0.3}]
