"""turni_env (being built)."""
