"""Shared drawing of loop traces: block means, the det/speed time panel with the per-seed split, one
representative seed's trace, and the ``turni compare`` figure.

Issue 9's rules for every figure that averages over seeds: the per-seed final det is drawn as a strip
beside the time course, coloured by the sign of the seed's initial det; when a set is bimodal (some
seeds end with det > 0.5, some with det < 0: the sign split), det is drawn as one hose per basin, never
as one ±std band across both. One line style per quantity in every figure: :data:`STYLES`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from turni_lab.experiments.plotting import finish, hose, pyplot, save

# one style per quantity, in every chapter-6 and compare figure: (colour, line style, label)
STYLES: dict[str, tuple[str, Any, str]] = {
    "det": ("black", "-", "det W"),
    "forward": ("red", "--", "forward speed"),
    "turn": ("blue", ":", "turning speed"),
    "threshold": ("green", "-.", "threshold rho_t"),
    "shift_norm": ("grey", "-", "|v|"),
}
WRONG_COLOR = "purple"  # det hose of the seeds that end wrong-signed
START_COLORS = {True: "tab:blue", False: "tab:red"}  # strip points: initial det > 0 / < 0
GOOD_DET = 0.5


def blocks(a: np.ndarray, points: int = 400) -> tuple[np.ndarray, np.ndarray]:
    """(S, n) per-step values -> block centres (T,) and block means (n, T), T <= points."""
    a = np.asarray(a, dtype=np.float64)
    b = max(1, a.shape[0] // points)
    n = a.shape[0] // b
    means = a[: n * b].reshape(n, b, -1).mean(axis=1)
    return (np.arange(n) + 0.5) * b, means.T


def final_det(traces: dict[str, np.ndarray]) -> np.ndarray:
    """(seeds,) second-half mean of det per seed (the summaries' det_mean, from the stored trace)."""
    det = np.asarray(traces["det"], dtype=np.float64)
    return det[det.shape[0] // 2 :].mean(axis=0)


def bimodal(final: np.ndarray) -> bool:
    """The sign split as a gap test: seeds of both signs, and the two groups' means further apart than
    twice the sum of their stds (a set centred on 0 with one spread is not split)."""
    final = final[np.isfinite(final)]
    pos, neg = final[final > 0.0], final[final <= 0.0]
    if not (pos.size and neg.size):
        return False
    return bool(pos.mean() - neg.mean() > 2.0 * (pos.std() + neg.std()))


def representative_seed(traces: dict[str, np.ndarray]) -> int:
    """The stated rule: the median seed (by final det) of the larger basin (final det > 0 or <= 0)."""
    final = final_det(traces)
    good = final > 0.0
    group = np.where(good if good.sum() >= (~good).sum() else ~good)[0]
    order = group[np.argsort(final[group], kind="stable")]
    return int(order[(len(order) - 1) // 2])


def time_panel(
    ax: Any, traces: dict[str, np.ndarray], title: str, speeds: tuple[str, ...] = ("forward",)
) -> None:
    """det and |speed| over time (mean line, ±std band over seeds), det split per basin when bimodal,
    and a strip of the per-seed final det beside the time course (colour: sign of the initial det)."""
    scale = int(traces.get("block", 1))
    x, det = blocks(traces["det"])
    x = x * scale
    final = final_det(traces)
    n = final.size
    if bimodal(final):
        good = final > 0.0
        for sel, color, name in ((good, STYLES["det"][0], "det > 0"), (~good, WRONG_COLOR, "det <= 0")):
            hose(ax, x, det[sel], label=f"det W, {sel.sum()} seeds ending {name}", color=color,
                 hose_color=color, mark_x=False, band_label="±std (per basin)")  # fmt: skip
    else:
        hose(ax, x, det, label="det W", color="black", mark_x=False, band_label=f"±std over {n} seeds")
    for key in speeds:
        if key not in traces:  # a body without wheel speeds (agents.world: Gymnasium envs)
            continue
        color, ls, label = STYLES[key]
        _, sp = blocks(traces.get(f"abs_{key}", np.abs(traces[key])))
        hose(ax, x, sp, label=f"|{label}|", color=color, hose_color=color, linestyle=ls, mark_x=False)
    end = x[-1] + x[0]
    det0 = np.asarray(traces.get("det0", np.ones(n)))
    xs = end * (1.04 + 0.1 * (np.arange(n) % 7) / 7)
    ax.axvline(end * 1.02, color="grey", linewidth=0.5)
    for positive in (True, False):
        sel = (det0 > 0) == positive
        if sel.any():
            ax.scatter(xs[sel], final[sel], s=6, color=START_COLORS[positive], zorder=3,
                       label=f"final det per seed, initial det {'>' if positive else '<'} 0")  # fmt: skip
    ax.set_xlim(0, end * 1.16)
    ax.set_title(title, fontsize=8)
    ax.set_xlabel("step (right of the line: per-seed second-half det)", fontsize=7)
    ax.set_ylabel("det W, |speed|", fontsize=7)
    ax.set_ylim(-1.05, 1.15)
    ax.tick_params(labelsize=6)
    ax.legend(fontsize=5, loc="lower left")


def seed_panel(ax: Any, traces: dict[str, np.ndarray], title: str, steps: int = 2000) -> int:
    """One representative seed (:func:`representative_seed`) over the last ``steps`` stored raw steps:
    det, signed forward and turning speed, the active flag, and the threshold where there is one.
    Returns the seed's index."""
    r = representative_seed(traces)
    w = traces["window_det"][-steps:, r]
    t0 = int(traces["det"].shape[0] * int(traces.get("block", 1))) - w.shape[0]
    t = t0 + np.arange(w.shape[0])
    active = traces["window_active"][-steps:, r].astype(bool)
    ax.fill_between(t, -1.05, 1.05, where=active, color="orange", alpha=0.3, linewidth=0, label="active")
    for key in ("det", "forward", "turn", "threshold"):
        if f"window_{key}" not in traces:  # no wheel speeds on this body
            continue
        v = traces[f"window_{key}"][-steps:, r]
        if key == "threshold" and not np.isfinite(v).any():
            continue
        color, ls, label = STYLES[key]
        ax.plot(t, v, color=color, linestyle=ls, linewidth=0.8 if key != "det" else 1.2, label=label)
    ax.set_title(f"{title}: seed {int(traces['seeds'][r])} (median of the larger basin)", fontsize=8)
    ax.set_xlabel("step", fontsize=7)
    ax.set_ylabel("det W, speed, rho_t", fontsize=7)
    ax.set_ylim(-1.05, 1.15)
    ax.tick_params(labelsize=6)
    ax.legend(fontsize=5, loc="lower left")
    return r


def overview_panel(ax: Any, labels: list[str], traces: list[dict[str, np.ndarray]]) -> None:
    """Every pair side by side: each seed's final det (second-half mean) as a dot, coloured by the sign
    of its initial det, the median as a bar, the line det = 0.5 (a good model) and det = 0."""
    for i, tr in enumerate(traces):
        final = final_det(tr)
        n = final.size
        det0 = np.asarray(tr.get("det0", np.ones(n)))
        xs = i + 0.3 * ((np.arange(n) % 9) / 8 - 0.5)  # a fixed spread, no random jitter
        for positive in (True, False):
            sel = (det0 > 0) == positive
            if sel.any():
                label = (
                    f"a seed, initial det {'>' if positive else '<'} 0" if i == 0 or not sel.all() else None
                )
                ax.scatter(xs[sel], final[sel], s=9, color=START_COLORS[positive], zorder=3, label=label)
        ax.hlines(np.nanmedian(final), i - 0.25, i + 0.25, color="black", linewidth=1.5,
                  label="median over seeds" if i == 0 else None)  # fmt: skip
    ax.axhline(GOOD_DET, color="green", linestyle="--", linewidth=0.8, label=f"det = {GOOD_DET} (good model)")
    ax.axhline(0.0, color="grey", linewidth=0.6)
    ax.set_xticks(range(len(labels)), labels, rotation=25, ha="right", fontsize=7)
    ax.set_xlim(-0.6, len(labels) - 0.4)
    ax.set_ylim(-1.05, 1.15)
    ax.set_ylabel("final det W per seed", fontsize=7)
    ax.set_title("every strategy/learner pair: each seed's det W over the second half of its run", fontsize=8)
    ax.tick_params(axis="y", labelsize=6)
    handles, names = ax.get_legend_handles_labels()
    unique = dict(zip(names, handles, strict=True))
    ax.legend(unique.values(), unique.keys(), fontsize=6, loc="upper left", bbox_to_anchor=(1.0, 1.0))


def pairs_figure(entries: list[dict[str, Any]], title: str = "") -> Any:
    """The ``turni compare`` figure (None without trace files): an overview of every pair's final det per
    seed, side by side; then one row per pair: det and |speeds| over seeds with the per-seed strip, and
    the representative seed's last 2,000 steps."""
    from agents.compare import load_traces

    entries = [e for e in entries if e.get("traces") and Path(e["traces"]).exists()]
    if not entries:
        return None
    traces = [load_traces(e["traces"]) for e in entries]
    plt = pyplot()
    n = len(entries)
    fig = plt.figure(figsize=(10.0, 3.4 + 2.8 * n))
    grid = fig.add_gridspec(n + 1, 2, height_ratios=[1.25] + [1.0] * n)
    overview_panel(fig.add_subplot(grid[0, :]), [e["label"] for e in entries], traces)
    for row, (e, tr) in enumerate(zip(entries, traces, strict=True), start=1):
        head = f"{e['label']}: det {e['det_mean']:.2f}±{e['det_std']:.2f}"
        if "det_good" in e:
            head += f", {e['det_good']}/{e['seeds']} seeds det > {GOOD_DET}"
        time_panel(fig.add_subplot(grid[row, 0]), tr, head, speeds=("forward", "turn"))
        seed_panel(fig.add_subplot(grid[row, 1]), tr, e["label"])
    return finish(fig, title)


def plot_pairs(entries: list[dict[str, Any]], out_dir: str | Path, title: str = "") -> list[Path]:
    """:func:`pairs_figure` as ``out_dir/compare.png``; returns the PNG paths (none without traces)."""
    fig = pairs_figure(entries, title)
    return [] if fig is None else [save(fig, Path(out_dir) / "compare.png")]
