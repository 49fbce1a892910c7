"""Chapter 6 of the thesis: Figs 6.3-6.7 reproduced on TurniLinear-v0, with ``report.md``.

``main(out_dir, quick=False, seeds=25)`` runs every configuration the figures need (one task per
configuration over all seeds, on the resumable sweep runner), draws the figures in the thesis's style
(mean line with a ±std hose over seeds) and writes ``report.md``: each figure next to the thesis's
claim, the measured numbers and whether the claim reproduces. ``turni figures --chapter 6`` calls it;
``turni compare`` uses :func:`plot_pairs`.

Measures are second-half averages per seed (agents.summary), then mean ± std over seeds. "det" is
det W (1: W = A, 0: W = W_deg of eq. 6.10). Unless a figure varies it: damping 0.001, alpha 0.1,
rho 0.1, k 10, beta 0.01, eta 0.1, gamma 0.5, white Gaussian noise sigma 0.05, omega 0.1, init 0.1.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from turni_lab.experiments.plotting import hose, new_figure, save

HIGH_DAMPING = 0.01  # "high damping" of Fig. 6.4 (the thesis gives no value): 10x the default 0.001
RHOS = (0.001, 0.01, 0.03, 0.1, 0.3, 1.0)  # Fig. 6.5 (its caption lists 0.001 three times)
SIGMAS = (0.1, 0.2)  # noise levels of the investigation (the default is 0.05; the thesis gives none)
BLOCK = 20  # chapter-6 traces are stored as 20-step block means


# -- plotting ------------------------------------------------------------------------------------------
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


# -- the configurations ----------------------------------------------------------------------------------
def _task(strategy: str, learner: str, runs: Path, seeds: int, steps: int, controller: str = "turni",
          **overrides: Any) -> dict[str, Any]:  # fmt: skip
    """The task of one configuration; overrides name fields of the parameter dataclasses."""
    from agents.compare import make_task
    from agents.controllers import ControllerParams
    from agents.params import ModelParams, WorldParams
    from agents.strategies import StrategyParams

    parts = []
    for cls in (StrategyParams, ModelParams, WorldParams, ControllerParams):
        names = set(cls.__dataclass_fields__)
        parts.append(cls(**{k: v for k, v in overrides.items() if k in names}))
    unknown = set(overrides) - {n for p in parts for n in p.__dataclass_fields__}
    assert not unknown, f"unknown overrides {unknown}"
    label = f"{strategy}/{learner}" + ("" if controller == "turni" else f" {controller}")
    label += "".join(f" {k}={v}" for k, v in sorted(overrides.items()))
    task = make_task(
        "TurniLinear-v0", controller, strategy, learner, seeds, steps, *parts, runs / "traces", label
    )
    task["trace_block"] = BLOCK
    return task


def plan(runs: Path, seeds: int, steps: int) -> dict[str, dict[str, Any]]:
    """name -> task of every configuration of the chapter (shared ones appear once)."""
    t = {
        "bp": _task("passive", "backprop", runs, seeds, steps),
        "bm": _task("passive", "backmodel", runs, seeds, steps),
        "middle": _task("middle", "backmodel", runs, seeds, steps),
        "farlimit": _task("farlimit", "backmodel", runs, seeds, steps),
        "faradapt": _task("faradapt", "backmodel", runs, seeds, steps),
        "faradapt_fast": _task("faradapt", "backmodel", runs, seeds, steps, beta=0.1),
        "faradapt_straight": _task("faradapt", "backmodel", runs, seeds, steps, controller="straight"),
        "bp_straight": _task("passive", "backprop", runs, seeds, steps, controller="straight"),
        "middle_identity": _task("middle", "backmodel", runs, seeds, steps, init="identity"),
        "middle_fullbp": _task("middle", "backmodel-fullbp", runs, seeds, steps),
    }
    for name, strategy in (("bm", "passive"), ("middle", "middle"), ("farlimit", "farlimit")):
        t[f"{name}_d0"] = _task(strategy, "backmodel", runs, seeds, steps, damping=0.0)
        t[f"{name}_dhigh"] = _task(strategy, "backmodel", runs, seeds, steps, damping=HIGH_DAMPING)
        t[f"{name}_coloured"] = _task(strategy, "backmodel", runs, seeds, steps, noise="coloured", tau=10.0)
    for sigma in SIGMAS:
        t[f"middle_s{sigma}"] = _task("middle", "backmodel", runs, seeds, steps, sigma=sigma)
        t[f"farlimit_s{sigma}"] = _task("farlimit", "backmodel", runs, seeds, steps, sigma=sigma)
    for rho in RHOS:
        t[f"rho{rho}"] = (
            t["farlimit"] if rho == 0.1 else _task("farlimit", "backmodel", runs, seeds, steps, rho=rho)
        )
    return t


# -- measures ----------------------------------------------------------------------------------------------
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

    det = load_traces(trace_file(task))["det"]
    return float(np.nanmean(det[det.shape[0] // 2 :].std(axis=0)))


# -- figures -------------------------------------------------------------------------------------------------
def _traces(task: dict[str, Any]) -> dict[str, np.ndarray]:
    from agents.compare import load_traces, trace_file

    return load_traces(trace_file(task))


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


# -- claims ------------------------------------------------------------------------------------------------
def _verdict(ok: bool) -> str:
    return "reproduces" if ok else "**does not reproduce**"


def _gt(a: float, b: float, margin: float = 0.05) -> str:
    """Verdict of 'a > b': reproduces if by more than ``margin`` (relative), marginal if by less."""
    if not a > b:
        return "**does not reproduce**"
    return "reproduces" if a - b > margin * max(abs(a), abs(b)) else "marginal (difference < 5 %)"


def _both(*verdicts: str) -> str:
    """The weakest of several verdicts."""
    for word in ("**does not reproduce**", "marginal (difference < 5 %)"):
        if word in verdicts:
            return word
    return "reproduces"


def claims(t: dict[str, dict[str, Any]], rows: list[dict[str, Any]]) -> dict[str, list[tuple[str, str, str]]]:
    """figure -> [(thesis claim, measured, verdict)]; every test is fixed before looking at numbers."""
    m = lambda name, key: stat(rows, t[name], key)[0]  # noqa: E731
    f = lambda name, key, digits=3: fmt(rows, t[name], key, digits)  # noqa: E731
    out: dict[str, list[tuple[str, str, str]]] = {}
    noise_fwd = 0.05 / np.sqrt(2) * np.sqrt(2 / np.pi)  # E|(xi1 + xi2) / 2| for white noise, sigma 0.05
    c = []
    c.append(
        (
            "passive BACKPROP: 'extremely small determinant' (test: |det| < 0.05)",
            f"|det| {f('bp', 'abs_det_mean')}",
            _verdict(m("bp", "abs_det_mean") < 0.05),
        )
    )
    c.append(
        (
            f"passive: 'the forward-speed is zero' (test: |fwd| within 1.5x the noise's {noise_fwd:.3f})",
            f"|fwd| BACKPROP {f('bp', 'abs_forward_mean')}, BACKMODEL {f('bm', 'abs_forward_mean')}",
            _verdict(max(m("bp", "abs_forward_mean"), m("bm", "abs_forward_mean")) < 1.5 * noise_fwd),
        )
    )
    c.append(
        (
            "passive BACKMODEL 'already does a better job' than BACKPROP (test: larger |det|)",
            f"|det| {f('bm', 'abs_det_mean')} vs {f('bp', 'abs_det_mean')}",
            _verdict(m("bm", "abs_det_mean") > m("bp", "abs_det_mean")),
        )
    )
    c.append(
        (
            "MIDDLE: 'determinant is high' (test: det > 0.5)",
            f"det {f('middle', 'det_mean')}; "
            f"seeds with det > 0.5: {int(np.sum(per_seed(rows, t['middle'], 'det_mean') > 0.5))} of "
            f"{per_seed(rows, t['middle'], 'det_mean').size}",
            _verdict(m("middle", "det_mean") > 0.5),
        )
    )
    c.append(
        (
            "MIDDLE: 'the robot is mainly going forward/backward' (test: |fwd| > |turn|)",
            f"|fwd| {f('middle', 'abs_forward_mean')}, |turn| {f('middle', 'abs_turn_mean')}",
            _verdict(m("middle", "abs_forward_mean") > m("middle", "abs_turn_mean")),
        )
    )
    c.append(
        (
            "FARLIMIT: 'active learning is only activated for a short time' (test: active fraction < 0.5, "
            "mean active period <= k = 10)",
            f"active {f('farlimit', 'active_fraction')}, period {f('farlimit', 'mean_active_run', 1)} steps",
            _verdict(m("farlimit", "active_fraction") < 0.5 and m("farlimit", "mean_active_run") <= 10),
        )
    )
    c.append(("FARLIMIT: behaviour 'closer to the passive case' than MIDDLE, 'representation still good' "
              "(test: |fwd| below MIDDLE's, det > 0.5)", f"|fwd| {f('farlimit', 'abs_forward_mean')}, "
              f"det {f('farlimit', 'det_mean')}",
              _verdict(m("farlimit", "abs_forward_mean") < m("middle", "abs_forward_mean")
                       and m("farlimit", "det_mean") > 0.5)))  # fmt: skip
    out["6.3"] = c
    c = []
    signs = {d: per_seed(rows, t[n], "det_mean") for d, n in (("none", "bm_d0"), ("0.001", "bm"))}
    c.append(("passive BACKMODEL, no and low damping: 'one [instance] with positive and one with negative "
              "determinant' (test: both signs among the seeds, for both dampings)",
              "; ".join(f"damping {d}: {int(np.sum(v > 0))} positive, {int(np.sum(v < 0))} negative"
                        for d, v in signs.items()),
              _verdict(all(np.any(v > 0) and np.any(v < 0) for v in signs.values()))))  # fmt: skip
    c.append(
        (
            "passive: 'in the case of low damping the determinant is smaller' (test: |det| 0.001 < none)",
            f"|det| none {f('bm_d0', 'abs_det_mean')}, 0.001 {f('bm', 'abs_det_mean')}",
            _verdict(m("bm", "abs_det_mean") < m("bm_d0", "abs_det_mean")),
        )
    )
    c.append(
        (
            "passive: 'if the damping is too high the model degenerates completely' "
            f"(damping {HIGH_DAMPING}; "
            "test: |det| < 0.05)",
            f"|det| {f('bm_dhigh', 'abs_det_mean')}",
            _verdict(m("bm_dhigh", "abs_det_mean") < 0.05),
        )
    )
    c.append(
        (
            "active: 'perfect models for no damping' (test: det > 0.9 for MIDDLE and FARLIMIT)",
            f"MIDDLE {f('middle_d0', 'det_mean')}, FARLIMIT {f('farlimit_d0', 'det_mean')}",
            _verdict(min(m("middle_d0", "det_mean"), m("farlimit_d0", "det_mean")) > 0.9),
        )
    )
    c.append(
        (
            "active: 'reasonable models even for high damping' (test: det > 0.3)",
            f"MIDDLE {f('middle_dhigh', 'det_mean')}, FARLIMIT {f('farlimit_dhigh', 'det_mean')}",
            _verdict(min(m("middle_dhigh", "det_mean"), m("farlimit_dhigh", "det_mean")) > 0.3),
        )
    )
    tm, tf = temporal_std(t["middle"]), temporal_std(t["farlimit"])
    c.append(
        (
            "'MIDDLE performs more constantly than FARLIMIT' (test: smaller std of det over time)",
            f"std over time of det: MIDDLE {tm:.3f}, FARLIMIT {tf:.3f}",
            _verdict(tm < tf),
        )
    )
    out["6.4"] = c
    c = []
    lo, hi = t[f"rho{RHOS[0]}"], t[f"rho{RHOS[-1]}"]
    c.append(
        (
            f"'for a low threshold the behaviour is similar to MIDDLE' (rho {RHOS[0]}; test: active "
            "fraction > 0.5 and |fwd| within 50 % of MIDDLE's)",
            f"active {fmt(rows, lo, 'active_fraction')}, |fwd| {fmt(rows, lo, 'abs_forward_mean')} "
            f"(MIDDLE {f('middle', 'abs_forward_mean')})",
            _verdict(
                stat(rows, lo, "active_fraction")[0] > 0.5
                and abs(stat(rows, lo, "abs_forward_mean")[0] / m("middle", "abs_forward_mean") - 1) < 0.5
            ),
        )
    )
    c.append(
        (
            f"'if the threshold is chosen too high, active learning will almost never be activated' "
            f"(rho {RHOS[-1]}; test: active fraction < 0.02)",
            f"active {fmt(rows, hi, 'active_fraction')}, det {fmt(rows, hi, 'det_mean')}",
            _verdict(stat(rows, hi, "active_fraction")[0] < 0.02),
        )
    )
    out["6.5"] = c
    c = []
    slow, fast = t["faradapt"], t["faradapt_fast"]
    c.append(
        (
            "'the choice of the adaptation rate is fairly uncritical' (test: det differs by < 0.1)",
            f"det beta 0.01: {fmt(rows, slow, 'det_mean')}, beta 0.1: {fmt(rows, fast, 'det_mean')}",
            _verdict(abs(stat(rows, slow, "det_mean")[0] - stat(rows, fast, "det_mean")[0]) < 0.1),
        )
    )

    def per_k(task: dict[str, Any]) -> float:  # active periods per 1000 steps
        return (
            1000 * stat(rows, task, "active_fraction")[0] / max(stat(rows, task, "mean_active_run")[0], 1e-9)
        )

    c.append(("'slow adaptation implies possibly long active learning phases, whereas fast adaptation "
              "guarantees frequent switching' (test: longer periods for beta 0.01, more periods per 1000 "
              "steps for beta 0.1)", f"period {fmt(rows, slow, 'mean_active_run', 2)} vs "
              f"{fmt(rows, fast, 'mean_active_run', 2)} steps; {per_k(slow):.0f} vs {per_k(fast):.0f} "
              "periods "
              "per 1000 steps",
              _both(_gt(stat(rows, slow, "mean_active_run")[0], stat(rows, fast, "mean_active_run")[0]),
                    _gt(per_k(fast), per_k(slow)))))  # fmt: skip
    out["6.6"] = c
    c = []
    W = np.array([r["W"] for r in rows if r["task_key"] == _key(t["bp_straight"])])
    wdeg = 0.5 * np.ones((2, 2))
    err = float(np.abs(W.mean(axis=0) - wdeg).max()) if W.size else float("nan")
    c.append(
        (
            "Straight controller, passive: W 'will converge to W_deg = 1/2 (1 1; 1 1)' (eq. 6.14; "
            "BACKPROP; test: max |mean W - W_deg| < 0.1)",
            f"mean W = {np.array2string(W.mean(axis=0), precision=3)}, max deviation {err:.3f}, det "
            f"{f('bp_straight', 'det_mean')}",
            _verdict(err < 0.1),
        )
    )
    c.append(
        (
            "'the evolving effects are analogue' (test: FARADAPT keeps det > 0.5 with both controllers, "
            "behaviour stays the controller's: |turn| > |fwd| for Turni, |fwd| > |turn| for Straight)",
            f"Turni: det {f('faradapt', 'det_mean')}, |fwd| {f('faradapt', 'abs_forward_mean')}, |turn| "
            f"{f('faradapt', 'abs_turn_mean')}; Straight: det {f('faradapt_straight', 'det_mean')}, |fwd| "
            f"{f('faradapt_straight', 'abs_forward_mean')}, |turn| {f('faradapt_straight', 'abs_turn_mean')}",
            _verdict(
                min(m("faradapt", "det_mean"), m("faradapt_straight", "det_mean")) > 0.5
                and m("faradapt", "abs_turn_mean") > m("faradapt", "abs_forward_mean")
                and m("faradapt_straight", "abs_forward_mean") > m("faradapt_straight", "abs_turn_mean")
            ),
        )
    )
    out["6.7"] = c
    return out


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


def split_rows(t: dict[str, dict[str, Any]], rows: list[dict[str, Any]], sign0: np.ndarray) -> list[str]:
    """Markdown rows: measures of each active configuration over positive- and negative-start seeds."""
    names = {"middle": "MIDDLE", "farlimit": "FARLIMIT", "faradapt": "FARADAPT beta 0.01",
             "faradapt_fast": "FARADAPT beta 0.1", "middle_d0": "MIDDLE, no damping",
             "farlimit_d0": "FARLIMIT, no damping", "middle_dhigh": f"MIDDLE, damping {HIGH_DAMPING}",
             "farlimit_dhigh": f"FARLIMIT, damping {HIGH_DAMPING}",
             "rho0.001": "FARLIMIT rho 0.001"}  # fmt: skip
    out = []
    for name, label in names.items():
        cells = []
        for key in ("det_mean", "active_fraction", "abs_forward_mean"):
            v = per_seed(rows, t[name], key)
            pos, neg = v[sign0[: v.size] > 0], v[sign0[: v.size] < 0]
            cells.append((np.mean(pos) if pos.size else np.nan, np.mean(neg) if neg.size else np.nan))
        (dp, dn), (ap, an), (fp, fn) = cells
        out.append(f"| {label} | {dp:.3f} | {dn:.3f} | {ap:.2f} / {an:.2f} | {fp:.3f} / {fn:.3f} |")
    return out


def investigations(t: dict[str, dict[str, Any]], rows: list[dict[str, Any]], seeds: int) -> list[str]:
    f = lambda name, key: fmt(rows, t[name], key)  # noqa: E731
    det = per_seed(rows, t["middle"], "det_mean")
    sign0 = initial_det_signs(det.size)
    low = det < 0.5
    lines = [
        "### MIDDLE from tabula rasa is bimodal",
        "",
        f"Per seed, MIDDLE's second-half det is bimodal: {int(np.sum(~low))} of {det.size} seeds reach "
        f"{np.mean(det[~low]) if np.any(~low) else float('nan'):.2f}, {int(np.sum(low))} stay at "
        f"{np.mean(det[low]) if np.any(low) else float('nan'):.2f}. Of the low seeds, "
        f"{int(np.sum(sign0[low] < 0))} started from a random W with det < 0; of the high seeds "
        f"{int(np.sum(sign0[~low] > 0))} started with det > 0. Backward modelling raises the model's "
        "response "
        "in the direction it already has (§4.3.1, 'response increase'), so a wheel whose initial weight is "
        "negative gets a more negative one; MIDDLE's command is then ~ y_{t-1} + v_t, which overshoots with "
        "alternating sign (a period-2 oscillation of that wheel at the motor limit) and keeps the model "
        "there. Started from the correct model (--init identity) MIDDLE gives det "
        f"{f('middle_identity', 'det_mean')} with |fwd| {f('middle_identity', 'abs_forward_mean')}; "
        f"BACKMODELFULLBP (the variant §4.5.3 recommends) gives det {f('middle_fullbp', 'det_mean')} "
        f"(BACKMODEL: {f('middle', 'det_mean')}). The thesis does not say how its weights were "
        "initialised; a non-negative initialisation would avoid the bad branch. This is reported, not "
        "tuned away.",
        "",
        "The same split, for every active configuration: seeds whose initial W has det > 0 (positive "
        "start) against det < 0 (negative start). Mean over those seeds.",
        "",
        "| configuration | det, positive start | det, negative start | active, pos. / neg. "
        "| \\|fwd\\|, pos. / neg. |",
        "|---|---|---|---|---|",
        *split_rows(t, rows, sign0),
        "",
        *faradapt_note(rows, t, sign0),
        "### Noise colour",
        "",
        "The thesis uses 'white or coloured noise' without saying which figure used which. With coloured "
        "noise (first-order low-pass, tau = 10 steps, same variance):",
        "",
        "| configuration | det white | det coloured | \\|fwd\\| white | \\|fwd\\| coloured "
        "| active white | active coloured |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, label in (("bm", "passive BACKMODEL"), ("middle", "MIDDLE"), ("farlimit", "FARLIMIT")):
        lines.append(f"| {label} | {f(name, 'det_mean')} | {f(name + '_coloured', 'det_mean')} | "
                     f"{f(name, 'abs_forward_mean')} | {f(name + '_coloured', 'abs_forward_mean')} | "
                     f"{f(name, 'active_fraction')} | "
                     f"{f(name + '_coloured', 'active_fraction')} |")  # fmt: skip
    lines += [
        "",
        "### Noise level",
        "",
        "The thesis gives no noise level (default here sigma = 0.05). Larger noise means larger modelling "
        "errors, hence larger shifts (eq. 6.11):",
        "",
        "| configuration | det | \\|fwd\\| | \\|turn\\| | active |",
        "|---|---|---|---|---|",
    ]
    for strategy in ("middle", "farlimit"):
        for name, sigma in ((strategy, 0.05), *((f"{strategy}_s{x}", x) for x in SIGMAS)):
            lines.append(f"| {strategy.upper()}, sigma {sigma} | {f(name, 'det_mean')} | "
                         f"{f(name, 'abs_forward_mean')} | {f(name, 'abs_turn_mean')} | "
                         f"{f(name, 'active_fraction')} |")  # fmt: skip
    lines.append("")
    return lines


def headline(t: dict[str, dict[str, Any]], rows: list[dict[str, Any]]) -> list[str]:
    """The one-paragraph summary of what does not reproduce and why."""
    sign0 = initial_det_signs(per_seed(rows, t["middle"], "det_mean").size)

    def split(name: str, key: str) -> str:
        v = per_seed(rows, t[name], key)
        pos, neg = v[sign0[: v.size] > 0], v[sign0[: v.size] < 0]
        return f"{pos.mean() if pos.size else np.nan:.2f} / {neg.mean() if neg.size else np.nan:.2f}"

    failing = [
        claim.split(" (test:")[0] for c in claims(t, rows).values() for claim, _, v in c if v != "reproduces"
    ]
    return [
        "What does not (fully) reproduce: " + "; ".join(failing) + ". "
        "The common factor is that MIDDLE and FARLIMIT are bimodal over seeds from a tabula-rasa start: "
        "seeds whose random initial W has det < 0 end in a wrong-signed model. Positive / negative start: "
        f"MIDDLE det {split('middle', 'det_mean')}, |fwd| {split('middle', 'abs_forward_mean')}, |turn| "
        f"{split('middle', 'abs_turn_mean')}; FARLIMIT det {split('farlimit', 'det_mean')}, active fraction "
        f"{split('farlimit', 'active_fraction')}; no damping: MIDDLE det {split('middle_d0', 'det_mean')}, "
        f"FARLIMIT det {split('farlimit_d0', 'det_mean')}; FARADAPT det {split('faradapt', 'det_mean')}. "
        f"The noise level matters: with sigma {SIGMAS[-1]} instead of 0.05 (the thesis gives none) MIDDLE "
        f"has det {fmt(rows, t[f'middle_s{SIGMAS[-1]}'], 'det_mean')} and FARLIMIT "
        f"{fmt(rows, t[f'farlimit_s{SIGMAS[-1]}'], 'det_mean')} over all seeds. "
        "Details, noise colour and level, the BACKMODEL variant: Investigations.",
        "",
    ]


def faradapt_note(rows: list[dict[str, Any]], t: dict[str, dict[str, Any]], sign0: np.ndarray) -> list[str]:
    """A note on FARADAPT's two seed groups (an exception to the bimodality if they end alike)."""
    v = per_seed(rows, t["faradapt"], "det_mean")
    pos, neg = v[sign0[: v.size] > 0], v[sign0[: v.size] < 0]
    if not (pos.size and neg.size) or abs(pos.mean() - neg.mean()) >= 0.1:
        return []
    return [
        f"FARADAPT is the exception: its negative-start seeds end as its positive-start ones (det "
        f"{neg.mean():.2f} vs {pos.mean():.2f}). A likely reason is the one §6.2.1 gives for the adaptive "
        "threshold: the persistently large shifts of a wrong-signed model raise rho_t (eq. 6.13) until "
        "active learning switches off, and the passive steps let the error-driven learning correct the sign.",
        "",
    ]


