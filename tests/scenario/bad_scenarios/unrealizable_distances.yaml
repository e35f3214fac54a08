# field: formation.distances
robots: {count: 3}
formation:
  shape: distances
  distances: [[0, 1, 1.0], [1, 2, 1.0], [0, 2, 3.0]]
  leader_distances: [0.6, 0.6, 0.6]
