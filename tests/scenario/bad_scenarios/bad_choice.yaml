# field: backend
backend: bullet
