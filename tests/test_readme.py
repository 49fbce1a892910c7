"""The README's Python snippets run as they are written, each in a fresh interpreter, in the order a
reader meets them (the recording the last one reads is made by the README's own command first); each
snippet's wall time is printed (``pytest -s``) and quoted in the README beside the snippets."""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()
SNIPPETS = re.findall(r"```python\n(.*?)```", README, flags=re.S)


def _python(code: str, cwd: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "MPLBACKEND": "Agg", "PYTHONPATH": str(ROOT)}
    return subprocess.run([sys.executable, "-c", code], cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=600)  # fmt: skip


def test_the_readme_has_its_snippets() -> None:
    assert len(SNIPPETS) == 4 and "to_sb3" in SNIPPETS[1] and "read_scalars" in SNIPPETS[3]
    assert "build_loop(\"Pendulum-v1\"" in SNIPPETS[2]  # bring your own robot (issue 18)


@pytest.mark.rl
def test_every_readme_snippet_runs_as_written(tmp_path: Path) -> None:
    command = next(line for line in README.splitlines() if "--rerun-save runs/turni.rrd" in line)
    argv = shlex.split(command)
    assert argv[0] == ".venv/bin/turni"
    made = subprocess.run([sys.executable, "-m", "turni_lab", *argv[1:], "--no-progress"], cwd=tmp_path,
                          capture_output=True, text=True, timeout=600)  # fmt: skip
    assert made.returncode == 0, made.stderr
    for k, code in enumerate(SNIPPETS):
        # the PPO snippet must not leave torch at its default thread count (10-16x slower on 2 cores)
        check = (
            "\nimport sys\nassert 'torch' not in sys.modules or sys.modules['torch'].get_num_threads() == 1"
        )
        start = time.perf_counter()
        done = _python(code + check + "\n", tmp_path)
        print(f"README snippet {k + 1}: {time.perf_counter() - start:.1f} s")
        assert done.returncode == 0, f"snippet {k + 1}:\n{code}\n{done.stderr}"
