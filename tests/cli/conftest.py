"""Make the CLI tests' shared helpers (cli_helpers.py) importable, as tests/worldmodels does."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
