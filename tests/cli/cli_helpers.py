"""Helpers of the CLI tests: run ``turni`` in a subprocess, read a refusal's one line."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path


def turni(
    *args: str, cwd: Path, env: dict | None = None, timeout: float = 300
) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "turni_lab", *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=timeout,
        env={**os.environ, **(env or {})},
    )


def one_line_error(res: subprocess.CompletedProcess, code: int = 2) -> str:
    """The stderr of a refused command: status ``code``, one line, no traceback."""
    assert res.returncode == code, (res.returncode, res.stdout, res.stderr)
    lines = [line for line in res.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "Traceback" not in res.stderr, res.stderr
    return lines[0]
