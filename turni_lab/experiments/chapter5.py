"""Chapter 5 (§5.3) as runnable experiments: Figs 5.2-5.4 as PNGs and ``report.md``.

Square with 10 noisy training samples in [-1.5, 1.5] and 20 validation samples on [-2, 2] (§5.3.1),
BACKMODELFULLBP with gamma = 0.5, PROPSELECTION m (§5.1), terminated by GL_0.05^10 (Figs 5.2, 5.3) or
by a fixed validation-error threshold of 0.15 (Fig 5.4). Besides: PROPSELECTION on Encoder and
4-Parity, and virtual inputs as queries (§5.2) on 4-Parity (nearest pattern) and on Square (the
teacher answers), for the §5.3 statements that report no figure. Resumable in ``OUT/runs``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from turni_lab.experiments import plotting as pl
from turni_lab.experiments.report import Claim, mean_of, runs_matrix, select, success

FULL = "backmodel-fullbp"
SQUARE = {"setting": "active", "learner": FULL, "gamma": 0.5, "init": 0.1, "order": "propselection"}


def grids(quick: bool) -> dict[str, Any]:
    if quick:
        return {
            "m": [0.1, 1.0],
            "eta": [0.03, 0.1],
            "cap": 2000,
            "enc_cap": 1500,
            "par_cap": 1600,
            "q_cap": 800,
        }
    return {
        "m": [0.05, 0.1, 0.2, 0.3, 0.5, 0.7, 1.0],
        "eta": [0.01, 0.03, 0.1, 0.3],
        "cap": 30000,
        "enc_cap": 22000,
        "par_cap": 32000,
        "q_cap": 16000,
    }


# (label, query fields) of the §5.2 strategies on a fixed dataset
QUERIES: list[tuple[str, dict[str, Any]]] = [
    ("UNEQUAL, nearest", {"strategy": "unequal", "rule": "nearest"}),
    ("UNEQUAL, nearest-other", {"strategy": "unequal", "rule": "nearest-other"}),
    ("UNEQUAL, Boltzmann 1", {"strategy": "unequal", "rule": "boltzmann", "theta": 1.0}),
    # FAR's rho on the distance between the answered and the current pattern (§5.2.2): +-1 patterns are
    # 2 apart at the least (one bit), so rho = 2.5 uses only answers that differ in two or more bits
    # (rho < 2 would filter nothing: FAR would equal UNEQUAL with nearest-other)
    ("FAR rho=2.5", {"strategy": "far", "rule": "nearest-other", "rho": 2.5}),
    ("FARLIMIT rho=2.5 k=3", {"strategy": "farlimit", "rule": "nearest-other", "rho": 2.5, "limit": 3}),
]
SQUARE_QUERIES: list[tuple[str, dict[str, Any]]] = [
    ("FAR rho=0.1", {"strategy": "far", "rho": 0.1, "continuous": True}),
    ("FARLIMIT rho=0.1 k=3", {"strategy": "farlimit", "rho": 0.1, "limit": 3, "continuous": True}),
    ("MIDDLE alpha=0.5", {"strategy": "middle", "alpha": 0.5, "continuous": True}),
]


def plan(quick: bool, seeds: int) -> list[dict[str, Any]]:
    from turni_lab.experiments.sweeps import grid, resolve

    g = grids(quick)
    s = [seeds]
    tasks = []
    for stop in ("threshold", "gl"):
        tasks += grid(
            "square",
            {
                **{k: [v] for k, v in SQUARE.items()},
                "stop": [stop],
                "eta": g["eta"],
                "m": g["m"],
                "cap": [g["cap"]],
                "seeds": s,
            },
        )
    for task, fixed, cap in (
        ("encoder", {"n": 10, "hidden": 5, "hidden_layers": 1, "eta": 0.1}, g["enc_cap"]),
        ("parity", {"n": 4, "eta": 0.2}, g["par_cap"]),
    ):
        base = {**fixed, "learner": FULL, "init": 0.1, "cap": cap, "seeds": seeds}
        tasks.append(resolve(task, {**base, "order": "sampled"}))
        tasks += [resolve(task, {**base, "order": "propselection", "m": m}) for m in (0.1, 0.3)]
    base = {
        "n": 4,
        "eta": 0.2,
        "learner": FULL,
        "init": 0.1,
        "order": "sampled",
        "cap": g["q_cap"],
        "seeds": seeds,
    }
    tasks += [resolve("parity", base)] + [resolve("parity", {**base, **q}) for _, q in QUERIES]
    sq = {**SQUARE, "order": "sampled", "stop": "threshold", "eta": 0.1, "cap": g["cap"] // 4, "seeds": seeds}
    tasks += [resolve("square", sq)] + [resolve("square", {**sq, **q}) for _, q in SQUARE_QUERIES]
    return tasks


def figures(out: Path, rows: list[dict[str, Any]], quick: bool) -> list[tuple[str, str]]:
    g = grids(quick)
    prop = select(rows, task="square", order="propselection", cap=g["cap"])
    gl, thr = select(prop, stop="gl"), select(prop, stop="threshold")
    made = []

    def heat(ax, rows_, value, label, title) -> None:  # noqa: ANN001
        z = np.array(
            [[np.nanmean(runs_matrix(rows_, "m", [m], value=value, eta=e)) for m in g["m"]] for e in g["eta"]]
        )
        pl.surface(ax, g["m"], g["eta"], z, "PROPSELECTION m", "learning rate", label)
        ax.set_title(title, fontsize=8)

    fig, ax = pl.new_figure(1, 2, 4.6)
    heat(ax[0, 0], gl, "test_error", "mean test set error", "GL_0.05^10: test error")
    heat(ax[0, 1], gl, "epochs", "epochs", "GL_0.05^10: epochs")
    made.append(
        (
            pl.save(fig, out / "fig5_2.png", "Fig 5.2: BACKMODELFULLBP, PROPSELECTION m, GL").name,
            "learning rate x m -> mean test error and epochs, GL_0.05^10",
        )
    )

    eta = 0.1
    fig, ax = pl.new_figure(1, 2, 4.2)
    for j, (value, label) in enumerate((("test_error", "mean test set error"), ("epochs", "epochs"))):
        pl.hose(ax[0, j], g["m"], runs_matrix(gl, "m", g["m"], value=value, eta=eta))
        ax[0, j].set(xlabel="PROPSELECTION m", ylabel=label, title=f"eta = {eta}, GL_0.05^10")
    made.append(
        (
            pl.save(fig, out / "fig5_3.png", "Fig 5.3: PROPSELECTION m, GL").name,
            f"m -> mean test error and epochs at eta {eta}, GL_0.05^10",
        )
    )

    fig, ax = pl.new_figure(1, 2, 4.6)
    heat(ax[0, 0], thr, "epochs", "epochs", "threshold 0.15: epochs")
    low = [e for e in g["eta"] if e <= 0.1]
    runs = np.concatenate([runs_matrix(thr, "m", g["m"], value="epochs", eta=e) for e in low], axis=0)
    pl.hose(ax[0, 1], g["m"], runs)
    ax[0, 1].set(xlabel="PROPSELECTION m", ylabel="epochs", title=f"low learning rates {low}")
    made.append(
        (
            pl.save(fig, out / "fig5_4.png", "Fig 5.4: PROPSELECTION m, threshold termination").name,
            "learning rate x m -> epochs; m -> epochs for low learning rates (threshold 0.15)",
        )
    )
    return made


def _se(rows: list[dict[str, Any]], value: str, m_a: float, m_b: float) -> float:
    """Standard error of the difference of the means of ``value`` between m = m_a and m = m_b."""
    a = [float(r[value]) for r in select(rows, m=m_a)]
    b = [float(r[value]) for r in select(rows, m=m_b)]
    if len(a) < 2 or len(b) < 2:
        return float("nan")
    return float(np.sqrt(np.var(a, ddof=1) / len(a) + np.var(b, ddof=1) / len(b)))


def claims(rows: list[dict[str, Any]], g: dict[str, Any]) -> list[Claim]:
    prop = select(rows, task="square", order="propselection", cap=g["cap"])
    gl, thr = select(prop, stop="gl"), select(prop, stop="threshold")
    ms, etas = g["m"], g["eta"]
    small, out = min(ms), []
    ep = {m: np.mean([mean_of(gl, "epochs", m=m, eta=e) for e in etas]) for m in ms}
    te = {m: np.mean([mean_of(gl, "test_error", m=m, eta=e) for e in etas]) for m in ms}
    best_m = min((m for m in ms if m < 1), key=lambda m: ep[m])
    out.append(
        Claim(
            "5.3.1, Figs 5.2/5.3",
            "with GL termination active learning (m < 1) decreases the learning time significantly",
            f"mean epochs over eta: m=1: {ep[1.0]:.0f}, best m={best_m}: "
            f"{ep[best_m]:.0f}, m={small}: {ep[small]:.0f}",
            ep[best_m] < 0.8 * ep[1.0],
            "rule: best m < 1 at least 20% fewer epochs than m = 1",
        )
    )
    out.append(
        Claim(
            "5.3.1, Figs 5.2/5.3",
            "... but increases the mean test set error if m is chosen too small",
            f"mean test error over eta: m=1: {te[1.0]:.3f}, m={small}: {te[small]:.3f} (difference "
            f"{te[small] - te[1.0]:+.3f}, standard error {_se(gl, 'test_error', small, 1.0):.3f})",
            te[small] - te[1.0] > 2 * _se(gl, "test_error", small, 1.0),
            "rule: larger by more than 2 standard errors (runs of all learning rates pooled). GL_0.05^10 "
            "stops most runs within the first ~50-100 epochs, in the plateau before the network bends "
            "(the validation error jumps by > 5% from epoch to epoch with 10-presentation epochs), so the "
            "test errors are those of nearly straight lines",
        )
    )
    ept = {(m, e): mean_of(thr, "epochs", m=m, eta=e) for m in ms for e in etas}
    avg = {m: np.mean([ept[m, e] for e in etas]) for m in ms}
    best_t = min((m for m in ms if m < 1), key=lambda m: avg[m])
    out.append(
        Claim(
            "5.3.1, Fig 5.4",
            "with threshold termination active pattern selection can reduce the training time",
            f"mean epochs over eta: m=1: {avg[1.0]:.0f}, best m={best_t}: {avg[best_t]:.0f}",
            avg[best_t] < avg[1.0],
        )
    )
    out.append(
        Claim(
            "5.3.1, Fig 5.4",
            "if m is chosen too small the training time can even increase",
            f"m={small}: {avg[small]:.0f} epochs vs m=1: {avg[1.0]:.0f} (best m: {avg[best_t]:.0f})",
            avg[small] > avg[1.0],
            "rule: the smallest m needs more epochs than passive learning (m = 1)",
        )
    )
    gain = {e: ept[1.0, e] / max(min(ept[m, e] for m in ms if m < 1), 1.0) for e in etas}
    lo_e = [e for e in etas if e <= 0.03] or etas[:1]
    hi_e = [e for e in etas if e > 0.03] or etas[-1:]
    solv = {e: success(thr, eta=e, m=1.0) for e in etas}
    out.append(
        Claim(
            "5.3.1, Fig 5.4",
            "active pattern selection is especially helpful for low learning rates",
            "epochs(m=1)/epochs(best m<1) by eta: "
            + ", ".join(f"{e}: x{gain[e]:.2f} (m=1 solved {solv[e]:.0%})" for e in etas),
            max(gain[e] for e in lo_e) > max(gain[e] for e in hi_e),
            "runs that never reach the threshold count at the cap, which caps the gain too",
        )
    )
    for task, cap in (("encoder", g["enc_cap"]), ("parity", g["par_cap"])):
        sel = select(rows, task=task, learner=FULL, cap=cap, init=0.1, stop="tolerance")
        passive = [r["presentations"] for r in select(sel, order="sampled", strategy=None)]
        text, better = [], False
        for m in (0.1, 0.3):
            act = [r["presentations"] for r in select(sel, order="propselection", m=m)]
            if not act or not passive:
                continue
            se = np.sqrt(np.var(act) / len(act) + np.var(passive) / len(passive))
            better |= np.mean(act) < np.mean(passive) - 2 * se
            text.append(f"m={m}: {np.mean(act):.0f}")
        out.append(
            Claim(
                "5.3",
                f"PROPSELECTION gives no significant speed-up on {task.capitalize()}",
                f"mean presentations: sampled {np.mean(passive):.0f}; " + ", ".join(text),
                not better,
                "rule: no m is faster than passive by more than 2 standard errors",
            )
        )
    par = select(rows, task="parity", cap=g["q_cap"], order="sampled")
    passive = [r["presentations"] for r in select(par, strategy=None)]
    text, better = [], False
    for label, q in QUERIES:
        act = [r["presentations"] for r in select(par, **q)]
        se = np.sqrt(np.var(act) / len(act) + np.var(passive) / len(passive))
        better |= np.mean(act) < np.mean(passive) - 2 * se
        text.append(
            f"{label}: {np.mean(act):.0f} (queried {np.mean([r['queried'] for r in select(par, **q)]):.0%})"
        )
    out.append(
        Claim(
            "5.3",
            "virtual inputs as queries on a fixed dataset (4-Parity, nearest pattern) did not "
            "improve learning",
            f"mean presentations: passive {np.mean(passive):.0f}; " + "; ".join(text),
            not better,
            "rule: no strategy faster than passive by more than 2 standard errors",
        )
    )
    sq = select(rows, task="square", order="sampled", stop="threshold")
    pas = select(sq, strategy=None)
    text = [
        f"passive: epochs {np.mean([r['epochs'] for r in pas]):.0f}, test MSE "
        f"{np.mean([r['test_error'] for r in pas]):.3f}"
    ]
    for label, q in SQUARE_QUERIES:
        act = select(sq, **q)
        text.append(
            f"{label}: epochs {np.mean([r['epochs'] for r in act]):.0f}, test MSE "
            f"{np.mean([r['test_error'] for r in act]):.3f}"
        )
    out.append(
        Claim(
            "5.2.1/5.2.2",
            "(no claim in the thesis) queries on a continuous environment: the teacher answers x + v",
            "; ".join(text),
            None,
            "measured for chapter 6's use of queries",
        )
    )
    return out


def main(
    out_dir: Path,
    quick: bool = False,
    seeds: int = 25,
    backend: str = "process",
    workers: int | None = None,
    finished_only: bool = False,
) -> Path:
    """Run chapter 5 (resumable), write Figs 5.2-5.4 and OUT/report.md; returns the report's path.

    finished_only: run no sweep, report on the configurations already finished in OUT/runs."""
    from turni_lab.experiments.chapters import measured_with, rows_of, start
    from turni_lab.experiments.report import write_report
    from turni_lab.experiments.sweeps import code_note

    out, seeds = start(out_dir, quick, seeds)
    rows = rows_of(plan(quick, seeds), out, backend, workers, finished_only, "chapter 5")
    for row in rows:  # rows of passive runs have no query fields
        row.setdefault("strategy", None)
    made = figures(out, rows, quick)
    intro = (
        f"{measured_with(seeds, quick)} Square (§5.3.1): 10 evenly spaced "
        "training samples in [-1.5, 1.5] with noise in (-0.15, 0.15), 20 validation and 150 test samples "
        "on [-2, 2], BACKMODELFULLBP, gamma 0.5, init 0.1; an epoch is 10 presentations; the threshold "
        "is on the validation mean squared error. Choices: docs/interpretation/experiments.md."
    )
    intro += code_note(rows)
    return write_report(
        out / "report.md",
        "Chapter 5 (§5.3): active learning with backward modelling",
        intro,
        claims(rows, grids(quick)),
        made,
    )
