"""Issue 23, tracebacks and misleading behaviour (defects 10-27, cosmetic): one test per defect.

Each bad input is one line on stderr with exit status 2 before any work (nothing left behind); each
misleading acceptance is now refused or honoured; values equal in value are equal as keys.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import tomllib
from cli_helpers import children, one_line_error, turni, wait_for

ROOT = Path(__file__).resolve().parents[2]


COMPARE = [
    "compare",
    "--runs",
    "passive/backprop",
    "--seeds",
    "1",
    "--steps",
    "50",
    "--no-figures",
    "--no-progress",
]


@pytest.fixture(scope="module")
def linear(tmp_path_factory) -> Path:
    """A folder with the checkpoint of a 300-step TurniLinear-v0 run (c.npz) and its variants."""
    d = tmp_path_factory.mktemp("linear")
    res = turni("run", "--steps", "300", "--checkpoint", "c.npz", "--no-progress", cwd=d)
    assert res.returncode == 0, res.stderr
    good = dict(np.load(d / "c.npz"))
    meta = json.loads(str(good["__meta__"]))

    def variant(name: str, change) -> None:  # noqa: ANN001
        m = json.loads(json.dumps(meta))
        change(m)
        np.savez(d / name, **{**good, "__meta__": np.array(json.dumps(m))})

    variant("ir.npz", lambda m: m["config"].update(env_id="TurniIR-v0"))
    variant("nan_omega.npz", lambda m: m["config"]["controller"].update(omega=[float("nan"), 0.1]))
    w = good["model/g0/W"]
    np.savez(d / "int_w.npz", **{**good, "model/g0/W": np.ones_like(w, dtype=np.int64)})
    np.savez(d / "huge_w.npz", **{**good, "model/g0/W": np.full_like(w, 1e300)})
    return d


# 10: a controller that cannot drive the env


@pytest.mark.parametrize("command", ["run", "compare"])
def test_braitenberg_on_an_env_without_ir_sensors_is_refused_before_work(tmp_path, command):
    args = ["run", "--steps", "50", "--out", "o"] if command == "run" else [*COMPARE, "--out", "o"]
    line = one_line_error(turni(*args, "--controller", "braitenberg", cwd=tmp_path))
    assert "--controller braitenberg needs the IR sensors of TurniIR-v0" in line
    assert not (tmp_path / "o").exists()  # compare left its config.toml before


# 12: results.jsonl lines that are JSON but not rows, or a folder in its place


def test_results_lines_that_are_not_rows_are_skipped_on_resume(tmp_path):
    assert turni(*COMPARE, "--out", "o", cwd=tmp_path).returncode == 0
    path = tmp_path / "o" / "results.jsonl"
    bad = [
        "42",
        "null",
        '"row"',
        '{"task_key": "x", "row_index": 0, "task_rows": 1, "_nonfinite": {"a/b": "nan"}}',
    ]
    path.write_text("\n".join(bad) + "\n" + path.read_text())
    res = turni(*COMPARE, "--out", "o", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert "reusing 1 of 1 finished tasks" in res.stderr


def test_a_folder_in_place_of_the_results_file_is_one_line(tmp_path):
    (tmp_path / "o" / "results.jsonl").mkdir(parents=True)
    assert "is not a file" in one_line_error(turni(*COMPARE, "--out", "o", cwd=tmp_path))
    res = turni(
        "sweep",
        "parity",
        "--n",
        "2",
        "--cap",
        "10",
        "--seeds",
        "1",
        "--out",
        "o",
        "--backend",
        "inline",
        cwd=tmp_path,
    )
    assert "is not a file" in one_line_error(res)


# 14: steps beyond the memory


@pytest.mark.parametrize("command", ["run", "compare"])
def test_steps_beyond_memory_are_refused_with_the_need(tmp_path, command):
    args = ["run", "--out", "o"] if command == "run" else [*COMPARE, "--out", "o"]
    line = one_line_error(turni(*args, "--steps", "1000000000000", cwd=tmp_path))
    assert "needs about" in line and "of memory" in line
    assert not (tmp_path / "o").exists()


# 15: output names the file system cannot hold


def test_an_output_name_too_long_is_refused_before_work(tmp_path):
    name = "a" * 300 + ".npz"
    line = one_line_error(turni("run", "--steps", "50", "--checkpoint", name, cwd=tmp_path))
    assert "--checkpoint: expected names of at most" in line


# 17: a disk too small (a 3 MB tmpfs)


@pytest.fixture
def small_disk(tmp_path):
    mount = tmp_path / "small"
    mount.mkdir()
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=3m", "tmpfs", str(mount)], capture_output=True)
    if done.returncode:
        pytest.skip("cannot mount a tmpfs here")
    yield mount
    subprocess.run(["umount", str(mount)], check=False)


@pytest.mark.parametrize("command", ["run", "compare"])
def test_a_disk_too_small_is_found_before_work(tmp_path, small_disk, command):
    steps = ["--steps", "200000"] if command == "run" else ["--steps", "20000", "--seeds", "5"]
    args = ["run", "--no-progress"] if command == "run" else [*COMPARE[:3], "--no-figures", "--no-progress"]
    line = one_line_error(turni(*args, *steps, "--out", str(small_disk / "o"), cwd=tmp_path))
    assert "of disk space" in line and "MB free" in line
    assert not (small_disk / "o").exists()


# 18: a deeply nested TOML


def test_a_deeply_nested_config_is_one_line(tmp_path):
    (tmp_path / "deep.toml").write_text("a = " + "[" * 100_000 + "]" * 100_000 + "\n")
    assert "nested too deeply" in one_line_error(turni("run", "--config", "deep.toml", cwd=tmp_path))


# 19: a pool worker killed mid-sweep


def test_a_killed_pool_worker_is_one_line_that_says_what_was_kept(tmp_path):
    # one quick configuration (cap 50) and one that runs for minutes (tiny eta, cap 10^7)
    sweep = [
        "sweep",
        "parity",
        "--n",
        "4",
        "--learner",
        "backprop",
        "--eta",
        "0.0001",
        "--cap",
        "50,10000000",
        "--seeds",
        "2",
        "--workers",
        "2",
        "--backend",
        "process",
        "--no-progress",
        "--out",
        "o",
    ]
    proc = subprocess.Popen(
        [sys.executable, "-m", "turni_lab", *sweep],
        cwd=tmp_path,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    results = tmp_path / "o" / "results.jsonl"
    assert wait_for(lambda: results.exists() and len(results.read_text().splitlines()) >= 2, 120), "no rows"
    assert wait_for(lambda: len(children(proc.pid)) >= 2, 30), "no pool workers"
    workers = [
        p
        for p in children(proc.pid)
        if b"multiprocessing" in Path(f"/proc/{p}/cmdline").read_bytes()
        and b"resource_tracker" not in Path(f"/proc/{p}/cmdline").read_bytes()
    ]
    assert workers, "no pool worker"
    for pid in workers:
        os.kill(pid, signal.SIGKILL)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 1, err
    lines = [line for line in err.splitlines() if line.strip()]
    assert "Traceback" not in err and "__main__" not in err, err
    assert "worker process of the pool died" in lines[-1] and "1 finished tasks are kept" in lines[-1], err


# 20, 26: checkpoints of another env, NaN frequencies, int or huge weights


@pytest.mark.parametrize(
    ("name", "message"),
    [
        ("ir.npz", "checkpoints of TurniIR-v0 runs are not supported"),
        ("nan_omega.npz", "controller/omega: expected 2 (one per motor, as the amplitudes) finite numbers"),
        ("int_w.npz", "model/g0/W: expected dtype float64, got int64"),
        ("huge_w.npz", "model/g0/W: values beyond"),
    ],
)
def test_bad_checkpoints_are_refused(linear, name, message):
    line = one_line_error(turni("run", "--resume", name, "--steps", "10", "--no-progress", cwd=linear))
    assert message in line


def test_checkpoint_of_a_physics_run_names_its_env(tmp_path):
    res = turni(
        "run",
        "--env",
        "TurniIR-v0",
        "--controller",
        "braitenberg",
        "--steps",
        "10",
        "--checkpoint",
        "x.npz",
        cwd=tmp_path,
    )
    assert "checkpoints of TurniIR-v0 runs are not supported" in one_line_error(res)


# 21: learnt-controller flags that contradict a checkpoint


def test_resume_refuses_learnt_controller_flags_that_contradict_it(tmp_path):
    res = turni(
        "run",
        "--controller",
        "homeokinesis",
        "--steps",
        "100",
        "--checkpoint",
        "h.npz",
        "--no-progress",
        cwd=tmp_path,
    )
    assert res.returncode == 0, res.stderr
    line = one_line_error(
        turni(
            "run",
            "--resume",
            "h.npz",
            "--ctrl-eps",
            "9",
            "--ctrl-gradient",
            "exact",
            "--steps",
            "10",
            cwd=tmp_path,
        )
    )
    assert "--ctrl-eps 9.0 (checkpoint: 0.1)" in line and "--ctrl-gradient exact (checkpoint: der)" in line
    (tmp_path / "c.toml").write_text("ctrl_eps = 9.0\n")
    line = one_line_error(
        turni("run", "--resume", "h.npz", "--config", "c.toml", "--steps", "10", cwd=tmp_path)
    )
    assert "--ctrl-eps 9.0 (checkpoint: 0.1)" in line


# 22: figures --finished-only runs nothing


def test_figures_finished_only_of_a_chapter_without_it_is_refused(tmp_path):
    start = time.monotonic()
    res = turni("figures", "--chapter", "robot", "--finished-only", "--out", "f", "--quick", cwd=tmp_path)
    assert "--finished-only is for chapters 4 and 5" in one_line_error(res)
    assert time.monotonic() - start < 60 and not (tmp_path / "f" / "runs").exists()


# 23: a newline in an argument cannot add keys to config.toml


def test_a_newline_in_an_argument_stays_a_comment(tmp_path):
    out = "o\nsteps = 7\n[x]"
    res = turni("run", "--steps", "50", "--out", out, "--no-progress", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    config = tomllib.loads((tmp_path / out / "config.toml").read_text())
    assert config["steps"] == 50 and "x" not in config


# 24: values equal in value resume as one


def test_compare_resumes_the_same_controller_spelled_otherwise(tmp_path):
    base = [*COMPARE, "--controller", "sine", "--out", "o"]
    first = turni(
        *base, "--amplitude", "1.0,1.0", "--phase", "0.0,0", "--period", "62.830,62.83", cwd=tmp_path
    )
    assert first.returncode == 0, first.stderr
    again = turni(*base, "--amplitude", "1,1", "--phase", "0,0", "--period", "62.83,62.83", cwd=tmp_path)
    assert again.returncode == 0, again.stderr
    assert "reusing 1 of 1 finished tasks" in again.stderr


def test_resume_accepts_the_saved_value_spelled_otherwise(tmp_path):
    res = turni(
        "run",
        "--controller",
        "sine",
        "--amplitude",
        "0.5,1",
        "--steps",
        "100",
        "--checkpoint",
        "s.npz",
        "--no-progress",
        cwd=tmp_path,
    )
    assert res.returncode == 0, res.stderr
    res = turni(
        "run",
        "--resume",
        "s.npz",
        "--init",
        "0.10",
        "--controller",
        "sine",
        "--amplitude",
        "0.50,1.0",
        "--steps",
        "10",
        "--no-progress",
        cwd=tmp_path,
    )
    assert res.returncode == 0 and "resumed s.npz at step 100" in res.stderr, res.stderr


def test_sweep_resumes_a_value_equal_to_the_default_it_resolves_to(tmp_path):
    base = [
        "sweep",
        "parity",
        "--n",
        "2",
        "--cap",
        "20",
        "--seeds",
        "1",
        "--out",
        "o",
        "--backend",
        "inline",
        "--no-progress",
    ]
    assert turni(*base, cwd=tmp_path).returncode == 0
    again = turni(
        *base, "--shift-method", "loop", "--shift-early-stop", "false", "--init", "0.10", cwd=tmp_path
    )
    assert again.returncode == 0, again.stderr
    assert "reusing 1 of 1 finished tasks" in again.stderr
    assert len((tmp_path / "o" / "results.jsonl").read_text().splitlines()) == 1


# cosmetic: hints and flags that did nothing


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["bench", "--only", ""], "--only: expected sections"),
        (["sweep", "--out", "o"], "the task is required: turni sweep TASK"),
        (["sweep", "parity", "--address", "10.0.0.5:6379", "--out", "o"], "--address is for --backend ray"),
        ([*COMPARE[:2], "passive+gate/backprop"], "passive makes none"),
        ([*COMPARE[:2], "middle+gate+gate/backmodel"], "the suffix '+gate' is given twice"),
    ],
)
def test_cosmetic_refusals(tmp_path, args, message):
    assert message in one_line_error(turni(*args, cwd=tmp_path))


def test_dry_run_of_a_huge_grid_is_quick(tmp_path):
    values = ",".join(str(0.001 * k) for k in range(1, 200))
    res = turni(
        "sweep",
        "parity",
        "--n",
        "2,3,4,5",
        "--eta",
        values,
        "--gamma",
        values,
        "--init",
        values,
        "--out",
        "o",
        "--dry-run",
        cwd=tmp_path,
        timeout=60,
    )
    assert res.returncode == 0, res.stderr
    assert f"{4 * 199**3} configurations" in res.stderr


def test_a_task_failure_without_finished_tasks_does_not_claim_a_kept_file(tmp_path):
    from turni_lab.experiments.runner import WorkFailedError, example_task, run_tasks

    with pytest.raises(WorkFailedError, match="no task finished, nothing was kept"):
        run_tasks(
            example_task, [{"x": 1.0, "seeds": 1, "fail": True}], tmp_path, backend="inline", progress=False
        )


def test_complex_actions_are_refused():
    import gymnasium as gym

    import turni_env  # noqa: F401

    env = gym.make("TurniLinear-v0")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action must be real numbers, got dtype complex128"):
        env.step(np.array([0.5 + 1j, 0.2]))


@pytest.mark.parametrize(("key", "hint"), [("device", "the device is cpu"), ("seed", "use --seed")])
def test_train_hyperparams_set_by_turni_give_a_true_hint(tmp_path, key, hint):
    pytest.importorskip("stable_baselines3")
    res = turni(
        "train",
        "--env",
        "TurniLinear-v0",
        "--steps",
        "64",
        "--hyperparams",
        f"{key}:1",
        "--out",
        "t",
        cwd=tmp_path,
    )
    line = one_line_error(res)
    assert f"{key!r} is set by turni train ({hint}" in line and "--device" not in line


def test_passive_gate_and_boolean_sigma_are_refused(tmp_path):
    import gymnasium as gym

    import turni_env  # noqa: F401

    line = one_line_error(turni("run", "--strategy", "passive+gate", "--steps", "10", cwd=tmp_path))
    assert "passive makes none" in line
    with pytest.raises(ValueError, match="sigma must be a finite number >= 0, got True"):
        gym.make("TurniLinear-v0", sigma=True)