def _cell(text: str) -> str:
    """Text for a markdown table cell: pipes escaped, one line."""
    return " ".join(text.replace("|", "\\|").split())


def sb3_section(out: Path) -> list[str]:
    """The SB3 comparison (issue 6, experiments.rl_compare) if it was run into ``out/sb3``, else how to."""
    rl = out / "sb3" / "rl_compare.md"
    if rl.exists():
        return ["", rl.read_text()]
    how = f"`turni figures --chapter 6 --sb3 --out {out}`"
    return ["", "## The strategies against PPO curiosity and random actions", "",
            f"Not run for this report: {how} adds it here (~6 min per env).", ""]  # fmt: skip


def write_report(out: Path, t: dict[str, dict[str, Any]], rows: list[dict[str, Any]],
                 figures: dict[str, Path], seeds: int, steps: int, quick: bool,
                 wall: float) -> Path:  # fmt: skip
    found = claims(t, rows)
    n_ok = sum(v == "reproduces" for c in found.values() for _, _, v in c)
    n_all = sum(len(c) for c in found.values())
    lines = [
        "# Chapter 6 reproduced: active learning in the sensorimotor loop (TurniLinear-v0)",
        "",
        f"{seeds} seeds x {steps} steps per configuration"
        f"{' (quick run: numbers are rough)' if quick else ''}; "
        f"{len({_key(v) for v in t.values()})} configurations ({wall:.0f} s in this invocation; finished "
        "configurations in runs/ are reused). Measures are second-half "
        "averages per seed, then mean ± std over seeds; det = det W (1: W = A, 0: W = W_deg). Defaults "
        "unless a figure varies them: damping 0.001, alpha 0.1, rho 0.1, k 10 (pause 1), beta 0.01 "
        "(rho_0 = rho), "
        "eta 0.1, gamma 0.5, white Gaussian noise sigma 0.05, Turni controller omega 0.1 rad/step, "
        f"tabula rasa init 0.1 (uniform). High damping = {HIGH_DAMPING}. "
        "Choices: docs/interpretation/loop.md.",
        "",
        f"**{n_ok} of {n_all} claims reproduce.** Each test below was fixed before the numbers were seen "
        "(one later change made a verdict stricter: 'marginal' for differences under 5 %). One reading was "
        "decided by a claim: FARLIMIT's pause after k active steps is one step, because with 'disabled until "
        "the shift drops' the Fig. 6.5 text (low threshold ~ MIDDLE) cannot hold (measured active fraction "
        "0.002 at rho 0.001); docs/interpretation/loop.md, 'FARLIMIT'.",
        "",
        *headline(t, rows),
    ]
    captions = {
        "6.3": "Model and behaviour of Turni: passive BACKPROP / BACKMODEL, MIDDLE, FARLIMIT",
        "6.4": "det W for damping none / 0.001 / high (passive, MIDDLE, FARLIMIT)",
        "6.5": "FARLIMIT for different thresholds rho",
        "6.6": "FARADAPT, slow (beta 0.01) and fast (beta 0.1) adaptation, with the threshold",
        "6.7": "FARADAPT with the Turni and the Straight controller",
    }
    for fig, items in found.items():
        image = figures[fig].relative_to(out)
        lines += [f"## Fig. {fig}: {captions[fig]}", "", f"![Fig. {fig}]({image})", "",
                  "| thesis claim | measured | verdict |", "|---|---|---|"]  # fmt: skip
        lines += [f"| {_cell(claim)} | {_cell(measured)} | {verdict} |" for claim, measured, verdict in items]
        lines.append("")
    lines += ["## Investigations", ""] + investigations(t, rows, seeds)
    lines += sb3_section(out)
    path = out / "report.md"
    path.write_text("\n".join(lines) + "\n")
    return path


