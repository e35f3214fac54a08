# field: coordinator.c0
coordinator: {c0: .nan}
