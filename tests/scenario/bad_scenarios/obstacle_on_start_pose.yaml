# field: obstacles.0
obstacles: [{at: [0.58, 0.0], radius: 0.3}]
