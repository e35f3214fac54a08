"""The frozen benchmark (issue 27): suites of tasks × conditions (``suite``), their trials run on
the sweep's pools into a resumable directory (``run``), cells, merging and the leaderboard
(``results``), figures (``plots``). User-facing: ``formation-testbed benchmark``, docs/benchmark.md."""

from testbed.benchmark.results import BenchmarkError, merge, read_results
from testbed.benchmark.run import BenchmarkResult, run_benchmark
from testbed.benchmark.suite import Controller, Suite, controllers, load_suite, suite_library

__all__ = ["BenchmarkError", "BenchmarkResult", "Controller", "Suite", "controllers", "load_suite", "merge",
           "read_results", "run_benchmark", "suite_library"]
