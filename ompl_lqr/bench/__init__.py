"""Benchmarks behind docs/benchmarks.md: ``mpc`` (bench-mpc, the tracking controllers)."""
