# field: name
name: ../../escape
