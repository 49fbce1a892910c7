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
import tomllib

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
    for name in ("policy.pt", "policy.json", "model.zip", "run.json", "curve.json", "curve.png"):
        assert (trained / name).stat().st_size > 0, name
    run = json.loads((trained / "run.json").read_text())
    assert run["train"]["steps"] == 512 and run["train"]["n_steps"] == 256  # from the TOML file
    assert run["train"]["seed"] == 3 and run["train"]["intrinsic_coef"] == 0.5  # flags
    assert run["env_kwargs"] == {"task": "forward"} and run["hyperparams"] == {"clip_range": 0.1}
    assert run["train"]["strategy"] == "faradapt" and run["strategy_params"]["beta"] == 0.1


def test_train_config_toml_repeats_the_run_bit_for_bit(trained: Path, tmp_path: Path) -> None:
    """OUT/config.toml holds every parameter (flags over TOML, the env_kwargs and hyperparams tables);
    `turni train --config OUT/config.toml` trains the same policy."""
    import torch

    text = (trained / "config.toml").read_text()
    assert "intrinsic_coef = 0.5" in text and 'strategy = "faradapt"' in text and "beta = 0.1" in text
    tables = tomllib.loads(text)  # written by tomli-w: the tables as [env_kwargs], [hyperparams]
    assert tables["env_kwargs"] == {"task": "forward"} and tables["hyperparams"] == {"clip_range": 0.1}
    res = _run(["train", "--config", str(trained / "config.toml"), "--out", str(tmp_path / "again")])
    assert res.returncode == 0, res.stderr
    first = torch.load(trained / "policy.pt", weights_only=True)
    again = torch.load(tmp_path / "again" / "policy.pt", weights_only=True)
    assert first.keys() == again.keys() and all(torch.equal(first[k], again[k]) for k in first)


def test_train_records_env_0_for_rerun(trained: Path) -> None:
    """--rerun-save: every training step of env 0 with the world model's det and the strategy's activity."""
    from agents.rerun_log import read_scalars

    scalars = read_scalars(trained.parent / "train.rrd")
    steps, det = scalars["model/det"]
    assert list(steps) == list(range(512)) and np.all(np.isfinite(det))
    active = scalars["strategy/active"][1]
    assert set(np.unique(active)) <= {0.0, 1.0} and active.any()  # FARADAPT queried sometimes
    assert np.all(np.isfinite(scalars["strategy/threshold"][1]))


def test_enjoy_runs_the_policy_and_saves_a_recording(trained: Path, tmp_path: Path) -> None:
    rrd = tmp_path / "enjoy.rrd"
    res = _run(["enjoy", "--model", str(trained), "--steps", "60", "--rerun-save", str(rrd)])
    assert res.returncode == 0, res.stderr
    assert "mean det" in res.stdout
    assert rrd.stat().st_size > 0
    from agents.rerun_log import read_scalars

    scalars = read_scalars(rrd)
    steps, det = scalars["model/det"]
    assert list(steps) == list(range(60)) and np.all(np.isfinite(det))
    assert np.all(scalars["model/shift"][1] >= 0)


