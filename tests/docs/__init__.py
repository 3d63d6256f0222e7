"""Tests of the documentation: its code runs."""
