"""Tests of symplane.dataset."""
