"""Packaging conventions: version, py.typed, LICENSE, and the one-line error when another distribution's
top-level ``agents`` (openai-agents ships one) shadows turni's."""

from __future__ import annotations

import importlib.metadata
import os
import subprocess
import sys
from pathlib import Path

import pytest

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[1]
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())


def test_version_is_the_distributions_and_declared_once() -> None:
    import turni_lab

    assert (
        turni_lab.__version__ == importlib.metadata.version("turni-loop") == PYPROJECT["project"]["version"]
    )


@pytest.mark.parametrize("package", ["agents", "turni_env", "worldmodels", "turni_lab"])
def test_every_package_is_marked_typed(package: str) -> None:
    assert (ROOT / package / "py.typed").is_file()
    assert "py.typed" in PYPROJECT["tool"]["setuptools"]["package-data"]["*"]


def test_license_file_matches_the_metadata() -> None:
    assert PYPROJECT["project"]["license"] == {"text": "MIT"}
    assert (ROOT / "LICENSE").read_text().splitlines()[0] == "MIT License"
    assert PYPROJECT["project"]["authors"]


def test_a_shadowing_agents_package_is_one_clear_line(tmp_path: Path) -> None:
    """What openai-agents does on import without openai: turni says which 'agents' it found, exit 2."""
    fake = tmp_path / "site" / "agents"
    fake.mkdir(parents=True)
    (fake / "__init__.py").write_text("import openai  # noqa\n")
    env = {**os.environ, "PYTHONPATH": f"{fake.parent}{os.pathsep}{ROOT}"}
    res = subprocess.run(
        [sys.executable, "-m", "turni_lab", "run", "--help"], cwd=tmp_path, env=env, capture_output=True,
        text=True, timeout=60,
    )  # fmt: skip
    assert res.returncode == 2, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in res.stderr
    assert lines[0].startswith(f"turni: error: 'import agents' finds {fake}") and "shadows it" in lines[0]


def test_no_shadow_no_message() -> None:
    import turni_lab

    assert turni_lab.check_agents_package() is None
