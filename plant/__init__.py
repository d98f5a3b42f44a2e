"""Continuous plant models (no simulator imports)."""
