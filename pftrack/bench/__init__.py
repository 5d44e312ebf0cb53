"""Benchmarks: commands that print numbers and return them as a dict (``pftrack bench ...``)."""
