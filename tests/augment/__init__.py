"""Tests of symplane.augment, one file per module."""
