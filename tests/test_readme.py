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


def _children_cpu() -> float:
    """CPU seconds (user + system) of this process's finished children: a snippet's cost whatever the
    machine's load (its wall time on a shared machine is mostly waiting)."""
    import resource

    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def test_the_readme_has_its_snippets() -> None:
    assert len(SNIPPETS) >= 4 and any("to_sb3" in c for c in SNIPPETS) and "read_scalars" in SNIPPETS[-1]
    assert any('build_loop("Pendulum-v1"' in c for c in SNIPPETS)  # bring your own robot (issue 18)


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
        start, cpu = time.perf_counter(), _children_cpu()
        done = _python(code + check + "\n", tmp_path)
        wall, used = time.perf_counter() - start, _children_cpu() - cpu
        print(f"README snippet {k + 1}: {wall:.1f} s wall, {used:.1f} s CPU")
        assert done.returncode == 0, f"snippet {k + 1}:\n{code}\n{done.stderr}"
