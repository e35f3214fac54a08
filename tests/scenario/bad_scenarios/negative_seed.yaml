# field: seed
seed: -1
