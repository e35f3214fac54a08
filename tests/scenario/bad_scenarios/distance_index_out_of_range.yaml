# field: formation.distances.0.1
robots: {count: 3}
formation:
  shape: distances
  distances: [[0, 7, 1.0]]
  leader_distances: [0.6, 0.6, 0.6]
