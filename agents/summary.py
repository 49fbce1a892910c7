"""Per-run statistics of a loop trace and their aggregation over seeds (the rows of ``turni compare``).

Time averages are over the second half of the steps (the thesis's runs settle into their regime in
the first half). A replica is *diverged* if any weight, det, speed, shift or error value is non-finite
(a body without wheel speeds has NaN speed means, not a diverged replica);
its averages stay NaN (never dropped silently) and the aggregate reports how many diverged and takes
its means and stds over the finite replicas.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from agents.types import RunSummary, Trace


def active_runs(active: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Number of active periods and their total length per replica; active: (S, R) bool."""
    a = active.astype(np.int8)
    starts = np.diff(np.concatenate([np.zeros((1, a.shape[1]), np.int8), a]), axis=0) == 1
    return starts.sum(axis=0), a.sum(axis=0)


def summarize(trace: Trace, weights_finite: np.ndarray | None = None) -> RunSummary:
    """Per-replica statistics (each (R,)) over the second half of ``trace``.

    weights_finite: (R,) whether the final weights are finite (counted in ``diverged``).
    """
    S = trace.steps
    half = slice(S // 2, S)
    finite_steps = np.isfinite(trace.det) & np.isfinite(trace.shift_norm)
    for speed in (trace.forward, trace.turn):  # bodies with wheels
        if speed is not None:
            finite_steps &= np.isfinite(speed)
    finite_steps[1:] &= np.isfinite(trace.error[1:])  # E is NaN at t = 0 (no pattern yet)
    diverged = ~finite_steps.all(axis=0)
    if weights_finite is not None:
        diverged |= ~np.asarray(weights_finite, dtype=bool)

    def mean(a: np.ndarray | None) -> np.ndarray:
        if a is None:  # a measure this body does not have (forward and turning speed without wheels)
            return np.full(trace.replicas, np.nan)
        with np.errstate(invalid="ignore", over="ignore"):
            m = a[half].astype(np.float64).mean(axis=0)
        return np.where(diverged, np.nan, m)

    n_runs, n_active = active_runs(trace.active[half])
    with np.errstate(invalid="ignore", divide="ignore"):
        mean_run = np.where(n_runs > 0, n_active / np.maximum(n_runs, 1), 0.0)
    return RunSummary(
        det_mean=mean(trace.det),
        abs_det_mean=mean(np.abs(trace.det)),
        abs_forward_mean=mean(None if trace.forward is None else np.abs(trace.forward)),
        abs_turn_mean=mean(None if trace.turn is None else np.abs(trace.turn)),
        shift_mean=mean(trace.shift_norm),
        error_mean=mean(trace.error),
        active_fraction=trace.active[half].mean(axis=0).astype(np.float64),
        mean_active_run=mean_run.astype(np.float64),
        diverged=diverged,
    )


POSE_MEASURES = ("coverage", "contacts", "contacts_per_1000")


def pose_measures(trace: Trace, arena_size: float | None) -> dict[str, np.ndarray]:
    """For a robot with a pose (Turni-v0, TurniIR-v0), over the whole trace, each (R,): ``coverage``,
    the fraction of the 10 x 10 cells of the arena visited (:func:`agents.behaviour.coverage`),
    ``contacts``, the wall/obstacle contacts begun, and ``contacts_per_1000`` steps; {} without a pose."""
    from agents.behaviour import contact_onsets, coverage

    if trace.pose is None or not arena_size or trace.steps == 0:
        return {}
    out = {"coverage": coverage(trace.pose, float(arena_size))}
    if trace.contact is not None:
        n = contact_onsets(trace.contact).astype(np.float64)
        out.update(contacts=n, contacts_per_1000=n * 1000.0 / trace.steps)
    return out


def rows(
    summary: RunSummary, seeds: list[int], extra: Mapping[str, np.ndarray] | None = None
) -> list[dict[str, float | int | bool]]:
    """One JSON-able dict per replica (seed) of a summary; ``extra``: more (R,) measures
    (:func:`pose_measures`)."""
    out = []
    for r, seed in enumerate(seeds):
        row: dict[str, float | int | bool] = {"seed": int(seed)}
        for name, values in summary._asdict().items():
            v = values[r]
            row[name] = bool(v) if name == "diverged" else float(v)
        for name, values in (extra or {}).items():
            row[name] = float(values[r])
        out.append(row)
    return out


AGGREGATED = (
    "det_mean",
    "abs_det_mean",
    "abs_forward_mean",
    "abs_turn_mean",
    "shift_mean",
    "error_mean",
    "active_fraction",
    "mean_active_run",
)


def aggregate(per_seed: list[dict[str, float | int | bool]]) -> dict[str, float | int]:
    """Mean and std over seeds (finite replicas only) of every statistic, plus ``diverged`` (count).

    Keys: ``<name>`` (mean over seeds), ``<name>_std``, ``seeds``, ``diverged``.
    """
    out: dict[str, float | int] = {
        "seeds": len(per_seed),
        "diverged": int(sum(bool(r["diverged"]) for r in per_seed)),
    }
    for name in AGGREGATED:
        vals = np.array([float(r[name]) for r in per_seed], dtype=np.float64)
        ok = np.isfinite(vals)
        out[name] = float(vals[ok].mean()) if ok.any() else float("nan")
        out[f"{name}_std"] = float(vals[ok].std()) if ok.any() else float("nan")
    out["det_std"] = out["det_mean_std"]
    for name in POSE_MEASURES:  # robots with a pose: mean, std and median over seeds
        if per_seed and all(name in r for r in per_seed):
            vals = np.array([float(r[name]) for r in per_seed], dtype=np.float64)
            out[name], out[f"{name}_std"] = float(vals.mean()), float(vals.std())
            out[f"{name}_median"] = float(np.median(vals))
    out.update(basins(per_seed))
    return out


GOOD_DET = 0.5  # a seed "ended with a good model": second-half det > 0.5 (issue 9's basin column)


def basins(per_seed: list[dict[str, float | int | bool]]) -> dict[str, int]:
    """How the seeds split: counts of second-half det > 0.5 (``det_good``), det < 0 (``det_wrong``,
    the wrong-signed basin) and, where rows carry ``det0`` (det of the initial model), the seeds that
    started with det < 0 (``start_negative``) and how many of those ended with det > 0.5
    (``start_negative_good``). Diverged seeds count in none of the det classes."""
    det = np.array([float(r["det_mean"]) for r in per_seed], dtype=np.float64)
    out = {"det_good": int(np.sum(det > GOOD_DET)), "det_wrong": int(np.sum(det < 0.0))}
    if per_seed and all("det0" in r for r in per_seed):
        neg = np.array([float(r["det0"]) < 0.0 for r in per_seed])
        out["start_negative"] = int(neg.sum())
        out["start_negative_good"] = int(np.sum(neg & (det > GOOD_DET)))
    return out


def basin_line(entry: Mapping[str, Any]) -> str:
    """One sentence per pair: how many seeds ended in which basin (from an aggregate entry)."""
    n = int(entry.get("seeds", 0))
    good, wrong = int(entry.get("det_good", 0)), int(entry.get("det_wrong", 0))
    text = (
        f"{entry.get('label', '?')}: {good} of {n} seeds ended with det > {GOOD_DET}, {wrong} wrong-signed "
        f"(det < 0), {n - good - wrong - int(entry.get('diverged', 0))} in between"
    )
    if "start_negative" in entry:
        text += (
            f"; of the {entry['start_negative']} seeds that started with det < 0, "
            f"{entry['start_negative_good']} ended with det > {GOOD_DET}"
        )
    return text + "."
