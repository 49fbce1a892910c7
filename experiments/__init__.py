"""experiments (being built)."""
