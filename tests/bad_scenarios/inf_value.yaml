# field: duration
duration: .inf
