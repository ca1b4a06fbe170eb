"""Benchmarks: `python -m benchmarks.throughput` (the engine) and `python -m benchmarks.service_load` (the service)."""
