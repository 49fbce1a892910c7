"""``turni train`` / ``turni enjoy`` as a user runs them: tiny-budget subprocess smoke tests and bad input."""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.rl

ROOT = Path(__file__).resolve().parents[2]
TURNI = [sys.executable, "-m", "turni_lab.cli.cli"]


def _run(args: list[str], cwd: Path = ROOT) -> subprocess.CompletedProcess:
    env = {**os.environ, "MPLBACKEND": "Agg", "PYTHONPATH": str(ROOT)}
    return subprocess.run(TURNI + args, cwd=cwd, env=env, capture_output=True, text=True, timeout=300)


@pytest.fixture(scope="module")
def trained(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("cli")
    config = out / "train.toml"
    config.write_text('steps = 512\nn-steps = 256\nintrinsic = "shift"\n[env_kwargs]\ntask = "forward"\n')
    res = _run([
        "train", "--env", "Turni-v0", "--config", str(config), "--seed", "3", "--intrinsic-coef", "0.5",
        "--strategy", "faradapt", "--beta", "0.1", "--hyperparams", "clip_range:0.1",
        "--rerun-save", str(out / "train.rrd"), "--out", str(out / "run"),
    ])  # fmt: skip
    assert res.returncode == 0, res.stderr
    return out / "run"


def test_train_writes_outputs_and_records_flags_over_toml(trained: Path) -> None:
    for name in ("model.zip", "run.json", "curve.json", "curve.png"):
        assert (trained / name).stat().st_size > 0, name
    run = json.loads((trained / "run.json").read_text())
    assert run["train"]["steps"] == 512 and run["train"]["n_steps"] == 256  # from the TOML file
    assert run["train"]["seed"] == 3 and run["train"]["intrinsic_coef"] == 0.5  # flags
    assert run["env_kwargs"] == {"task": "forward"} and run["hyperparams"] == {"clip_range": 0.1}
    assert run["train"]["strategy"] == "faradapt" and run["strategy_params"]["beta"] == 0.1


def test_train_records_env_0_for_rerun(trained: Path) -> None:
    """--rerun-save: every training step of env 0 with the world model's det and the strategy's activity."""
    from agents.rerun_log import read_scalars

    scalars = read_scalars(trained.parent / "train.rrd")
    steps, det = scalars["model/det"]
    assert list(steps) == list(range(512)) and np.all(np.isfinite(det))
    active = scalars["strategy/active"][1]
    assert set(np.unique(active)) <= {0.0, 1.0} and active.any()  # FARADAPT queried sometimes
    assert np.all(np.isfinite(scalars["shift/threshold"][1]))


def test_enjoy_runs_the_policy_and_saves_a_recording(trained: Path, tmp_path: Path) -> None:
    rrd = tmp_path / "enjoy.rrd"
    res = _run(["enjoy", "--model", str(trained / "model.zip"), "--steps", "60", "--rerun-save", str(rrd)])
    assert res.returncode == 0, res.stderr
    assert "mean det" in res.stdout
    assert rrd.stat().st_size > 0
    from agents.rerun_log import read_scalars

    scalars = read_scalars(rrd)
    steps, det = scalars["model/det"]
    assert list(steps) == list(range(60)) and np.all(np.isfinite(det))
    assert np.all(scalars["shift/norm"][1] >= 0)


@pytest.mark.parametrize(
    "args,message",
    [
        (["--algo", "ppp"], "algo must be one of ('ppo', 'sac', 'td3'), got 'ppp' (did you mean 'ppo'?)"),
        (["--env", "Turni-v1"], "--env:"),
        (["--env-kwargs", "task"], "--env-kwargs takes key:value pairs, got 'task'"),
        (["--intrinsic", "shfit"], "did you mean 'shift'"),
        (["--strategy", "midle"], "did you mean 'middle'"),
        (["--config", "/nonexistent.toml"], "does not exist"),
    ],
)
def test_bad_input_exits_2_with_a_message(args: list[str], message: str, tmp_path: Path) -> None:
    from turni_lab.cli import train

    parser = argparse.ArgumentParser()
    train.add_arguments(parser)
    ns = parser.parse_args(["--out", str(tmp_path / "never"), *args])
    import contextlib
    import io

    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        assert train.main(ns) == 2
    assert message in err.getvalue()
    assert not (tmp_path / "never").exists()  # nothing ran


def test_enjoy_spawn_without_a_display_saves_the_recording_and_says_so(
    trained: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture
) -> None:
    from turni_lab.cli import enjoy

    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.chdir(tmp_path)
    parser = argparse.ArgumentParser()
    enjoy.add_arguments(parser)
    args = parser.parse_args(["--model", str(trained / "model.zip"), "--steps", "30", "--rerun", "spawn"])
    assert enjoy.main(args) == 0
    out = capsys.readouterr()
    assert "no display" in out.err and "saving the recording to turni-run.rrd" in out.err
    assert "wrote turni-run.rrd" in out.out
    from agents.rerun_log import read_scalars

    steps, det = read_scalars(tmp_path / "turni-run.rrd")["model/det"]
    assert list(steps) == list(range(30)) and np.all(np.isfinite(det))


def test_enjoy_bad_model_path_exits_2(tmp_path: Path) -> None:
    res = _run(["enjoy", "--model", str(tmp_path / "missing.zip")])
    assert res.returncode == 2 and "does not exist" in res.stderr


@pytest.mark.slow
def test_example_script_runs(tmp_path: Path) -> None:
    env = {**os.environ, "MPLBACKEND": "Agg", "PYTHONPATH": str(ROOT)}
    res = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "example_sb3.py")], cwd=tmp_path, env=env,
        capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    assert "episode return" in res.stdout and (tmp_path / "ppo_turni.zip").exists()
