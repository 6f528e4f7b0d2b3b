"""Simulated Puma 560 (see issue 7)."""
