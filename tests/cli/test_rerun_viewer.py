"""A real Rerun gRPC server (headless ``rerun --serve-grpc``, as spawn starts it: bound to loopback):
``--rerun-connect`` streams to it, and ``spawn_viewer`` reuses a viewer already on its port."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from agents.rerun_log import spawn_viewer, viewer_executable


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def _listening(port: int) -> set[str]:
    """Addresses (hex, as in /proc/net/tcp*) listening on ``port``."""
    found = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        for line in Path(table).read_text().splitlines()[1:]:
            local, state = line.split()[1], line.split()[3]
            if state == "0A" and int(local.rsplit(":", 1)[1], 16) == port:
                found.add(local.rsplit(":", 1)[0])
    return found


@pytest.fixture
def server():
    exe = viewer_executable()
    if exe is None:
        pytest.skip("no rerun binary")
    port = _free_port()
    argv = [exe, "--serve-grpc", "--bind", "127.0.0.1", "--port", str(port)]
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
    proc = subprocess.Popen(argv, start_new_session=True, **quiet)
    deadline = time.monotonic() + 20
    while time.monotonic() < deadline and not _listening(port):
        time.sleep(0.1)
    yield port
    os.killpg(proc.pid, signal.SIGTERM)  # bin/rerun is a wrapper: end the whole session
    proc.wait(timeout=10)


def test_viewer_bound_to_loopback_is_streamed_to_and_reused(server, tmp_path):
    assert _listening(server) == {"0100007F"}  # 127.0.0.1 only, not 0.0.0.0
    url = f"rerun+http://127.0.0.1:{server}/proxy"
    assert spawn_viewer(server) == url  # a viewer on the port is reused, nothing is spawned
    argv = ["run", "--steps", "300", "--rerun-connect", url, "--no-progress"]
    res = subprocess.run([sys.executable, "-m", "turni_lab", *argv], capture_output=True, text=True,
                         cwd=tmp_path, timeout=120)  # fmt: skip
    assert res.returncode == 0, res.stderr
    assert "could not stream" not in res.stderr
