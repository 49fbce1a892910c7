"""The thesis's chapter-6 claims, each with its measured number and a verdict fixed before the numbers
were seen (``claims``: figure -> [(claim, measured, verdict)])."""

from __future__ import annotations

from typing import Any

import numpy as np

from turni_lab.experiments.chapter6.measures import _key, fmt, per_seed, stat, temporal_std
from turni_lab.experiments.chapter6.plan import HIGH_DAMPING, RHOS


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
