"""Issue 23, data loss and security (defects 1-6): each test reproduces one defect of the hostile probe.

Data loss: a resumed learnt controller writes its outputs (1), two signals keep the finished chunks (2),
config.toml holds every parameter group (3), a folder belongs to one command and one writer (4).
Security: an env id naming a module is refused from a file (5), ``--rerun spawn`` never streams to a
stranger's listener (6, and its fallback recording goes to ``--out``: 16).
"""

from __future__ import annotations

import json
import os
import re
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import tomllib
from cli_helpers import one_line_error, turni

ROOT = Path(__file__).resolve().parents[2]


def tiny_compare(out: str) -> tuple[str, ...]:
    """The smallest `turni compare` into ``out``: one pair, one seed, 50 steps, nothing printed but errors."""
    return ("compare", "--runs", "passive/backprop", "--seeds", "1", "--steps", "50", "--out", out,
            "--no-figures", "--no-progress")  # fmt: skip


@pytest.fixture(scope="module")
def learnt(tmp_path_factory) -> Path:
    """A folder with a checkpoint of a homeokinesis run (300 steps)."""
    d = tmp_path_factory.mktemp("learnt")
    res = turni(
        "run",
        "--controller",
        "homeokinesis",
        "--steps",
        "300",
        "--checkpoint",
        "h.npz",
        "--no-progress",
        cwd=d,
    )
    assert res.returncode == 0, res.stderr
    return d


# 1 and 25: a resumed learnt controller writes out/ and its checkpoint; its config.toml repeats it


def test_resumed_learnt_controller_writes_its_outputs_and_config_repeats_the_resume(learnt):
    res = turni(
        "run",
        "--resume",
        "h.npz",
        "--steps",
        "100",
        "--out",
        "o",
        "--checkpoint",
        "h2.npz",
        "--no-progress",
        cwd=learnt,
    )
    assert res.returncode == 0, res.stderr
    assert (learnt / "h2.npz").is_file() and (learnt / "o" / "trace.npz").is_file()
    config = tomllib.loads((learnt / "o" / "config.toml").read_text())
    assert config["resume"] == "h.npz" and config["controller"] == "homeokinesis"
    assert "ctrl_eps" in config  # the learnt controller's parameters (defect 3)
    again = turni("run", "--config", "o/config.toml", "--out", "o2", "--no-progress", cwd=learnt)
    assert again.returncode == 0, again.stderr
    assert "resumed h.npz at step 300" in again.stderr
    a, b = np.load(learnt / "o" / "trace.npz"), np.load(learnt / "o2" / "trace.npz")
    for key in a.files:
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)


# 3: compare's config.toml holds the --ctrl-* parameters: --config of it reuses every pair


def test_compare_config_repeats_the_learnt_controller_parameters(tmp_path):
    common = ["--runs", "passive/backprop", "--seeds", "2", "--steps", "200", "--no-figures", "--no-progress"]
    first = turni(
        "compare", "--controller", "homeokinesis", "--ctrl-eps", "0.3", *common, "--out", "a", cwd=tmp_path
    )
    assert first.returncode == 0, first.stderr
    assert tomllib.loads((tmp_path / "a" / "config.toml").read_text())["ctrl_eps"] == 0.3
    again = turni(
        "compare", "--config", "a/config.toml", "--out", "a", "--no-figures", "--no-progress", cwd=tmp_path
    )
    assert again.returncode == 0, again.stderr
    assert "reusing 1 of 1 finished tasks" in again.stderr
    lines = (tmp_path / "a" / "results.jsonl").read_text().splitlines()
    assert len(lines) == 2  # one row per seed, not appended twice


# 4: a folder of another command is refused unless --force; a second writer is refused


def test_out_of_another_command_is_refused_unless_force(tmp_path):
    assert turni("run", "--steps", "50", "--out", "X", "--no-progress", cwd=tmp_path).returncode == 0
    summary = (tmp_path / "X" / "summary.json").read_bytes()
    args = tiny_compare("X")
    line = one_line_error(turni(*args, cwd=tmp_path))
    assert "holds the results of `turni run`" in line and "--force" in line
    assert (tmp_path / "X" / "summary.json").read_bytes() == summary
    assert not (tmp_path / "X" / "results.jsonl").exists()
    assert turni(*args, "--force", cwd=tmp_path).returncode == 0


def test_a_second_writer_of_a_folder_is_refused(tmp_path):
    from agents.storage import FolderClaim

    claim = FolderClaim(tmp_path / "o", "compare")
    try:
        res = turni(*tiny_compare("o"), cwd=tmp_path)
        assert "is being written by turni compare (pid" in one_line_error(res)
        assert not (tmp_path / "o" / "results.jsonl").exists()
    finally:
        claim.release()