BAD_TRAIN = [
    (["--algo", "ppp"], "algo must be one of ('ppo', 'a2c', 'sac', 'td3'), got 'ppp' (did you mean 'ppo'?)"),
    (["--env", "Turni-v1"], "--env:"),
    (["--env", "CartPole-v1"], "turni train needs a 1-D Box action space, got Discrete(2)"),
    (["--env-kwargs", "task"], "--env-kwargs takes key:value pairs, got 'task'"),
    (["--env-kwargs", "foo:1"], "--env-kwargs {'foo': 1} for Turni-v0:"),
    (["--env-kwargs", "noise:'loud'"], "noise must be one of"),
    (["--hyperparams", "nonsense:1"], "--hyperparams: PPO has no parameter 'nonsense'"),
    (["--hyperparams", "clip_rang:0.1"], "(did you mean 'clip_range'?)"),
    (["--hyperparams", "seed:3"], "'seed' is set by turni train"),
    (["--hyperparams", "batch_size:1"], "`batch_size` must be greater than 1"),
    (["--hyperparams", "gamma:'0.9'"], "--hyperparams: gamma must be a number, got '0.9'"),
    (["--hyperparams", "policy_kwargs:{'net_arch':'x'}"], "PPO refuses the arguments"),
    (["--seed", "-1"], "seed must be an integer in [0, 2**32), got -1"),
    (["--learning-rate", "nan"], "--learning-rate: expected a finite number, got 'nan'"),
    (["--gamma", "1.5"], "gamma must be in [0, 1] (0 = SB3's default), got 1.5"),
    (
        ["--discount", "0.9"],
        "--discount is gone: --gamma is SB3's discount factor now (as in SB3 and "
        "rl-zoo3); the world model's partial shift ratio, which --gamma set before, is --model-gamma",
    ),
    (["--model-gamma", "1.5"], "gamma"),
    (["--strategy", "middle+gate+gate"], "strategy 'middle+gate+gate': the suffix '+gate' is given twice"),
    (["--strategy", "middle+gate", "--no-gate"], "--strategy middle+gate and --no-gate contradict"),
    (["--trained-agent", "/nonexistent"], "--trained-agent: no SB3 model at '/nonexistent'"),
    (["--device", "tpu"], "device must be one of ('cpu', 'auto', 'cuda'), got 'tpu'"),
    (["--intrinsic", "shift", "--rule", "backmodl"], "did you mean 'backmodel'?"),
    (["--intrinsic", "shfit"], "did you mean 'shift'"),
    (["--strategy", "midle"], "did you mean 'middle'"),
    (
        ["--vec", "native", "--env", "TurniLinear-v0", "--intrinsic", "shift"],
        "cannot hold the per-env wrappers",
    ),
    (["--vec", "native"], "vec 'native': Turni-v0 has no vector entry point"),
    (["--config", "/nonexistent.toml"], "does not exist"),
    (
        ["--rerun-save", "/nonexistent/x.rrd"],
        "--rerun-save '/nonexistent/x.rrd': the folder '/nonexistent' does not exist",
    ),
]
BAD_CONFIG = [
    ('learning_rate = "fast"\n', "'learning_rate' must be a number, got 'fast'"),
    ("stpes = 100\n", "unknown key 'stpes' (did you mean 'steps'?)"),
    ("steps = 1.5\n", "'steps' must be an integer, got 1.5"),
    ("task_reward = 1\n", "'task_reward' must be a boolean, got 1"),
    ("discount = 0.9\n", "key 'discount': --discount is gone: --gamma is SB3's discount factor now"),
    ('env_kwargs = "task:forward"\n', "'env_kwargs' must be a table of key = value"),
    ("[hyperparams]\nnonsense = 1\n", "PPO has no parameter 'nonsense'"),
]


def _cli(argv: list[str], capsys: pytest.CaptureFixture) -> tuple[int, str]:
    from turni_lab.cli.cli import main

    try:
        code = main(argv)
    except SystemExit as stop:  # argparse's own usage errors
        code = int(stop.code or 0)
    return code, capsys.readouterr().err


def _assert_usage_error(code: int, err: str, message: str, out: Path) -> None:
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("turni train: error: "), err  # one line, no traceback
    assert message in lines[0]
    assert not out.exists()  # nothing ran, no folder left


