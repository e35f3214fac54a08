# field: duration
duration: true
