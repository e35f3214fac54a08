# field: formation.frame
robots: {count: 2}
formation: {shape: line, spacing: 0.45}
payload: {mode: push, size: [0.4, 0.8, 0.3]}
