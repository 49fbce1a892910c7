"""The README's "bring your own robot" block runs as written and does what it says."""

from __future__ import annotations

import os
import re
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[2] / "README.md"
MARKER = "<!-- bring-your-own-robot:"


def example() -> str:
    text = README.read_text()
    after = text[text.index(MARKER) :]
    match = re.search(r"```python\n(.*?)```", after, re.S)
    assert match is not None, "the README block after the marker is a python block"
    return match.group(1)


def test_the_bring_your_own_robot_example_runs_as_written(tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MPLBACKEND", "Agg")
    code = example()
    assert len(code.strip().splitlines()) <= 20
    namespace: dict = {}
    exec(compile(code, "README.md", "exec"), namespace)  # noqa: S102 - the README's own code
    assert (tmp_path / "pendulum-det.png").stat().st_size > 1000
    trace = namespace["trace"]
    assert trace.y.shape == (1000, 2, 1) and trace.done is not None and trace.done[199].all()
    assert os.path.exists("pendulum-det.png")
