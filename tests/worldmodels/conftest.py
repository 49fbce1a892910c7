"""Make the plain-numpy reference implementation (wm_reference.py) importable by the worldmodels tests."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
