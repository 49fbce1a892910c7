"""Shared drawing of loop traces: block means, a det/speed time panel, the `turni compare` figure."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from turni_lab.experiments.plotting import hose, new_figure, save


def blocks(a: np.ndarray, points: int = 400) -> tuple[np.ndarray, np.ndarray]:
    """(S, n) per-step values -> block centres (T,) and block means (n, T), T <= points."""
    a = np.asarray(a, dtype=np.float64)
    b = max(1, a.shape[0] // points)
    n = a.shape[0] // b
    means = a[: n * b].reshape(n, b, -1).mean(axis=1)
    return (np.arange(n) + 0.5) * b, means.T


def time_panel(
    ax: Any, traces: dict[str, np.ndarray], title: str, speeds: tuple[str, ...] = ("forward",)
) -> None:
    """det (black, blue ±std hose over seeds) and |speed| (red dashed / blue dotted) over time."""
    scale = int(traces.get("block", 1))
    x, det = blocks(traces["det"])
    hose(ax, x * scale, det, label="det W", color="black", mark_x=False)
    styles = {"forward": ("red", "--", "|forward speed|"), "turn": ("blue", ":", "|turning speed|")}
    for key in speeds:
        color, ls, label = styles[key]
        x, sp = blocks(traces.get(f"abs_{key}", np.abs(traces[key])))
        hose(ax, x * scale, sp, label=label, color=color, hose_color=color, linestyle=ls, mark_x=False)
    ax.set_title(title, fontsize=8)
    ax.set_xlabel("step", fontsize=7)
    ax.set_ylim(-1.05, 1.15)
    ax.tick_params(labelsize=6)
    ax.legend(fontsize=6, loc="lower right")


def plot_pairs(entries: list[dict[str, Any]], out_dir: str | Path, title: str = "") -> list[Path]:
    """One panel per compared pair (its trace file): det and |forward speed|. Returns the PNG paths."""
    from agents.compare import load_traces

    entries = [e for e in entries if e.get("traces") and Path(e["traces"]).exists()]
    if not entries:
        return []
    cols = min(len(entries), 3)
    rows = (len(entries) + cols - 1) // cols
    fig, axes = new_figure(rows, cols, width=4.2, height=3.0)
    for ax, e in zip(axes.flat, entries, strict=False):
        time_panel(ax, load_traces(e["traces"]), f"{e['label']}: det {e['det_mean']:.2f}±{e['det_std']:.2f}")
    for ax in list(axes.flat)[len(entries) :]:
        ax.axis("off")
    return [save(fig, Path(out_dir) / "compare.png", title=title)]
