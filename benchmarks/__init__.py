"""Benchmarks that print ratios measured in one run (``python -m benchmarks.<name>`` from the root)."""
