"""Benchmarks: `make bench` (python -m bench). Each module exposes run() -> list of result dicts."""
