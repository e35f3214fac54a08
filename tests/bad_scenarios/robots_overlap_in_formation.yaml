# field: formation
formation: {shape: polygon, side: 0.2}
