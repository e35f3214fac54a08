# field: path.sweep
path: {type: circle, center: [0, 0], radius: 2, sweep: 180}
