"""What a loop does, measured from its trace: the measures of the learnt-controller runs (issue 11).

Per replica, over a window of steps (the regime reached: by default the last quarter of the run):

* ``det``: the world model's det W (1 = the true A = I of eq. 6.2);
* ``loop_gain``, ``c_gain``: the largest singular value of the loop Jacobian L = M G' C and of C
  (from the learnt controller's record; NaN for fixed controllers);
* ``mean_abs_y``: mean |y| over time and both wheels; ``var_y``: the time variance of y, mean of the
  two wheels ("is it doing anything?");
* ``autocorr``: the lag-1 autocorrelation of y over the window (mean of the wheels): near 1 for slow
  behaviour, negative for a command that flips sign every step (jitter);
* behaviour modes from the measured wheel speeds x = (x1, x2) of every step: ``rest`` (both
  |x_i| < ``REST``, twice the default noise sigma), else ``forward``/``backward``
  (|x1 + x2| > |x1 - x2|, by the sign of x1 + x2), else ``turning``; the four fractions add up to 1;
  ``switching`` is the fraction of steps whose mode differs from the previous step's (a robot that
  jitters forward-backward switches every step);
* ``entropy``: the Shannon entropy (bits) of the wheel speeds' distribution on a
  ``HIST_BINS`` x ``HIST_BINS`` grid over [-1.1, 1.1]^2 (0: one cell; log2(100) = 6.64: uniform);
* on Turni-v0: ``coverage``, the fraction of the ``GRID`` x ``GRID`` cells of the arena visited over
  the whole run, and ``contacts``, the number of wall contacts begun (from the env's collision
  callbacks, counted by :class:`agents.world.PhysicalWorld`).

``regime`` classifies the window: ``active`` (mean |y| > 0.3 and var > 0.05, the issue's
non-trivial regime), ``saturated`` (var <= 0.05 and mean |y| >= 0.9: a constant +-1 command),
``dead`` (var <= 0.05 and mean |y| < 0.1: C, h -> 0) and ``quiet`` (anything else).
"""

from __future__ import annotations

from typing import Any

import numpy as np

REST = 0.1  # wheel speed (of max) below which a wheel is at rest: 2 sigma of the default noise
MODE_BLOCK = 1  # steps per behaviour-mode block (1: every step)
HIST_BINS = 10  # bins per wheel of the wheel-speed histogram
GRID = 10  # cells per side of the coverage grid
ACTIVE_Y, ACTIVE_VAR, SATURATED_Y, DEAD_Y = 0.3, 0.05, 0.9, 0.1
MODES = ("forward", "backward", "turning", "rest")
REGIMES = ("active", "saturated", "dead", "quiet")


def wheel_speeds(trace: Any, rows: slice) -> np.ndarray:
    """(S, R, 2) measured wheel speeds x_{t+1} = (forward + turn, forward - turn) of ``rows``."""
    f = np.asarray(trace.forward[rows], dtype=np.float64)
    t = np.asarray(trace.turn[rows], dtype=np.float64)
    return np.stack([f + t, f - t], axis=-1)


def modes(x: np.ndarray, block: int = MODE_BLOCK) -> np.ndarray:
    """(B, R) mode index (into MODES) of each block of ``block`` steps of wheel speeds x (S, R, 2)."""
    n = x.shape[0] // block
    xb = x[: n * block].reshape(n, block, *x.shape[1:]).mean(axis=1)
    fwd, turn = xb[..., 0] + xb[..., 1], xb[..., 0] - xb[..., 1]
    out = np.where(np.abs(fwd) > np.abs(turn), np.where(fwd > 0, 0, 1), 2)
    return np.where(np.abs(xb).max(axis=-1) < REST, 3, out)


def entropy(x: np.ndarray, bins: int = HIST_BINS) -> np.ndarray:
    """(R,) entropy in bits of the wheel speeds x (S, R, 2) on a bins x bins grid over [-1.1, 1.1]^2."""
    edges = np.linspace(-1.1, 1.1, bins + 1)
    i = np.clip(np.searchsorted(edges, x[..., 0], side="right") - 1, 0, bins - 1)
    j = np.clip(np.searchsorted(edges, x[..., 1], side="right") - 1, 0, bins - 1)
    out = np.empty(x.shape[1])
    for r in range(x.shape[1]):
        p = np.bincount(i[:, r] * bins + j[:, r], minlength=bins * bins) / x.shape[0]
        p = p[p > 0]
        out[r] = float(-(p * np.log2(p)).sum())
    return out


