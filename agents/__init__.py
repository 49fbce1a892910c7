"""agents (being built)."""
