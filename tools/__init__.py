"""Developer tools that are not part of the installed package: ``python -m tools.mutation``
(mutation testing) and ``python -m tools.log_hashes`` (the logs of every embedded scenario, hashed)."""
