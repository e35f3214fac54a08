"""Placeholder: the formation builders and geometry unit tests land here (issue 18)."""
