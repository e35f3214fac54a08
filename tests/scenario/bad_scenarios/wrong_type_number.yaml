# field: duration
duration: fast
