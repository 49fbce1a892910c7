"""Shared figure helpers in the thesis's style: a black mean line in a blue ±std hose, cyan dotted
vertical lines at the parameter values that were simulated (captions of Figs 4.11, 4.15, 5.2); the
suptitle kept clear of the panels (:func:`finish`), and :func:`text_overlaps`, the check that no two
texts of a figure overlap (tests render each figure with it).

matplotlib is imported lazily and always with the Agg backend (no display needed).
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

HOSE_COLOR = "tab:blue"
MARK_COLOR = "c"
# Line styles of the thesis's comparison figures (captions of Figs 4.18 and 4.19).
RULE_STYLES: dict[str, dict[str, Any]] = {
    "backprop": {"color": "black", "linestyle": "-"},
    "backmodelgiant": {"color": "red", "linestyle": "--"},
    "backmodel": {"color": "blue", "linestyle": "-."},
    "backmodel-nobp": {"color": "purple", "linestyle": ":"},
    "backmodel-fullbp": {"color": "green", "linestyle": (0, (3, 1, 1, 1, 1, 1))},
    "backmodelsim": {"color": "orange", "linestyle": ":"},
    "backmodel-query": {"color": "teal", "linestyle": "--"},
}


def pyplot():
    """matplotlib.pyplot with the Agg backend (imported on first use)."""
    os.environ.setdefault("MPLBACKEND", "Agg")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def hose(
    ax: Any,
    x: Sequence[float] | np.ndarray,
    runs: np.ndarray,
    label: str | None = None,
    color: str = "black",
    hose_color: str | None = None,
    linestyle: Any = "-",
    mark_x: bool = True,
    band_label: str | None = None,
) -> Any:
    """Mean over seeds as a line with a ±std hose around it.

    x: (T,) parameter values; runs: (n_seeds, T) one measured value per seed and x (NaN ignored).
    mark_x: cyan dotted vertical lines at the simulated x values, as in the thesis.
    band_label: legend entry of the ±std band (e.g. "±std over 25 seeds"). Returns the line.
    """
    x = np.asarray(x, dtype=float)
    runs = np.asarray(runs, dtype=float)
    if runs.ndim == 1:
        runs = runs[None, :]
    if runs.ndim != 2 or runs.shape[1] != x.shape[0]:
        raise ValueError(f"runs must have shape (n_seeds, {x.shape[0]}), got {runs.shape}")
    if runs.shape[0] == 0:  # nothing measured (yet): an empty line
        runs = np.full((1, x.shape[0]), np.nan)
    finite = np.where(np.isfinite(runs), runs, np.nan)
    with warnings.catch_warnings():  # all-NaN columns give NaN, which is what is plotted
        warnings.simplefilter("ignore", RuntimeWarning)
        mean, std = np.nanmean(finite, axis=0), np.nanstd(finite, axis=0)
    if mark_x:
        for xv in x:
            ax.axvline(xv, color=MARK_COLOR, linestyle=":", linewidth=0.6, zorder=0)
    ax.fill_between(
        x, mean - std, mean + std, color=hose_color or HOSE_COLOR, alpha=0.25, linewidth=0, label=band_label
    )
    (line,) = ax.plot(x, mean, color=color, linestyle=linestyle, label=label, linewidth=1.5)
    return line


def surface(
    ax: Any,
    x: np.ndarray,
    y: np.ndarray,
    z: np.ndarray,
    xlabel: str,
    ylabel: str,
    zlabel: str,
    log_x: bool = False,
) -> Any:
    """A 'left diagram' of the thesis (parameter - parameter - measure) as a filled contour map.

    x: (nx,), y: (ny,), z: (ny, nx) mean measure. The thesis draws 3-D surfaces; a heat map with the
    values written in each cell shows the same numbers more readably. Returns the image.
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    z = np.asarray(z, dtype=float)
    if z.shape != (y.size, x.size):
        raise ValueError(f"z must have shape ({y.size}, {x.size}), got {z.shape}")
    image = ax.imshow(
        z, origin="lower", aspect="auto", cmap="viridis_r", extent=(-0.5, x.size - 0.5, -0.5, y.size - 0.5)
    )
    ax.set_xticks(range(x.size), [f"{v:g}" for v in x])
    ax.set_yticks(range(y.size), [f"{v:g}" for v in y])
    finite = z[np.isfinite(z)]
    lo, hi = (finite.min(), finite.max()) if finite.size else (0.0, 1.0)
    for i in range(y.size):
        for j in range(x.size):
            if np.isfinite(z[i, j]):
                bright = (z[i, j] - lo) <= 0.5 * (hi - lo)  # viridis_r: low values are bright
                text = f"{z[i, j]:.0f}" if abs(z[i, j]) >= 100 else f"{z[i, j]:.3g}"
                ax.text(
                    j, i, text, ha="center", va="center", fontsize=6, color="black" if bright else "white"
                )
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.figure.colorbar(image, ax=ax, label=zlabel)
    return image


