"""mypy is clean on the whole tree (CI runs this, as tests/test_lint.py runs ruff).

Every package and the scripts are checked, with the settings of pyproject.toml's ``[tool.mypy]``; a new
error anywhere in them fails this test. Skipped when mypy (the dev extra) is not installed.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
CHECKED = ["agents", "turni_env", "worldmodels", "turni_lab", "scripts"]


def _mypy() -> list[str]:
    exe = Path(sys.executable).with_name("mypy")
    if exe.exists():
        return [str(exe)]
    found = shutil.which("mypy")
    if found is None:
        pytest.skip("mypy is not installed (the dev extra)")
    return [found]


def test_mypy_is_clean_on_the_whole_tree() -> None:
    res = subprocess.run([*_mypy(), *CHECKED], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stdout + res.stderr
