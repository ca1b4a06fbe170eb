"""Benchmarks of the engine (issue 8): `python -m benchmarks.throughput`."""
