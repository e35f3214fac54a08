# field: formation.offsets
robots: {count: 3}
formation: {shape: offsets, offsets: [[0, 0.5], [0, -0.5]]}
