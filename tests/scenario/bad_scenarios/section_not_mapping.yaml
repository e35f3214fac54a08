# field: tracker
tracker: 3
