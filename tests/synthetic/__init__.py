"""Tests of symplane.synthetic, one file per module."""
