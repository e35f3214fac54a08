"""A stand-in for a lab's own package: code the testbed does not ship, found on sys.path."""
