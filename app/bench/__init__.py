"""Benchmarks: each module prints its figures (medians, p95) for one speed target.

Run them as ``knotfield bench NAME`` or ``python -m app.bench.NAME``.
"""
