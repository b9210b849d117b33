"""Maintenance tools and the benchmark harness (``python -m tools.bench``); not part of the installed package."""
