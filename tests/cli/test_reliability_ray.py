"""Issue 23, Ray (defects 7-9): SIGTERM of a Ray sweep says what was kept, no Ray process outlives a
sweep however it ends, and an unreachable ``--address`` is refused up front."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("ray")
pytestmark = pytest.mark.ray

# one quick configuration (cap 50) and one that runs for minutes (tiny eta, cap 10^7)
SWEEP = [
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
    "ray",
    "--no-progress",
    "--out",
    "o",
]
ENV = {**os.environ, "RAY_AUTH_MODE": "disabled"}


def table() -> dict[int, tuple[int, int]]:
    """pid -> (parent pid, start time) of every live process."""
    out = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if fields[0] != "Z":
                out[int(entry.name)] = (int(fields[1]), int(fields[19]))
    return out


def descendants(pid: int) -> dict[int, int]:
    """pid -> start time of every descendant of ``pid``."""
    t = table()
    found: dict[int, int] = {}
    frontier = {pid}
    while frontier:
        frontier = {p for p, (pp, _) in t.items() if pp in frontier and p not in found}
        found.update({p: t[p][1] for p in frontier})
    return found


def survivors(processes: dict[int, int]) -> list[int]:
    t = table()
    return [p for p, start in processes.items() if p in t and t[p][1] == start]


def start(tmp_path: Path) -> tuple[subprocess.Popen, dict[int, int]]:
    """A Ray sweep whose quick task has finished; its process tree (Ray's raylet, GCS, agents, workers)."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "turni_lab", *SWEEP],
        cwd=tmp_path,
        env=ENV,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    results = tmp_path / "o" / "results.jsonl"
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline and proc.poll() is None:
        if results.exists() and len(results.read_text().splitlines()) >= 2:
            break
        time.sleep(0.2)
    assert proc.poll() is None and results.exists(), "the quick task did not finish"
    time.sleep(1.0)
    tree = descendants(proc.pid)
    names = [Path(f"/proc/{p}/cmdline").read_bytes() for p in tree if Path(f"/proc/{p}").exists()]
    assert any(b"raylet" in n for n in names), names
    return proc, tree


def wait_gone(tree: dict[int, int], timeout: float = 30) -> list[int]:
    deadline = time.monotonic() + timeout
    while (left := survivors(tree)) and time.monotonic() < deadline:
        time.sleep(0.5)
    return left


def test_sigterm_of_a_ray_sweep_says_what_was_kept_and_leaves_no_ray_process(tmp_path):
    proc, tree = start(tmp_path)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "interrupted: 1 of 2 tasks are finished and kept" in err, err
    assert "Traceback" not in err and "*** " not in err, err
    left = wait_gone(tree)
    assert not left, [Path(f"/proc/{p}/cmdline").read_bytes()[:80] for p in left]


def test_kill_9_of_a_ray_sweep_leaves_no_ray_process(tmp_path):
    proc, tree = start(tmp_path)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=30)
    left = wait_gone(tree)
    assert not left, [Path(f"/proc/{p}/cmdline").read_bytes()[:80] for p in left]


@pytest.mark.parametrize("address", ["nope:1", "127.0.0.1:1", "no-port"])
def test_an_unreachable_address_is_refused_up_front(tmp_path, address):
    begin = time.monotonic()
    res = subprocess.run(
        [sys.executable, "-m", "turni_lab", *SWEEP, "--address", address],
        cwd=tmp_path,
        env=ENV,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert res.returncode == 2, res.stderr
    lines = [line for line in res.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "--address" in lines[0], res.stderr
    assert time.monotonic() - begin < 30
    assert not (tmp_path / "o" / "results.jsonl").exists()