@pytest.mark.parametrize("args,message", BAD_TRAIN)
def test_bad_train_input_is_one_line_exit_2_before_any_work(
    args: list[str], message: str, tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    code, err = _cli(["train", "--out", str(tmp_path / "never"), *args], capsys)
    _assert_usage_error(code, err, message, tmp_path / "never")


@pytest.mark.parametrize("text,message", BAD_CONFIG)
def test_bad_train_config_names_the_key(
    text: str, message: str, tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    config = tmp_path / "bad.toml"
    config.write_text(text)
    code, err = _cli(["train", "--config", str(config), "--out", str(tmp_path / "never")], capsys)
    _assert_usage_error(code, err, message, tmp_path / "never")


def test_the_help_examples_parse_and_pass_the_checks(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Every example line of ``turni train --help`` builds its parameters without an error (in an empty
    folder: the examples' ``--out runs/ppo`` is refused where the README's ``turni train`` has run)."""
    import shlex

    monkeypatch.chdir(tmp_path)

    from turni_lab.cli import train

    examples = [line.strip() for line in train.__doc__.splitlines() if line.strip().startswith("turni train")]
    assert len(examples) >= 4
    for line in examples:
        argv = shlex.split(line.split("#")[0])[2:]
        if "--config" in argv:
            continue  # needs a file
        parser = argparse.ArgumentParser()
        train.add_arguments(parser)
        train.build(parser.parse_args(argv))  # raises on a bad example


@pytest.mark.parametrize(
    "args,message",
    [
        (["--seed", "-1"], "--seed must be an integer in [0, 2**32), got -1"),
        (["--steps", "0"], "--steps must be >= 1, got 0"),
    ],
)
def test_bad_enjoy_input_is_one_line_exit_2(
    args: list[str], message: str, trained: Path, capsys: pytest.CaptureFixture
) -> None:
    code, err = _cli(["enjoy", "--model", str(trained), *args], capsys)
    assert code == 2 and err.strip() == f"turni enjoy: error: {message}"


class _Payload:
    """Pickles to ``exec(code)``: what a crafted file would run on unpickling."""

    def __init__(self, code: str) -> None:
        self.code = code

    def __reduce__(self) -> tuple:
        return (exec, (self.code,))


def _crafted_zip(model_zip: Path, target: Path, marker: Path) -> None:
    """A copy of a real SB3 model.zip whose ``policy_class`` unpickles to code that writes ``marker``."""
    import base64
    import pickle
    import zipfile

    with zipfile.ZipFile(model_zip) as src:
        files = {name: src.read(name) for name in src.namelist()}
    data = json.loads(files["data"])
    payload = pickle.dumps(_Payload(f"open({str(marker)!r}, 'w').write('ran')"))
    data["policy_class"][":serialized:"] = base64.b64encode(payload).decode()
    files["data"] = json.dumps(data).encode()
    with zipfile.ZipFile(target, "w") as dst:
        for name, content in files.items():
            dst.writestr(name, content)


def test_enjoy_refuses_a_crafted_pickle_by_default_and_it_would_run_code(
    trained: Path, tmp_path: Path
) -> None:
    """A crafted model.zip (no policy.pt beside it): refused without --trust-pickle, nothing runs; with
    --trust-pickle SB3's load runs the file's code (the risk the flag names)."""
    import shutil

    folder = tmp_path / "crafted"
    folder.mkdir()
    shutil.copy(trained / "run.json", folder / "run.json")
    marker = tmp_path / "code-ran"
    _crafted_zip(trained / "model.zip", folder / "model.zip", marker)
    res = _run(["enjoy", "--model", str(folder / "model.zip"), "--steps", "5"])
    assert res.returncode == 2 and "--trust-pickle" in res.stderr and "Traceback" not in res.stderr
    assert not marker.exists()
    res = _run(["enjoy", "--model", str(folder), "--steps", "5"])  # the folder: policy.pt is missing
    assert res.returncode == 2 and "policy.pt" in res.stderr and not marker.exists()
    _run(["enjoy", "--model", str(folder / "model.zip"), "--steps", "5", "--trust-pickle"])
    assert marker.read_text() == "ran"  # the crafted file is real: unpickling it runs its code


def test_enjoy_refuses_a_pickle_posing_as_policy_weights(trained: Path, tmp_path: Path) -> None:
    import shutil

    import torch

    folder = tmp_path / "crafted"
    shutil.copytree(trained, folder)
    marker = tmp_path / "code-ran"
    torch.save(_Payload(f"open({str(marker)!r}, 'w').write('ran')"), folder / "policy.pt")
    res = _run(["enjoy", "--model", str(folder), "--steps", "5"])
    assert res.returncode == 2 and "is not a weights-only state_dict" in res.stderr
    assert "Traceback" not in res.stderr and not marker.exists()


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


def test_train_out_that_is_a_file_is_refused_before_any_work(
    tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    out = tmp_path / "a-file"
    out.write_text("keep me\n")
    code, err = _cli(["train", "--out", str(out), "--steps", "64"], capsys)
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and lines[0].startswith("turni train: error: --out")
    assert str(out) in lines[0] and "file" in lines[0]
    assert out.read_text() == "keep me\n"


def test_enjoy_rerun_save_into_a_missing_folder_is_refused(
    trained: Path, capsys: pytest.CaptureFixture
) -> None:
    code, err = _cli(["enjoy", "--model", str(trained), "--rerun-save", "/nonexistent/e.rrd"], capsys)
    assert code == 2 and "--rerun-save '/nonexistent/e.rrd' must be a .rrd file in an existing folder" in err


def test_sigterm_of_train_keeps_the_policy_trained_so_far(tmp_path: Path) -> None:
    """SIGTERM (as Ctrl-C) stops SB3's learn(); policy, model, run.json and curve so far are written."""
    import signal
    import time

    out = tmp_path / "run"
    env = {**os.environ, "MPLBACKEND": "Agg", "PYTHONPATH": str(ROOT)}
    args = ["train", "--env", "TurniLinear-v0", "--steps", "10000000", "--n-steps", "64", "--no-progress",
            "--out", str(out)]  # fmt: skip
    proc = subprocess.Popen(TURNI + args, cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)  # fmt: skip
    deadline = time.monotonic() + 120
    while not list((out / "logs").glob("progress.csv")) and time.monotonic() < deadline:
        time.sleep(0.2)  # the first rollout is trained once SB3's logger has written a row
    while time.monotonic() < deadline:
        csv = out / "logs" / "progress.csv"
        if csv.exists() and len(csv.read_text().splitlines()) >= 2:
            break
        time.sleep(0.2)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "interrupted after" in err
    run = json.loads((out / "run.json").read_text())
    assert run["interrupted"] is True and 64 <= run["timesteps"] < 10_000_000
    assert (out / "policy.pt").is_file() and (out / "model.zip").is_file() and (out / "curve.png").is_file()


def test_a_folder_holding_a_run_is_refused_without_force(
    trained: Path, capsys: pytest.CaptureFixture
) -> None:
    """`turni train -f DIR` twice: the second is refused before any work (naming a free folder), so the
    first run is not overwritten silently; the run's files are untouched."""
    before = (trained / "run.json").read_text()
    code, err = _cli(["train", "-f", str(trained), "--steps", "64"], capsys)
    assert (
        code == 2 and f"--out {str(trained)!r} already holds a run (run.json, config.toml, model.zip)" in err
    )
    assert f"-f {trained.with_name(trained.name + '_2')}" in err
    assert (trained / "run.json").read_text() == before


def test_two_concurrent_trains_into_one_folder_the_second_is_refused(tmp_path: Path) -> None:
    """Two real `turni train -f DIR` processes at once: the first takes the folder's lock (FolderClaim's
    flock) before it writes anything, the second, started while the first trains, is refused with one
    line naming the folder and the first's pid, and writes nothing there; the first runs on and ends
    normally (SIGTERM: its run is kept)."""
    import signal
    import time

    out = tmp_path / "run"
    env = {**os.environ, "MPLBACKEND": "Agg", "PYTHONPATH": str(ROOT)}
    args = ["train", "--env", "TurniLinear-v0", "--steps", "10000000", "--n-steps", "64", "--no-progress",
            "-f", str(out)]  # fmt: skip
    first = subprocess.Popen(TURNI + args, cwd=ROOT, env=env, stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True)  # fmt: skip
    try:
        deadline = time.monotonic() + 120
        lock = out / ".turni.lock"
        while time.monotonic() < deadline and not (
            lock.exists() and "turni train" in lock.read_text() and (out / "config.toml").exists()
        ):
            assert first.poll() is None, first.communicate()
            time.sleep(0.1)
        config = (out / "config.toml").read_text()
        for force in ([], ["--force"]):  # --force overwrites a finished run, never one being written
            second = _run(["train", "--env", "TurniLinear-v0", "--steps", "64", "--n-steps", "64",
                           "--seed", "7", "-f", str(out), *force])  # fmt: skip
            lines = [line for line in second.stderr.splitlines() if line.strip()]
            assert second.returncode == 2 and len(lines) == 1, second.stderr
            assert f"--out {str(out)!r} is being written by turni train (pid {first.pid})" in lines[0]
            assert (out / "config.toml").read_text() == config  # the first's parameters, not seed 7
        assert first.poll() is None  # the first trains on
    finally:
        first.send_signal(signal.SIGTERM)
        _, err = first.communicate(timeout=120)
    assert first.returncode == 130, err
    assert json.loads((out / "run.json").read_text())["train"]["seed"] != 7


def test_gamma_is_sb3s_discount_and_model_gamma_the_shift_ratio(tmp_path: Path) -> None:
    from turni_lab.cli import train

    parser = argparse.ArgumentParser()
    train.add_arguments(parser)
    args = parser.parse_args(["--out", str(tmp_path / "o"), "--gamma", "0.9", "--model-gamma", "0.3",
                              "--intrinsic", "shift", "--strategy", "faradapt+gate"])  # fmt: skip
    params, model, strategy, *_ = train.build(args)
    assert params.gamma == 0.9 and model.gamma == 0.3
    assert params.strategy == "faradapt" and strategy.gate is True  # the +gate notation of compare
    from agents.rl.training import algo_kwargs

    assert algo_kwargs(params)["gamma"] == 0.9
