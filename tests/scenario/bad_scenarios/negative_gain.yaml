# field: tracker.gamma
tracker: {gamma: -1.0}
