# field: robots.start
robots:
  count: 2
  start: [[0, 0, 0], [0.1, 0, 0]]
formation: {shape: line}
