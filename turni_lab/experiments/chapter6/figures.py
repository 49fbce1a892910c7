"""Figs 6.3-6.7 of the thesis, one function each (``fig_6_3`` ... ``fig_6_7``), drawn from the trace files."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from turni_lab.experiments.chapter6.measures import _traces, per_seed
from turni_lab.experiments.chapter6.panels import (
    START_COLORS,
    STYLES,
    bimodal,
    blocks,
    final_det,
    seed_panel,
    time_panel,
)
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
    fig, axes = new_figure(1, 3, width=4.4, height=3.0)
    styles = (
        ("_d0", "none", "red", "-"),
        ("", "0.001", "green", "--"),
        ("_dhigh", f"{HIGH_DAMPING}", "blue", ":"),
    )
    for ax, (name, title) in zip(axes[0], (("bm", "passive"), ("middle", "MIDDLE"), ("farlimit", "FARLIMIT")),
                                 strict=True):  # fmt: skip
        end = 0.0
        for k, (suffix, label, color, ls) in enumerate(styles):
            tr = _traces(t[name + suffix])
            x, det = blocks(tr["det"])
            x = x * int(tr["block"])
            end = x[-1] + x[0]
            final = final_det(tr)
            groups = [(np.ones(final.size, bool), "")]
            if bimodal(final):
                groups = [(final > 0, " ending det > 0"), (final <= 0, " ending det <= 0")]
            for sel, what in groups:
                hose(ax, x, det[sel], label=f"damping {label}{what} ({sel.sum()} seeds)", color=color,
                     hose_color=color, linestyle=ls, mark_x=False)  # fmt: skip
            det0 = np.asarray(tr.get("det0", np.ones(final.size)))
            xs = np.full(final.size, end * (1.04 + 0.045 * k))
            ax.scatter(xs, final, s=5, c=[START_COLORS[bool(d > 0)] for d in det0], zorder=3)
        ax.axvline(end * 1.02, color="grey", linewidth=0.5)
        ax.set_xlim(0, end * 1.16)
        ax.set_title(f"{title}, BACKMODEL", fontsize=8)
        ax.set_xlabel("step (right: per-seed final det; blue/red: initial det > / < 0)", fontsize=6)
        ax.set_ylabel("det W", fontsize=7)
        ax.set_ylim(-1.05, 1.1)
        ax.legend(fontsize=5)
    return save(
        fig, figs / "fig6_4.png", "Fig. 6.4: det W for damping none / low / high (hoses: ±std per basin)"
    )


def fig_6_5(t: dict[str, dict[str, Any]], rows: list[dict[str, Any]], figs: Path) -> Path:
    fig, axes = new_figure(1, 3, width=4.0, height=3.0)
    for ax, (key, label) in zip(axes[0], (("det_mean", "det W"), ("active_fraction", "active fraction"),
                                          ("abs_forward_mean", "|forward speed|")), strict=True):  # fmt: skip
        runs = np.stack([per_seed(rows, t[f"rho{rho}"], key) for rho in RHOS], axis=1)
        hose(ax, np.array(RHOS), runs, label=f"{label} (mean, ±std band)", band_label="±std over seeds")
        det0 = per_seed(rows, t[f"rho{RHOS[0]}"], "det0") if _has(rows, "det0") else np.ones(runs.shape[0])
        for j, rho in enumerate(RHOS):  # every seed, coloured by its initial det's sign
            ax.scatter(np.full(runs.shape[0], rho), runs[:, j], s=4, zorder=3,
                       c=[START_COLORS[bool(d > 0)] for d in det0])  # fmt: skip
        ax.set_xscale("log")
        ax.set_xlabel("threshold rho", fontsize=7)
        ax.set_ylabel(label, fontsize=7)
        ax.set_title(f"{label} (points: seeds, blue/red initial det > / < 0)", fontsize=7)
        ax.legend(fontsize=5)
    return save(fig, figs / "fig6_5.png", "Fig. 6.5: FARLIMIT (k 10) for thresholds rho (second-half means)")


def fig_6_6(t: dict[str, dict[str, Any]], figs: Path) -> Path:
    fig, axes = new_figure(3, 2, width=4.4, height=3.0)
    for j, (name, beta) in enumerate((("faradapt", 0.01), ("faradapt_fast", 0.1))):
        tr = _traces(t[name])
        time_panel(axes[0, j], tr, f"FARADAPT beta {beta}: model and speed")
        x, thr = blocks(tr["threshold"])
        ax = axes[1, j]
        color, ls, label = STYLES["threshold"]
        hose(ax, x * int(tr["block"]), thr, label=f"{label} (mean)", color=color, hose_color=color,
             linestyle=ls, mark_x=False, band_label="±std over seeds")  # fmt: skip
        x, sh = blocks(tr["shift_norm"])
        color, ls, label = STYLES["shift_norm"]
        ax.plot(x * int(tr["block"]), sh.mean(axis=0), color=color, linestyle=ls, linewidth=0.8,
                label=f"{label} (mean)")  # fmt: skip
        ax.set_title(f"threshold adaptation (eq. 6.13), beta {beta}", fontsize=8)
        ax.set_xlabel("step", fontsize=7)
        ax.set_ylabel("rho_t, |v|", fontsize=7)
        ax.legend(fontsize=6)
        seed_panel(axes[2, j], tr, f"FARADAPT beta {beta}")
    return save(fig, figs / "fig6_6.png", "Fig. 6.6: FARADAPT, slow and fast threshold adaptation")


def fig_6_7(t: dict[str, dict[str, Any]], figs: Path) -> Path:
    fig, axes = new_figure(2, 2, width=4.4, height=3.0)
    for j, (name, title) in enumerate((("faradapt", "Turni"), ("faradapt_straight", "Straight"))):
        tr = _traces(t[name])
        time_panel(axes[0, j], tr, f"FARADAPT, {title} controller", speeds=("forward", "turn"))
        seed_panel(axes[1, j], tr, f"FARADAPT, {title}")
    return save(
        fig, figs / "fig6_7.png", "Fig. 6.7: full behaviour for FARADAPT, Turni and Straight controllers"
    )


def _has(rows: list[dict[str, Any]], key: str) -> bool:
    return bool(rows) and all(key in r for r in rows)
