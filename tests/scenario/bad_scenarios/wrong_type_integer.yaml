# field: robots.count
robots: {count: 2.5}
