"""Figs 6.3-6.7 of the thesis, one function each (``fig_6_3`` ... ``fig_6_7``), drawn from the trace files."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from turni_lab.experiments.chapter6.measures import _traces, per_seed
from turni_lab.experiments.chapter6.panels import blocks, time_panel
from turni_lab.experiments.chapter6.plan import HIGH_DAMPING, RHOS
from turni_lab.experiments.plotting import hose, new_figure, save


def fig_6_3(t: dict[str, dict[str, Any]], figs: Path) -> Path:
    fig, axes = new_figure(2, 2, width=4.4, height=3.0)
    titles = {"bp": "passive, BACKPROP", "bm": "passive, BACKMODEL",
              "middle": "MIDDLE (alpha 0.1), BACKMODEL",
              "farlimit": "FARLIMIT (k 10, rho 0.1), BACKMODEL"}  # fmt: skip
    for ax, (name, title) in zip(axes.flat, titles.items(), strict=True):
        time_panel(ax, _traces(t[name]), title)
    return save(fig, figs / "fig6_3.png", "Fig. 6.3: model (det W) and behaviour of Turni, damping 0.001")


def fig_6_4(t: dict[str, dict[str, Any]], figs: Path) -> Path:
    fig, axes = new_figure(1, 3, width=4.0, height=3.0)
    styles = (
        ("_d0", "none", "red", "-"),
        ("", "0.001", "green", "--"),
        ("_dhigh", f"{HIGH_DAMPING}", "blue", ":"),
    )
    for ax, (name, title) in zip(axes[0], (("bm", "passive"), ("middle", "MIDDLE"), ("farlimit", "FARLIMIT")),
                                 strict=True):  # fmt: skip
        for suffix, label, color, ls in styles:
            tr = _traces(t[name + suffix])
            x, det = blocks(tr["det"])
            hose(ax, x * int(tr["block"]), det, label=f"damping {label}", color=color, hose_color=color,
                 linestyle=ls, mark_x=False)  # fmt: skip
        ax.set_title(f"{title}, BACKMODEL", fontsize=8)
        ax.set_ylim(-1.05, 1.1)
        ax.legend(fontsize=6)
    return save(fig, figs / "fig6_4.png", "Fig. 6.4: det W for damping none / low / high")


def fig_6_5(t: dict[str, dict[str, Any]], rows: list[dict[str, Any]], figs: Path) -> Path:
    fig, axes = new_figure(1, 3, width=4.0, height=3.0)
    for ax, (key, label) in zip(axes[0], (("det_mean", "det W"), ("active_fraction", "active fraction"),
                                          ("abs_forward_mean", "|forward speed|")), strict=True):  # fmt: skip
        runs = np.stack([per_seed(rows, t[f"rho{rho}"], key) for rho in RHOS], axis=1)
        hose(ax, np.array(RHOS), runs, label=label)
        ax.set_xscale("log")
        ax.set_xlabel("threshold rho", fontsize=7)
        ax.set_title(label, fontsize=8)
    return save(fig, figs / "fig6_5.png", "Fig. 6.5: FARLIMIT (k 10) for thresholds rho (second-half means)")


def fig_6_6(t: dict[str, dict[str, Any]], figs: Path) -> Path:
    fig, axes = new_figure(2, 2, width=4.4, height=3.0)
    for j, (name, beta) in enumerate((("faradapt", 0.01), ("faradapt_fast", 0.1))):
        tr = _traces(t[name])
        time_panel(axes[0, j], tr, f"FARADAPT beta {beta}: model and speed")
        x, thr = blocks(tr["threshold"])
        ax = axes[1, j]
        hose(ax, x * int(tr["block"]), thr, label="threshold rho_t", color="black", mark_x=False)
        x, sh = blocks(tr["shift_norm"])
        ax.plot(x * int(tr["block"]), sh.mean(axis=0), color="green", linewidth=0.8, label="|v| (mean)")
        ax.set_title(f"threshold adaptation (eq. 6.13), beta {beta}", fontsize=8)
        ax.legend(fontsize=6)
    return save(fig, figs / "fig6_6.png", "Fig. 6.6: FARADAPT, slow and fast threshold adaptation")


def fig_6_7(t: dict[str, dict[str, Any]], figs: Path) -> Path:
    fig, axes = new_figure(2, 2, width=4.4, height=3.0)
    for j, (name, title) in enumerate((("faradapt", "Turni"), ("faradapt_straight", "Straight"))):
        tr = _traces(t[name])
        time_panel(axes[0, j], tr, f"FARADAPT, {title} controller", speeds=("forward", "turn"))
        ax = axes[1, j]
        w = tr["window_det"].shape[0]
        steps = np.arange(w)
        ax.plot(steps, tr["window_det"][:, 0], color="black", label="det W")
        ax.plot(steps, tr["window_forward"][:, 0], color="red", linestyle=":", label="forward speed")
        ax.plot(
            steps, tr["window_turn"][:, 0], color="blue", linestyle="--", label="turning speed", linewidth=0.8
        )
        active = tr["window_active"][:, 0].astype(bool)
        ax.fill_between(
            steps, -1.05, 1.05, where=active, color="orange", alpha=0.3, linewidth=0, label="active"
        )
        ax.set_title(f"{title}: the last {w} steps of seed 0", fontsize=8)
        ax.legend(fontsize=5, loc="lower right")
    return save(
        fig, figs / "fig6_7.png", "Fig. 6.7: full behaviour for FARADAPT, Turni and Straight controllers"
    )
