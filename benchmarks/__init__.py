"""Benchmark suites, runners, result stores and reports (``rpcl bench``).

Like the ``rpcl`` command line, this package is wiring: it may import every other part.
Measurement scripts run as modules, e.g. ``python -m benchmarks.eval_throughput``.
"""
