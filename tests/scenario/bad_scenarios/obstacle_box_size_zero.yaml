# field: obstacles.0.box.size
obstacles: [{box: {center: [2, 2], size: [1, 0]}}]
