"""Tests of symplane.cli and its console script."""