def coverage(pose: np.ndarray, arena_size: float, grid: int = GRID) -> np.ndarray:
    """(R,) fraction of the grid x grid cells of the square arena [-L/2, L/2]^2 visited; pose (S, R, 3)."""
    cells = np.clip(((pose[..., :2] / arena_size + 0.5) * grid).astype(np.int64), 0, grid - 1)
    idx = cells[..., 0] * grid + cells[..., 1]
    return np.array([np.unique(idx[:, r]).size / grid**2 for r in range(pose.shape[1])])


def contact_onsets(contact: np.ndarray) -> np.ndarray:
    """(R,) contacts begun in a trace's ``contact`` (S, R) (a step touching after one that did not;
    the first step counts if it touches), as :class:`agents.world.PhysicalWorld` counts them."""
    c = np.asarray(contact, dtype=bool)
    if c.shape[0] == 0:
        return np.zeros(c.shape[1], np.int64)
    return (c[0].astype(np.int64) + (c[1:] & ~c[:-1]).sum(axis=0)).astype(np.int64)


def autocorr(y: np.ndarray) -> np.ndarray:
    """(R,) lag-1 autocorrelation of y (S, R, 2) over time, mean of the wheels (0 for a constant y)."""
    d = y - y.mean(axis=0)
    num = (d[1:] * d[:-1]).sum(axis=0)
    den = (d * d).sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(den > 0, num / np.where(den > 0, den, 1.0), 0.0).mean(axis=1)


def regime(mean_abs_y: np.ndarray, var_y: np.ndarray) -> np.ndarray:
    """(R,) the regime names (see the module docstring)."""
    out = np.full(mean_abs_y.shape, "quiet", dtype=object)
    low = var_y <= ACTIVE_VAR
    out[(mean_abs_y > ACTIVE_Y) & ~low] = "active"
    out[low & (mean_abs_y >= SATURATED_Y)] = "saturated"
    out[low & (mean_abs_y < DEAD_Y)] = "dead"
    return out


def measure(
    trace: Any,
    record: Any = None,
    window: slice | None = None,
    arena_size: float | None = None,
    contacts: np.ndarray | None = None,
) -> dict[str, np.ndarray]:
    """The measures of the module docstring, each (R,), over ``window`` (default: the last quarter).

    record: a :class:`agents.learning.ControllerRecord` (gains), or None; arena_size: the Turni-v0
    arena (coverage from ``trace.pose``); contacts: (R,) wall contacts begun, from the world.
    """
    S, R = trace.steps, trace.replicas
    window = slice(S - S // 4, S) if window is None else window
    y = np.asarray(trace.y[window], dtype=np.float64)
    x = wheel_speeds(trace, window)
    m = modes(x)
    out: dict[str, np.ndarray] = {
        "det": np.asarray(trace.det[window], dtype=np.float64).mean(axis=0),
        "mean_abs_y": np.abs(y).mean(axis=(0, 2)),
        "var_y": y.var(axis=0).mean(axis=1),
        "autocorr": autocorr(y),
    }
    for k, name in enumerate(MODES):
        out[name] = (m == k).mean(axis=0) if m.shape[0] else np.full(R, np.nan)
    out["switching"] = (m[1:] != m[:-1]).mean(axis=0) if m.shape[0] > 1 else np.full(R, np.nan)
    out["entropy"] = entropy(x)
    nan = np.full(R, np.nan)
    if record is not None and len(record.steps):
        start = window.start if window.start is not None else 0
        sel = record.steps >= start
        with np.errstate(invalid="ignore"):
            out["loop_gain"] = np.nanmean(record.loop_gain[sel], axis=0) if sel.any() else nan
            out["c_gain"] = record.c_gain[sel].mean(axis=0) if sel.any() else nan
    else:
        out["loop_gain"], out["c_gain"] = nan, nan
    out["coverage"] = coverage(trace.pose, arena_size) if trace.pose is not None and arena_size else nan
    out["contacts"] = nan if contacts is None else np.asarray(contacts, dtype=np.float64)
    out["regime"] = regime(out["mean_abs_y"], out["var_y"])
    return out
