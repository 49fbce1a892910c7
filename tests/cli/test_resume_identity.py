"""Resume identity (issue 12 items 1-2, issue 13 item 8): a compare resumes whatever the spelling or
place of ``--out``, redoes a pair whose traces another configuration overwrote, says which pairs it
reused, and every output folder carries a config.toml that ``--config`` repeats."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np

CMP = ["compare", "--runs", "passive/backprop", "--seeds", "2", "--no-figures", "--no-progress"]


def turni(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    res = subprocess.run([sys.executable, "-m", "turni_lab", *args], capture_output=True, text=True, cwd=cwd,
                         timeout=240)  # fmt: skip
    assert res.returncode == 0, res.stderr
    return res


def rows(folder: Path) -> int:
    return len((folder / "results.jsonl").read_text().splitlines())


def test_compare_resumes_a_differently_spelled_and_a_moved_out(tmp_path):
    turni(*CMP, "--steps", "2000", "--out", "relcmp", cwd=tmp_path)
    again = turni(*CMP, "--steps", "2000", "--out", str(tmp_path / "relcmp"), cwd=tmp_path)
    assert rows(tmp_path / "relcmp") == 2
    assert "reused 1 finished pairs: passive/backprop" in again.stdout
    assert json.loads((tmp_path / "relcmp" / "summary.json").read_text())["reused_pairs"] == [
        "passive/backprop"
    ]
    (tmp_path / "relcmp").rename(tmp_path / "moved")
    turni(*CMP, "--steps", "2000", "--out", "moved", cwd=tmp_path)
    assert rows(tmp_path / "moved") == 2


def test_compare_redoes_a_pair_whose_traces_are_stale(tmp_path):
    for steps in (1000, 2000, 1000):
        turni(*CMP, "--steps", str(steps), "--out", "o", cwd=tmp_path)
        summary = json.loads((tmp_path / "o" / "summary.json").read_text())
        trace = np.load(tmp_path / "o" / "traces" / "passive_backprop.npz")
        assert summary["steps"] == steps and trace["det"].shape == (steps, 2)


def test_output_folders_carry_a_config_that_repeats_the_run(tmp_path):
    turni("run", "--steps", "700", "--strategy", "faradapt", "--rho0", "0.2", "--out", "a", "--no-progress",
          cwd=tmp_path)  # fmt: skip
    text = (tmp_path / "a" / "config.toml").read_text()
    assert "turni-loop" in text and "git commit" in text and "rho0 = 0.2" in text
    summary = json.loads((tmp_path / "a" / "summary.json").read_text())
    assert summary["parameters"]["strategy"] == "faradapt" and "version" in summary and "commit" in summary
    turni("run", "--config", "a/config.toml", "--out", "b", "--no-progress", cwd=tmp_path)
    a, b = np.load(tmp_path / "a" / "trace.npz"), np.load(tmp_path / "b" / "trace.npz")
    for key in a.files:
        np.testing.assert_array_equal(a[key], b[key])
    turni(*CMP, "--steps", "500", "--out", "c", cwd=tmp_path)
    again = turni("compare", "--config", "c/config.toml", "--out", "c", "--no-figures", "--no-progress",
                  cwd=tmp_path)  # fmt: skip
    assert "reused 1 finished pairs" in again.stdout and rows(tmp_path / "c") == 2
