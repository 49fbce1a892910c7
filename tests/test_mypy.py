"""mypy is clean on the packages and files listed here (CI runs this, as tests/test_lint.py runs ruff).

Grow the list as parts become clean; files not listed are checked only as far as the listed ones use them
(``--follow-imports=silent``: their own errors are not reported here). Not yet clean (measured when this
list was made, errors per file): turni_env/turni.py 10, turni_env/turni_ir.py 5 (Optional world/painter
attributes), agents/world.py 8, agents/loop.py 4, agents/types.py 3, agents/summary.py 3,
agents/learning.py 3,
agents/fast.py, checkpoint.py, controllers.py, rerun_log.py 2 each, agents/storage.py 1,
worldmodels/training.py 8, worldmodels/benchmark.py 6, turni_lab/cli/compare.py 12, cli.py 1,
turni_lab/experiments/chapter4_claims.py 6, chapter5.py 3, runner.py 3, bootstrap.py, robot.py, sweeps.py 1
each. (Clean but not listed, being edited by others: most of turni_lab/cli/.)
"""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
CLEAN = [
    "agents/rl",
    "agents/params.py",
    "agents/model.py",
    "agents/rl_benchmark.py",
    "agents/strategies.py",
    "agents/behaviour.py",
    "agents/compare.py",
    "turni_env/__init__.py",
    "turni_env/arenas.py",
    "turni_env/ir.py",
    "turni_env/linear.py",
    "turni_env/linear_vector.py",
    "turni_env/noise.py",
    "turni_env/render.py",
    "turni_env/benchmark.py",
    "worldmodels/__init__.py",
    "worldmodels/kernels.py",
    "worldmodels/network.py",
    "worldmodels/params.py",
    "worldmodels/rules.py",
    "worldmodels/selection.py",
    "worldmodels/shift.py",
    "worldmodels/tasks.py",
    "turni_lab/__init__.py",
    "turni_lab/__main__.py",
    "turni_lab/cli/train.py",
    "turni_lab/cli/enjoy.py",
    "turni_lab/experiments/chapters.py",
    "turni_lab/experiments/report.py",
    "turni_lab/experiments/rl_compare.py",
    "scripts",
]


def _mypy() -> list[str]:
    exe = Path(sys.executable).with_name("mypy")
    if exe.exists():
        return [str(exe)]
    found = shutil.which("mypy")
    if found is None:
        pytest.skip("mypy is not installed (the dev extra)")
    return [found]


def test_mypy_is_clean_on_the_listed_parts() -> None:
    res = subprocess.run(
        [*_mypy(), "--follow-imports=silent", *CLEAN], cwd=ROOT, capture_output=True, text=True, timeout=300
    )
    assert res.returncode == 0, res.stdout + res.stderr
