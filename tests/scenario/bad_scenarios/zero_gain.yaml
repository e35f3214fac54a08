# field: coordinator.c
coordinator: {c: 0}
