"""Every bad input is a usage error before any work: exit status 2, one line on stderr naming the
value, no traceback, no output folder left behind (issue 12, items 4-8; issue 13, item 7)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]


def turni(
    *args: str, cwd: Path, env: dict | None = None, timeout: float = 300
) -> subprocess.CompletedProcess:
    import os

    return subprocess.run([sys.executable, "-m", "turni_lab", *args], capture_output=True, text=True,
                          cwd=cwd, timeout=timeout, env={**os.environ, **(env or {})})  # fmt: skip


@pytest.fixture(scope="module")
def files(tmp_path_factory) -> Path:
    """A folder with a good checkpoint, corrupt variants of it, a plain file and bad TOML configs."""
    d = tmp_path_factory.mktemp("bad")
    res = turni("run", "--steps", "300", "--checkpoint", "good.npz", "--no-progress", cwd=d)
    assert res.returncode == 0, res.stderr
    src = (d / "good.npz").read_bytes()
    (d / "truncated.npz").write_bytes(src[: len(src) // 2])
    flipped = bytearray(src)
    for i in range(64, len(flipped), 499):
        flipped[i] ^= 0xFF
    (d / "flipped.npz").write_bytes(bytes(flipped))
    (d / "json.npz").write_text(json.dumps({"format": "turni-loop-checkpoint/1"}))
    good = dict(np.load(d / "good.npz"))
    meta = json.loads(str(good["__meta__"]))

    def variant(name: str, **changes: np.ndarray) -> None:
        np.savez(d / name, **{**good, **changes})

    variant("obs_shape.npz", obs=np.zeros((1, 3)))
    variant("obs_nan.npz", obs=np.array([[np.nan, 0.0]]))
    weights = good["model/g0/W"].copy()
    weights[0, 0] = np.inf
    variant("w_inf.npz", **{"model/g0/W": weights})
    variant("eta_shape.npz", **{"world/eta": np.zeros((3, 2))})
    variant("world_shape.npz", **{"world/raw": good["world/raw"][:10]})
    meta["state"]["t"] = -4
    variant("t_negative.npz", __meta__=np.array(json.dumps(meta)))
    (d / "FILE").write_text("not a folder\n")
    (d / "runs_list.toml").write_text('runs = ["passive/backprop"]\n')
    (d / "out_int.toml").write_text("out = 5\n")
    (d / "eta_str.toml").write_text('eta = "fast"\n')
    (d / "typo.toml").write_text("etaa = 0.1\n")
    return d


# (arguments, a fragment the one-line message must contain)
CASES = [
    (["run", "--ste", "100"], "did you mean --steps?"),
    (["compare", "--seed", "3"], "unrecognized argument '--seed'"),
    (["run", "--rho", "inf"], "--rho: expected a finite number, got 'inf'"),
    (["run", "--rho0", "inf"], "--rho0: expected a finite number, got 'inf'"),
    (["run", "--eta", "nan"], "--eta: expected a finite number, got 'nan'"),
    (["run", "--seed", "-1"], "seed must be an integer >= 0, got -1"),
    (["run", "--steps", "200000", "--out", "FILE"], "--out: expected a folder, got the existing file 'FILE'"),
    (["run", "--steps", "200000", "--checkpoint", "FILE/c.npz"], "is a file, not a folder"),
    (["run", "--rerun-save", "FILE/x.rrd"], "--rerun-save"),
    (["bench", "--json", "FILE/b.json"], "--json"),
    (["compare", "--out", "FILE"], "--out: expected a folder"),
    (["sweep", "parity", "--out", "FILE"], "--out: expected a folder"),
    (["figures", "--chapter", "4", "--out", "FILE"], "--out: expected a folder"),
    (["run", "--resume", "truncated.npz"], "'truncated.npz' is not a readable loop checkpoint"),
    (["run", "--resume", "flipped.npz"], "'flipped.npz' is not a readable loop checkpoint"),
    (["run", "--resume", "json.npz"], "'json.npz' is not a readable loop checkpoint"),
    (["run", "--resume", "obs_shape.npz"], "obs: expected shape (1, 2), got (1, 3)"),
    (["run", "--resume", "obs_nan.npz"], "obs: 1 non-finite values"),
    (["run", "--resume", "w_inf.npz"], "model/g0/W: 1 non-finite values"),
    (["run", "--resume", "eta_shape.npz"], "world/eta: expected shape (1, 2), got (3, 2)"),
    (["run", "--resume", "world_shape.npz"], "world/raw: expected shape"),
    (["run", "--resume", "t_negative.npz"], "t: expected an integer >= 0, got -4"),
    (["run", "--resume", "missing.npz"], "no such checkpoint file"),
    (["run", "--resume", "good.npz", "--eta", "0.5"], "--eta 0.5 (checkpoint: 0.1)"),
    (["run", "--resume", "good.npz", "--env", "Turni-v0"], "--env Turni-v0 (checkpoint: TurniLinear-v0)"),
    (["run", "--resume", "good.npz", "--strategy", "passive"], "--strategy passive (checkpoint: farlimit)"),
    (["run", "--env", "Turni-v0", "--hidden", "4", "--steps", "200000", "--checkpoint", "c.npz"],
     "--checkpoint: checkpoints of Turni-v0 runs are not supported (pymunk space state)"),
    (["run", "--env", "Pendulum-v1", "--checkpoint", "c.npz"],
     "--checkpoint: checkpoints of Pendulum-v1 runs are not supported (the env's own state); TurniLinear-v0"),
    (["run", "--rerun-connect", "notaurl"], "--rerun-connect: expected a URL like rerun+http://"),
    (["run", "--rerun-packed"], "--rerun-packed: the layout of a recording, expected with --rerun-save"),
    (["run", "--rerun-connect", "rerun+http://127.0.0.1:9/proxy"], "--rerun-connect: no viewer answers at"),
    (["run", "--config", "."], "--config: expected a TOML file, got the folder '.'"),
    (["run", "--config", "eta_str.toml"], "config key 'eta': expected a finite number, got 'fast'"),
    (["run", "--config", "typo.toml"], "unknown key 'etaa' (did you mean 'eta'?)"),
    (["compare", "--config", "runs_list.toml"], "runs must be a string"),
    (["compare", "--config", "out_int.toml"], "--out: expected a path, got 5"),
    (["compare", "--env", "Pendulum-v1", "--controller", "sine", "--amplitude", "1,0.5", "--out", "o"],
     "env Pendulum-v1 has 1 motor: --amplitude must be 1 values (one per motor) or one value for all, "
     "got '1,0.5'"),
    (["compare", "--env", "TurniIR-v0", "--controller", "sine", "--period", "10,20,30", "--out", "o"],
     "env TurniIR-v0 has 2 motors: --period must be 2 values (one per motor)"),
    (["run", "--env", "Pendulum-v1", "--controller", "sine", "--amplitude", "1,0.5"],
     "env Pendulum-v1 has 1 motor: --amplitude must be 1 values (one per motor) or one value for all"),
    (["run", "--controller", "sine", "--amplitude", "1,0.5", "--period", "10,20,30"],
     "amplitude, period and phase must have the same number of motors, got '1,0.5', '10,20,30', '0,0'"),
    (["run", "--controller", "sinus"], "unknown controller 'sinus', expected one of turni, straight, sine, "
     "braitenberg; did you mean 'sine'? (or a learnt controller: prediction, homeokinesis)"),
    (["sweep", "parity", "--config", "typo.toml", "--out", "o"], "unknown key 'etaa' (did you mean 'eta'?)"),
    (["figures", "--chapter", "4", "--finished-only", "--out", "empty"], "--finished-only: no finished"),
    (["figures", "--chapter", "5", "--finished-only", "--out", "a/b"], "--finished-only: no finished"),
    (["figures", "--out", "o"], "--chapter is required"),
]  # fmt: skip


@pytest.mark.parametrize(("argv", "fragment"), CASES, ids=[" ".join(c[0])[:60] for c in CASES])
def test_bad_input_is_one_line_exit_2_and_leaves_no_folder(files, argv, fragment):
    before = {p.name for p in files.iterdir()}
    res = turni(*argv, cwd=files)
    assert res.returncode == 2, (res.returncode, res.stdout, res.stderr)
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1, res.stderr
    assert "Traceback" not in res.stderr
    assert fragment in lines[0], lines[0]
    assert res.stdout == ""  # nothing ran, nothing printed
    assert {p.name for p in files.iterdir()} == before  # no folder or file left behind


def test_no_prefix_matching_and_aliases(tmp_path):
    """``--ste`` is not taken for ``--steps``; rl-zoo3's ``-n``/``-f``/``--progress`` are."""
    res = turni("run", "-n", "120", "-f", "o", "--progress", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert json.loads((tmp_path / "o" / "summary.json").read_text())["last_step"] == 119
    assert turni("run", "--n-timesteps", "50", "--folder", "p", "--no-progress", cwd=tmp_path).returncode == 0
    assert (tmp_path / "p" / "trace.npz").exists()


def test_rerun_spawn_with_an_unreachable_display_saves_quickly(tmp_path):
    """DISPLAY set to an X server that does not answer: no 17 s wait, the recording is saved."""
    import time

    start = time.perf_counter()
    res = turni("run", "--steps", "200", "--rerun", "spawn", "--no-progress", cwd=tmp_path,
                env={"DISPLAY": ":93", "WAYLAND_DISPLAY": ""})  # fmt: skip
    assert res.returncode == 0, res.stderr
    assert "does not answer" in res.stderr and "turni-run.rrd" in res.stderr
    assert time.perf_counter() - start < 15  # the old path alone waited ~17 s
    from agents.rerun_log import read_scalars

    steps, det = read_scalars(tmp_path / "turni-run.rrd")["model/det"]
    assert len(steps) == 200 and np.isfinite(det).all()
