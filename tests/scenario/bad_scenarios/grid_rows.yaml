# field: formation.rows
robots: {count: 5}
formation: {shape: grid, rows: 2}
