# field: formation.side
formation: {shape: polygon, side: 0.2}
