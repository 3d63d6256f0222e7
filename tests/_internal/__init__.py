"""Tests of the private kernels (symplane._internal)."""
