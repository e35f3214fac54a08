# field: durration
durration: 5
