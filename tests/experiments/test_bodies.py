"""The bodies chapter (issue 18) at its quick size: every pair on a body, raw and scaled sensors, the
baselines beside the model error, resumable."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from turni_lab.experiments import bodies


def test_the_offline_fit_of_an_exactly_linear_body_has_no_error():
    rng = np.random.default_rng(0)
    S, R = 200, 2
    y = rng.uniform(-1, 1, (S, R, 1))
    x = np.zeros((S + 1, R, 2))
    for t in range(S):
        x[t + 1] = 0.5 * x[t] + y[t] * np.array([1.0, -2.0]) + 0.1
    err = bodies.offline_fit_error(x[1:], y, x[0], np.zeros((S, R), bool))
    assert err.shape == (R,) and (err < 1e-20).all()


def test_the_quick_chapter_writes_its_table_and_resumes(tmp_path: Path):
    report = bodies.main(tmp_path, quick=True, backend="inline", bodies=("Pendulum-v1",))
    text = report.read_text()
    rows = [line for line in text.splitlines() if line.startswith("| Pendulum-v1 (1, 3)")]
    assert len(rows) == len(bodies.PAIRS) * len(bodies.SENSORS)
    assert "| zero | no change | offline fit |" in text and (tmp_path / "figures" / "bodies_det.png").exists()
    for row in rows:
        cells = [c.strip() for c in row.split("|")[4:9]]  # log10 det, model E, zero, no change, fit
        assert all(c != "n/a" for c in cells), row
    assert "scaled | passive/backprop" in text and "raw | faradapt/backmodel" in text
    before = (tmp_path / "runs" / "results.jsonl").read_text()
    bodies.main(tmp_path, quick=True, backend="inline", bodies=("Pendulum-v1",))
    assert (tmp_path / "runs" / "results.jsonl").read_text() == before  # nothing redone
