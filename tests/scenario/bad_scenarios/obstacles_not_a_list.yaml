# field: obstacles
obstacles: {at: [1, 2]}
