"""One notation everywhere (issue 22): ``+gate`` wherever a strategy is named, boolean flags as switches,
``turni --version`` and ``__version__`` on every package."""

from __future__ import annotations

import importlib
import importlib.metadata
import os
import subprocess
import sys
from pathlib import Path

import pytest
import tomllib

ROOT = Path(__file__).resolve().parents[2]


def turni(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "MPLBACKEND": "Agg", "PYTHONPATH": str(ROOT)}
    return subprocess.run([sys.executable, "-m", "turni_lab", *args], capture_output=True, text=True,
                          cwd=cwd, timeout=300, env=env)  # fmt: skip


def test_version_everywhere(tmp_path: Path) -> None:
    version = importlib.metadata.version("turni-loop")
    for name in ("turni_env", "agents", "worldmodels", "turni_lab"):
        assert importlib.import_module(name).__version__ == version, name
    res = turni("--version", cwd=tmp_path)
    assert res.returncode == 0 and res.stdout.strip() == f"turni {version}"


def test_agents_exports_what_a_loop_is_built_from() -> None:
    import agents

    assert {"build_loop", "Trace", "StrategyParams", "RerunLog", "read_scalars"} <= set(dir(agents))
    assert agents.build_loop.__module__ == "agents.loop"
    with pytest.raises(AttributeError, match="module 'agents' has no attribute 'nope'"):
        agents.nope  # noqa: B018


def test_run_takes_the_gate_suffix_like_compare(tmp_path: Path) -> None:
    """``turni run --strategy faradapt+gate`` is faradapt with the gate (config.toml: gate = true)."""
    res = turni("run", "--strategy", "faradapt+gate", "--steps", "200", "--no-progress", "--out", "o",
                cwd=tmp_path)  # fmt: skip
    assert res.returncode == 0, res.stderr
    config = tomllib.loads((tmp_path / "o" / "config.toml").read_text())
    assert config["strategy"] == "faradapt" and config["gate"] is True
    plain = turni("run", "--strategy", "faradapt", "--steps", "200", "--no-progress", "--out", "p",
                  cwd=tmp_path)  # fmt: skip
    assert plain.returncode == 0, plain.stderr
    assert tomllib.loads((tmp_path / "p" / "config.toml").read_text())["gate"] is False


@pytest.mark.parametrize(
    "args,message",
    [
        (["run", "--strategy", "middle+gate+gate"],
         "strategy 'middle+gate+gate': the suffix '+gate' is given twice; write 'middle+gate'"),
        (["run", "--strategy", "midle+gate"], "unknown strategy 'midle'"),
        (["run", "--strategy", "middle+gate", "--no-gate"],
         "--strategy middle+gate and --no-gate contradict each other"),
        (["compare", "--runs", "middle+gate+gate/backmodel"], "names +gate more than once"),
        (["run", "--gate", "true"], "--gate is a switch: write --gate or --no-gate, got --gate true"),
    ],
)  # fmt: skip
def test_bad_strategy_names_and_switch_values_are_one_line_errors(
    args: list[str], message: str, tmp_path: Path
) -> None:
    res = turni(*args, "--steps", "10", "--no-progress", cwd=tmp_path)
    assert res.returncode == 2, res.stderr
    assert len(res.stderr.strip().splitlines()) == 1 and message in res.stderr, res.stderr