def log_x(ax: Any, values: Sequence[float]) -> None:
    """A logarithmic x axis ticked at exactly the simulated values."""
    ax.set_xscale("log")
    ax.set_xticks(list(values), [f"{v:g}" for v in values])
    ax.minorticks_off()


def new_figure(rows: int = 1, cols: int = 1, width: float = 4.0, height: float = 3.2):
    """A figure with a grid of axes (always a 2-D array of axes) in the thesis's small-panel size."""
    plt = pyplot()
    fig, axes = plt.subplots(rows, cols, figsize=(width * cols, height * rows), squeeze=False)
    return fig, axes


def finish(fig: Any, title: str | None = None) -> Any:
    """The figure's title (a suptitle) and a tight layout that keeps the panels below it (matplotlib's
    ``tight_layout`` alone ignores the suptitle and draws the first row's titles over it)."""
    if title is None and fig._suptitle is not None:  # finished before: keep its title clear again
        title = fig._suptitle.get_text()
    fig.tight_layout()
    if title:
        text = fig.suptitle(title, fontsize=9)
        renderer = fig.canvas.get_renderer()
        height = text.get_window_extent(renderer).height / fig.bbox.height
        fig.tight_layout(rect=(0.0, 0.0, 1.0, 1.0 - 1.6 * height))
    return fig


def text_boxes(fig: Any) -> list[tuple[str, Any]]:
    """Every drawn, non-empty text of a figure (the suptitle and figure texts, each panel's titles, axis
    labels, the tick labels matplotlib draws, offset texts, annotations, legend entries and titles) with
    its rendered extent in pixels (Agg renderer)."""
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    texts = list(fig.texts)
    for legend in fig.legends:
        texts += [*legend.get_texts(), legend.get_title()]
    for ax in fig.axes:
        if not ax.get_visible():
            continue
        texts += [ax.title, ax._left_title, ax._right_title, *ax.texts]  # matplotlib's three title slots
        for axis in (ax.xaxis, ax.yaxis):
            texts += [axis.label, axis.get_offset_text()]
            for tick in axis._update_ticks():  # the ticks it draws (in view), not its stale spares
                texts += [tick.label1, tick.label2]
        legend = ax.get_legend()
        if legend is not None:
            texts += [*legend.get_texts(), legend.get_title()]
    out = []
    for text in texts:
        if text.get_visible() and str(text.get_text()).strip():
            box = text.get_window_extent(renderer)
            if box.width > 0 and box.height > 0:
                out.append((str(text.get_text()), box))
    return out


def text_overlaps(fig: Any, tolerance: float = 1.0) -> list[tuple[str, str]]:
    """The pairs of texts of ``fig`` whose rendered boxes overlap by more than ``tolerance`` pixels in
    both directions (tick labels crowding each other, a legend over a title, a suptitle over a panel's
    title). Empty means a reader can read every text. For tests: ``assert not text_overlaps(fig)``."""
    boxes = text_boxes(fig)
    pairs = []
    for i, (text_a, a) in enumerate(boxes):
        for text_b, b in boxes[i + 1 :]:
            dx = min(a.x1, b.x1) - max(a.x0, b.x0)
            dy = min(a.y1, b.y1) - max(a.y0, b.y0)
            if dx > tolerance and dy > tolerance:
                pairs.append((text_a, text_b))
    return pairs


def save(fig: Any, path: str | Path, title: str | None = None) -> Path:
    """Save a figure as PNG (150 dpi) after :func:`finish`, close it and return the path."""
    finish(fig, title)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    from agents.storage import atomic_write

    with atomic_write(path) as fh:  # a killed run leaves no half-written PNG
        fig.savefig(fh, dpi=150, format=path.suffix.lstrip(".") or "png")
    pyplot().close(fig)
    return path
