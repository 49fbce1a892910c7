"""Shared test set-up: headless plotting, no Ray token in the home folder."""

import os

os.environ.setdefault("MPLBACKEND", "Agg")
os.environ.setdefault("RAY_AUTH_MODE", "disabled")
