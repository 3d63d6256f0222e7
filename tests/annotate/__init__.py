"""Tests of symplane.annotate, one file per module."""
