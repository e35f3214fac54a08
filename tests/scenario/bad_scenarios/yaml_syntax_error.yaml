# field: (yaml)
name: [unclosed
duration: 3
