"""Fuzz suite: every public callable against faulted arguments (see test_fuzz_api.py)."""