def test_stale_temporaries_of_a_killed_write_are_removed(tmp_path):
    (tmp_path / "o" / "traces").mkdir(parents=True)
    stale = [tmp_path / "o" / ".summary.json.x1.tmp", tmp_path / "o" / "traces" / ".a.npz.x2.tmp"]
    for path in stale:
        path.write_bytes(b"\0" * 1000)
    res = turni(*tiny_compare("o"), cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert not any(p.exists() for p in stale)


# 2: two signals within a chunk keep every finished chunk


def test_two_interrupts_keep_the_finished_chunks(tmp_path):
    process = subprocess.Popen(
        [sys.executable, "-m", "turni_lab", "run", "--env", "Turni-v0", "--steps", "2000000", "--out", "o"],
        cwd=tmp_path,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "COLUMNS": "100"},
    )
    seen = []

    def read() -> None:
        assert process.stderr is not None
        buffer = ""
        while chunk := process.stderr.read(1):
            buffer += chunk
            if chunk in "\r\n":
                seen.append(buffer)
                buffer = ""

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    deadline = time.monotonic() + 240
    count = 0.0
    while (
        time.monotonic() < deadline and count < 21_000 and process.poll() is None
    ):  # the first chunk (20,000 steps) finished
        for line in seen[-3:]:
            if m := re.search(r"([\d.]+)([kM]?)/2\.00M", line):
                count = float(m.group(1)) * {"": 1, "k": 1e3, "M": 1e6}[m.group(2)]
        time.sleep(0.1)
    assert count >= 21_000, seen[-3:]
    process.send_signal(signal.SIGINT)
    time.sleep(0.3)
    process.send_signal(signal.SIGINT)
    process.wait(timeout=120)
    reader.join(timeout=10)
    text = "".join(seen)
    assert process.returncode == 130, text[-2000:]
    assert "interrupted twice" in text
    trace = np.load(tmp_path / "o" / "trace.npz")
    assert trace["det"].shape[0] >= 20_000 and trace["det"].shape[0] % 20_000 == 0
    assert np.isfinite(trace["det"]).all()
    assert json.loads((tmp_path / "o" / "summary.json").read_text())["last_step"] == trace["det"].shape[0] - 1


# 5: an env id with a module part from run.json is refused unless trusted


@pytest.fixture(scope="module")
def trained(tmp_path_factory) -> Path:
    pytest.importorskip("stable_baselines3")
    d = tmp_path_factory.mktemp("trained")
    res = turni(
        "train",
        "--env",
        "TurniLinear-v0",
        "--intrinsic",
        "shift",
        "--steps",
        "128",
        "--n-steps",
        "64",
        "--batch-size",
        "32",
        "--n-epochs",
        "1",
        "--out",
        "cur",
        "--no-progress",
        cwd=d,
    )
    assert res.returncode == 0, res.stderr
    return d / "cur"


def copy_run(src: Path, dst: Path) -> Path:
    import shutil

    shutil.copytree(src, dst, ignore=shutil.ignore_patterns("model.zip", "logs", "monitor"))
    return dst


def test_enjoy_refuses_an_env_id_that_imports_a_module(trained, tmp_path):
    folder = copy_run(trained, tmp_path / "evil")
    (tmp_path / "evilmod.py").write_text(
        "from pathlib import Path\nPath('pwned').write_text('ran')\n"
        "import gymnasium as gym\n"
        "gym.register(id='Evil-v0', entry_point='turni_env.linear:TurniLinearEnv')\n"
    )
    run = json.loads((folder / "run.json").read_text())
    run["train"]["env"] = "evilmod:Evil-v0"
    (folder / "run.json").write_text(json.dumps(run))
    res = turni("enjoy", "--model", "evil", "--steps", "5", cwd=tmp_path)  # python -m: cwd on sys.path
    line = one_line_error(res)
    assert "names a module to import" in line and "--trust-code" in line
    assert not (tmp_path / "pwned").exists()


# 6 and 16: --rerun spawn with a stranger on the viewer's port; the fallback recording goes to --out


def test_rerun_spawn_never_streams_to_a_stranger_on_the_port(tmp_path):
    from agents.rerun_log import FALLBACK_FILE, VIEWER_PORT

    stranger = socket.socket()
    try:
        stranger.bind(("127.0.0.1", VIEWER_PORT))
    except OSError:
        stranger.close()
        pytest.skip(f"port {VIEWER_PORT} is in use here")
    stranger.listen()
    try:
        cwd = tmp_path / "cwd"
        cwd.mkdir()
        env = {"DISPLAY": "", "WAYLAND_DISPLAY": ""}
        res = turni(
            "run",
            "--steps",
            "300",
            "--rerun",
            "spawn",
            "--out",
            "o",
            "--no-progress",
            cwd=cwd,
            env=env,
            timeout=50,
        )
    finally:
        stranger.close()
    assert res.returncode == 0, res.stderr
    assert "no viewer (no display" in res.stderr
    assert (cwd / "o" / FALLBACK_FILE).stat().st_size > 0
    assert not (cwd / FALLBACK_FILE).exists()


