"""Learning environments over the testbed (placeholder while the package is built)."""
