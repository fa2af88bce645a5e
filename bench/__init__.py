"""Benchmarks, kept as code; `make bench` runs them all (bench/run.py)."""