def main(out_dir: Path, quick: bool = False, seeds: int = 25, backend: str = "process",
         workers: int | None = None, sb3: bool = False) -> Path:  # fmt: skip
    """Run every chapter-6 configuration, draw Figs 6.3-6.7 and write ``out_dir/report.md`` (returned).

    sb3: also run the comparison with PPO curiosity and random actions (experiments.rl_compare, the rl
    extra) into ``out_dir/sb3``; its report becomes the last section (a finished one is reused).
    """
    import time

    from agents.compare import run_pair
    from turni_lab.experiments.runner import run_tasks

    os.environ.setdefault("MPLBACKEND", "Agg")
    out = Path(out_dir)
    steps = 4000 if quick else 20000
    seeds = min(seeds, 5) if quick else seeds
    runs = out / "runs"
    t = plan(runs, seeds, steps)
    unique = list({_key(task): task for task in t.values()}.values())
    start = time.perf_counter()
    rows = run_tasks(
        run_pair, unique, runs, backend=backend, workers=workers, desc="chapter 6 configurations"
    )
    wall = time.perf_counter() - start
    figs = out / "figures"
    figures = {"6.3": fig_6_3(t, figs), "6.4": fig_6_4(t, figs), "6.5": fig_6_5(t, rows, figs),
               "6.6": fig_6_6(t, figs), "6.7": fig_6_7(t, figs)}  # fmt: skip
    if sb3:
        from turni_lab.experiments import rl_compare

        rl_compare.main(out / "sb3", quick=quick, seeds=min(seeds, 5))
    return write_report(out, t, rows, figures, seeds, steps, quick, wall)


if __name__ == "__main__":  # pragma: no cover
    import sys

    print(main(Path(sys.argv[1] if len(sys.argv) > 1 else "runs/chapter6"), quick="--quick" in sys.argv))
