# field: tracker.gama
tracker: {gama: 2.0}
