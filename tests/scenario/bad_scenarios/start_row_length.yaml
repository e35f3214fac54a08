# field: robots.start.0
robots:
  count: 1
  start: [[0, 0]]
formation: {shape: line}
