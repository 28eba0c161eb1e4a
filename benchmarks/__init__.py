"""Timed benchmarks, each writing its JSON into ``benchmarks/results/`` (never run in tests)."""
