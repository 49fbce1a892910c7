"""kill -9 and SIGTERM of the commands that run process pools: no child process survives, nothing
finished is lost, and ``turni run`` keeps its trace and checkpoint when stopped (issue 12, items 9-10)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from cli_helpers import alive, children, wait_for

ROOT = Path(__file__).resolve().parents[2]


# one quick configuration (cap 50) and one that runs for minutes (tiny eta, cap 10^7)
SWEEP = ["sweep", "parity", "--n", "4", "--learner", "backprop", "--eta", "0.0001", "--cap", "50,10000000",
         "--seeds", "2", "--workers", "2", "--backend", "process", "--no-progress"]  # fmt: skip


def start_sweep(out: Path) -> subprocess.Popen:
    proc = subprocess.Popen([sys.executable, "-m", "turni_lab", *SWEEP, "--out", str(out)], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)  # fmt: skip
    results = out / "results.jsonl"
    assert wait_for(lambda: results.exists() and len(results.read_text().splitlines()) >= 2, 120), "no rows"
    assert wait_for(lambda: len(children(proc.pid)) >= 2, 30), "no pool workers"
    return proc


def test_kill_9_of_a_sweep_leaves_no_orphan_and_keeps_the_finished_rows(tmp_path):
    out = tmp_path / "k9"
    proc = start_sweep(out)
    kids = children(proc.pid)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=30)
    survivors = lambda: {k for k in kids if alive(k)}  # noqa: E731
    assert wait_for(lambda: not survivors(), 15), f"orphans after kill -9: {survivors()}"
    rows = [json.loads(line) for line in (out / "results.jsonl").read_text().splitlines()]
    assert [r["cap"] for r in rows] == [50, 50] and [r["row_index"] for r in rows] == [0, 1]


def test_sigterm_of_a_sweep_is_handled_like_ctrl_c(tmp_path):
    out = tmp_path / "term"
    proc = start_sweep(out)
    kids = children(proc.pid)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "1 of 2 tasks are finished and kept" in err, err
    assert "Traceback" not in err, err
    assert wait_for(lambda: not {k for k in kids if alive(k)}, 15), "workers survived SIGTERM"
    again = subprocess.run([sys.executable, "-m", "turni_lab", *SWEEP, "--out", str(out), "--dry-run"],
                           cwd=ROOT, capture_output=True, text=True, timeout=60)  # fmt: skip
    assert again.returncode == 0, again.stderr
    rows = [json.loads(line) for line in (out / "results.jsonl").read_text().splitlines()]
    assert len(rows) == 2 and {r["cap"] for r in rows} == {50}


def test_sigterm_of_run_keeps_the_trace_and_checkpoint_so_far(tmp_path):
    """``turni run`` stops at the end of the current chunk and writes what ran, atomically; the
    checkpoint resumes, and the trace is a readable zip (it was a truncated 2.6 GB file before)."""
    argv = ["run", "--env", "Turni-v0", "--steps", "2000000", "--out", str(tmp_path / "o"), "--no-progress"]
    proc = subprocess.Popen([sys.executable, "-m", "turni_lab", *argv], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)  # fmt: skip
    time.sleep(8)  # start-up, then some chunks of 20,000 steps
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "interrupted at step" in err and "keeping what ran" in err, err
    trace = np.load(tmp_path / "o" / "trace.npz")
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    steps = summary["last_step"] + 1
    assert 0 < steps < 2_000_000 and steps % 20_000 == 0
    assert trace["det"].shape == (steps, 1)
    assert not [p for p in (tmp_path / "o").iterdir() if p.name.endswith(".tmp")]


def test_sigterm_of_run_keeps_a_checkpoint_that_resumes_exactly(tmp_path):
    """Linear env: interrupted run + resume = an uninterrupted run of the same steps, bit for bit."""
    ck = str(tmp_path / "c.npz")
    argv = ["run", "--steps", "10000000", "--checkpoint", ck, "--out", str(tmp_path / "a"), "--no-progress"]
    proc = subprocess.Popen([sys.executable, "-m", "turni_lab", *argv], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)  # fmt: skip
    time.sleep(4)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    done = json.loads((tmp_path / "a" / "summary.json").read_text())["last_step"] + 1
    more = subprocess.run([sys.executable, "-m", "turni_lab", "run", "--resume", str(tmp_path / "c.npz"),
                           "--steps", "1000", "--out", str(tmp_path / "b"), "--no-progress"], cwd=ROOT,
                          capture_output=True, text=True, timeout=120)  # fmt: skip
    assert more.returncode == 0, more.stderr
    whole = subprocess.run([sys.executable, "-m", "turni_lab", "run", "--steps", str(done + 1000), "--out",
                            str(tmp_path / "w"), "--no-progress"], cwd=ROOT, capture_output=True, text=True,
                           timeout=300)  # fmt: skip
    assert whole.returncode == 0, whole.stderr
    a, b, w = (np.load(tmp_path / x / "trace.npz") for x in "abw")
    for key in ("det", "forward", "turn", "shift_norm", "error"):
        np.testing.assert_array_equal(np.concatenate([a[key], b[key]]), w[key])
