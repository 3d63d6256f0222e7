"""What the tests share: Hypothesis strategies, brute-force references, fixtures, models."""
