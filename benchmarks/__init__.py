"""Benchmarks: slow measurements that write JSON into ``benchmarks/results/`` (never run in tests)."""
