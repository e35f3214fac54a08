# field: obstacles.0.box
obstacles: [{at: [2, 2], box: {center: [2, 2], size: [1, 1]}}]
