"""worldmodels (being built)."""
