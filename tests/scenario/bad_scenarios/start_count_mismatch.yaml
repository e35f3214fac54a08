# field: robots.start
robots:
  count: 3
  start: [[0, 0, 0], [1, 0, 0]]