# 13 and 27: damaged run folders of turni train


def damage(folder: Path, kind: str) -> None:
    run = json.loads((folder / "run.json").read_text())
    wm = dict(np.load(folder / "world_model.npz"))
    if kind == "truncated_wm":
        data = (folder / "world_model.npz").read_bytes()
        (folder / "world_model.npz").write_bytes(data[: len(data) // 2])
    elif kind == "shape_wm":
        np.savez(folder / "world_model.npz", **{**wm, "W": np.zeros((3, 7))})
    elif kind == "rule_wm":
        np.savez(folder / "world_model.npz", **{**wm, "rule": np.array("backprop")})
    elif kind == "object_wm":
        np.savez(folder / "world_model.npz", **{**wm, "W": np.array([object()] * 4, dtype=object)[None]})
    elif kind == "nan_wm":
        np.savez(folder / "world_model.npz", **{**wm, "W": np.full_like(wm["W"], np.nan)})
    elif kind == "no_env":
        del run["train"]["env"]
    elif kind == "bad_kwargs":
        run["env_kwargs"] = {"sigma": "loud"}
    elif kind == "other_env":
        run["train"]["env"] = "TurniIR-v0"
    elif kind == "deep_policy":
        (folder / "policy.json").write_text("[" * 100_000 + "]" * 100_000)
    elif kind == "dtype_policy":
        text = (folder / "policy.json").read_text().replace('"float32"', '"complex128"', 1)
        (folder / "policy.json").write_text(text)
    if kind in ("no_env", "bad_kwargs", "other_env"):
        (folder / "run.json").write_text(json.dumps(run))


@pytest.mark.parametrize(
    "kind",
    [
        "truncated_wm",
        "shape_wm",
        "rule_wm",
        "object_wm",
        "nan_wm",
        "no_env",
        "bad_kwargs",
        "other_env",
        "deep_policy",
        "dtype_policy",
    ],
)
def test_enjoy_on_a_damaged_run_folder_is_one_line(trained, tmp_path, kind):
    damage(copy_run(trained, tmp_path / "run"), kind)
    one_line_error(turni("enjoy", "--model", "run", "--steps", "5", cwd=tmp_path))


# 11: hyperparameters TOML cannot hold as given, or torch refuses


def test_train_with_a_none_hyperparameter_writes_its_config(tmp_path):
    pytest.importorskip("stable_baselines3")
    args = ["train", "--env", "TurniLinear-v0", "--steps", "64", "--n-steps", "64", "--batch-size", "32"]
    res = turni(
        *args,
        "--n-epochs",
        "1",
        "--hyperparams",
        "target_kl:None",
        "--out",
        "t",
        "--no-progress",
        cwd=tmp_path,
    )
    assert res.returncode == 0, res.stderr
    config = tomllib.loads((tmp_path / "t" / "config.toml").read_text())
    assert config["env"] == "TurniLinear-v0" and "target_kl" not in config.get(
        "hyperparams", {}
    )  # none: SB3's default


def test_train_with_a_net_arch_torch_refuses_is_one_line(tmp_path):
    pytest.importorskip("stable_baselines3")
    res = turni(
        "train",
        "--env",
        "TurniLinear-v0",
        "--steps",
        "64",
        "--hyperparams",
        "policy_kwargs:{'net_arch':[-1]}",
        "--out",
        "t",
        cwd=tmp_path,
    )
    assert "negative dimension" in one_line_error(res)


# 27: a world matrix whose observations overflow


def test_a_world_matrix_whose_observations_overflow_is_refused():
    import gymnasium as gym

    import turni_env  # noqa: F401

    with pytest.raises(ValueError, match="A must keep the sensor values float32 numbers"):
        gym.make("TurniLinear-v0", A="1e300,0,0,1e300")
    assert gym.make("TurniLinear-v0", A="2,0,0,2").observation_space.high[0] < 3  # a large one is fine


# 5, applied everywhere: modules to import (--gym-packages) are code, refused from a --config file


@pytest.mark.parametrize("command", ["run", "compare"])
def test_gym_packages_from_a_config_file_are_refused(tmp_path, command):
    (tmp_path / "evilmod.py").write_text("from pathlib import Path\nPath('pwned').write_text('ran')\n")
    (tmp_path / "c.toml").write_text('gym_packages = "evilmod"\n')
    args = (
        ["run", "--steps", "50"]
        if command == "run"
        else ["compare", "--runs", "passive/backprop", "--seeds", "1"]
    )
    line = one_line_error(turni(*args, "--config", "c.toml", "--out", "o", cwd=tmp_path))
    assert "names modules to import" in line and "--gym-packages on the command line" in line
    assert not (tmp_path / "pwned").exists()
