"""Per-seed and over-seed measures of chapter-6 configurations (from the runner's rows and trace files)."""

from __future__ import annotations

from typing import Any

import numpy as np


def per_seed(rows: list[dict[str, Any]], task: dict[str, Any], key: str) -> np.ndarray:
    from turni_lab.experiments.runner import task_key

    k = task_key(task)
    return np.array([float(r[key]) for r in sorted(rows, key=lambda r: r["seed"]) if r["task_key"] == k])


def stat(rows: list[dict[str, Any]], task: dict[str, Any], key: str) -> tuple[float, float]:
    v = per_seed(rows, task, key)
    v = v[np.isfinite(v)]
    return (float(v.mean()), float(v.std())) if v.size else (float("nan"), float("nan"))


def fmt(rows: list[dict[str, Any]], task: dict[str, Any], key: str, digits: int = 3) -> str:
    m, s = stat(rows, task, key)
    return f"{m:.{digits}f} ± {s:.{digits}f}"


def temporal_std(task: dict[str, Any]) -> float:
    """Mean over seeds of the std over time of det in the second half (block means)."""
    from agents.compare import load_traces, trace_file

    path = trace_file(task)
    assert path is not None, f"task {task.get('label')!r} writes no traces"
    det = load_traces(path)["det"]
    return float(np.nanmean(det[det.shape[0] // 2 :].std(axis=0)))


def _traces(task: dict[str, Any]) -> dict[str, np.ndarray]:
    from agents.compare import load_traces, trace_file

    path = trace_file(task)
    assert path is not None, f"task {task.get('label')!r} writes no traces"
    return load_traces(path)


def _key(task: dict[str, Any]) -> str:
    from turni_lab.experiments.runner import task_key

    return task_key(task)


# -- investigations and the report ---------------------------------------------------------------------------
def initial_det_signs(seeds: int) -> np.ndarray:
    """(seeds,) sign of det W of each seed's initial (tabula rasa, init 0.1) model."""
    from agents.loop import replica_rngs
    from agents.model import WorldModel
    from agents.params import ModelParams

    model = WorldModel(["backmodel"] * seeds, ModelParams(), replica_rngs(list(range(seeds))))
    return np.sign(np.linalg.det(model.matrix()))
