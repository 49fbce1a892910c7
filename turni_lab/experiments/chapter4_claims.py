"""The claims of §4.6 (and the cost estimate of §4.5.1), each checked against the chapter-4 rows.

Every verdict is a stated rule on measured numbers (written beside it), not a judgement by eye. The
rules are deliberately lenient on size and strict on direction: the thesis gives plots, not numbers.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from turni_lab.experiments.report import Claim, mean_of, select, success

GIANT, BM, FULL, BP = "backmodelgiant", "backmodel", "backmodel-fullbp", "backprop"
TRAINED = 0.05  # Fig 4.20: a run has learned the training interval if its test MSE on |x| <= 1.5 is below


def _f(x: float, digits: int = 0) -> str:
    return "n/a" if not np.isfinite(x) else (f"{x:.{digits}f}" if digits else f"{x:.0f}")


def _min_eta(rows, etas, threshold=0.5, **cond) -> float:  # noqa: ANN001
    """The smallest learning rate with a success rate >= threshold (inf if none)."""
    for eta in sorted(etas):
        if success(rows, eta=eta, **cond) >= threshold:
            return eta
    return float("inf")


def claims(rows: list[dict[str, Any]], square_errors: dict, g: dict[str, Any]) -> list[Claim]:  # noqa: C901
    par = select(rows, task="parity")
    cap, etas, inits = g["cap"], g["eta"], g["init"]
    lo = inits[0]
    out: list[Claim] = []

    # Fig 4.10: BACKPROP needs large eta and init for ordered presentation; less so when sampled
    cap_o, cap_s = g["cap_bp"]
    bp_o_low = success(par, learner=BP, order="ordered", cap=cap_o, init=lo)
    bp_o_best = max(
        success(par, learner=BP, order="ordered", cap=cap_o, init=i, eta=e)
        for i in inits
        for e in g["eta_bp"]
    )
    bp_s_low = success(par, learner=BP, order="sampled", cap=cap_s, init=lo)
    out.append(
        Claim(
            "4.6.2, Fig 4.10",
            "BACKPROP with ordered presentation needs a very large init and learning rate",
            f"success ordered init {lo}: {bp_o_low:.0%} (all eta); best cell {bp_o_best:.0%}",
            bp_o_low <= 0.2 and bp_o_best > bp_o_low,
            "rule: low-init success <= 20% and some large eta/init cell better",
        )
    )
    out.append(
        Claim(
            "4.6.2, Fig 4.10",
            "with sampled presentation the requirements hold but are less significant",
            f"success init {lo}: sampled {bp_s_low:.0%} vs ordered {bp_o_low:.0%}",
            bp_s_low > bp_o_low,
        )
    )

    # Fig 4.11: BACKMODELGIANT, partial shift ratio
    for fig, rule, band in (("Fig 4.11", GIANT, (0.1, 0.7)), ("Fig 4.13", BM, (0.1, 0.9))):
        eta = 0.2 if 0.2 in etas else etas[-1]
        cond = {"learner": rule, "order": "ordered", "init": 0.1, "cap": cap, "eta": eta}
        in_band = [mean_of(par, gamma=gm, **cond) for gm in g["gamma"] if band[0] <= gm <= band[1]]
        at_one = mean_of(par, gamma=1.0, **cond)
        spread = max(in_band) / max(min(in_band), 1.0)
        if rule == GIANT:
            out.append(
                Claim(
                    fig,
                    "learning with virtual inputs (gamma < 1) is significantly faster than "
                    "gamma = 1 (BACKPROP with a double update)",
                    f"mean iterations eta {eta}: gamma in {band}: {_f(min(in_band))}-"
                    f"{_f(max(in_band))}; gamma 1.0: {_f(at_one)}",
                    max(in_band) < at_one,
                )
            )
        else:
            s1 = success(par, gamma=1.0, **cond)
            its = [r["mean_shift_iterations"] for r in select(par, gamma=1.0, **cond)]
            out.append(
                Claim(
                    fig,
                    "BACKMODEL with gamma = 1.0 still succeeds sometimes (one shift step is done anyway)",
                    f"success at gamma 1.0, eta {eta}: {s1:.0%}; mean shift iterations "
                    f"{np.mean(its) if its else float('nan'):.2f}",
                    s1 > 0,
                    "worldmodels checks the stopping criterion eq. 4.7 before the first shift step, so "
                    "gamma = 1 gives v = 0 and BACKMODEL's hidden layers learn nothing; Alg. 3 is a "
                    "repeat-until loop that always takes one shift step",
                )
            )
        out.append(
            Claim(
                fig,
                f"{rule.upper()}: the choice of gamma is uncritical within {band}",
                f"mean iterations within the band vary by x{spread:.2f}",
                spread < 2.0,
                "rule: max/min of the band's means < 2",
            )
        )

    # Fig 4.12: BACKMODELGIANT still has problems with low initialisation
    g_lo = success(par, learner=GIANT, order="ordered", cap=cap, init=lo, gamma=0.5)
    g_01 = success(par, learner=GIANT, order="ordered", cap=cap, init=0.1, gamma=0.5)
    out.append(
        Claim(
            "4.6.2, Fig 4.12",
            "BACKMODELGIANT still has problems with low weight initialisation (ordered)",
            f"success init {lo}: {g_lo:.0%}, init 0.1: {_f(100 * g_01)}%",
            g_lo < g_01,
        )
    )

    # Fig 4.15: comparison at low init
    need = {
        r: _min_eta(par, etas, learner=r, order="ordered", init=lo, cap=cap, gamma=0.5)
        for r in (BP, GIANT, BM, FULL)
    }
    text = ", ".join(f"{r}: {need[r]}" for r in need)
    out.append(
        Claim(
            "4.6.2, Fig 4.15",
            "ordered, init 0.01: BACKPROP needs extremely high learning rates, "
            "BACKMODELGIANT half of that, BACKMODEL solves even at low rates",
            f"smallest eta with >= 50% success: {text}",
            need[BM] <= need[GIANT] <= need[BP] and need[BM] == min(etas) and need[GIANT] < need[BP],
            "inf = no eta of the grid reached 50%",
        )
    )
    spreads: dict[str, float] = {}
    for r in (BP, GIANT):
        means = [mean_of(par, learner=r, order="sampled", init=lo, cap=cap, gamma=0.5, eta=e) for e in etas]
        spreads[r] = max(means) / max(min(means), 1.0)
    out.append(
        Claim(
            "4.6.2, Fig 4.15",
            "sampled: BACKMODELGIANT is very insensitive to the learning rate",
            f"max/min mean iterations over eta: GIANT x{spreads[GIANT]:.2f}, BACKPROP x{spreads[BP]:.2f}",
            spreads[GIANT] < 2.0 and spreads[GIANT] < spreads[BP],
        )
    )

    # Fig 4.16: independence of the initialisation
    mid = [e for e in etas if e >= 0.1]

    def by_init(rule: str, order: str) -> list[float]:
        return [
            float(
                np.mean(
                    [mean_of(par, learner=rule, order=order, init=i, eta=e, cap=cap, gamma=0.5) for e in mid]
                )
            )
            for i in inits
        ]

    bp_by = {o: by_init(BP, o) for o in ("ordered", "sampled")}
    for r in (GIANT, BM, FULL):
        for order in ("ordered", "sampled"):
            means = by_init(r, order)
            ratio = max(means) / max(min(means), 1.0)
            expect = not (r == GIANT and order == "ordered")  # the thesis notes GIANT's ordered difficulty
            out.append(
                Claim(
                    "4.6.2, Fig 4.16",
                    f"{r.upper()} ({order}) is nearly independent of the "
                    "initialisation" + ("" if expect else " (thesis: difficulties with very low init)"),
                    f"mean iterations over init {inits}: {', '.join(_f(m) for m in means)} (x{ratio:.2f}); "
                    f"BACKPROP: {', '.join(_f(m) for m in bp_by[order])}",
                    (ratio < 2.0) if expect else (means[0] > min(means)),
                    "rule: max/min < 2" if expect else "rule: the lowest init is not the best",
                )
            )

    # §4.5.1: cost of the shift loop
    it = [r["mean_shift_iterations"] for r in select(par, learner=GIANT, gamma=0.5, cap=cap)]
    out.append(
        Claim(
            "4.5.1",
            "average case: about 13 shift iterations per pattern for gamma = 0.5 "
            "(twice the optimum log(gamma)/log(0.9) = 6.6)",
            f"BACKMODELGIANT mean shift iterations "
            f"per presentation: {np.mean(it):.1f} (median over runs {np.median(it):.1f})"
            if it
            else "n/a",
            (5 <= np.median(it) <= 26) if it else None,
            "rule: within a factor 2 of 13",
        )
    )

    # Encoder, Figs 4.17-4.19
    enc = select(rows, task="encoder", hidden_layers=3, cap=g["enc_cap"])
    e_etas, e_inits = g["enc_eta"], g["enc_init"]
    low_i = [i for i in e_inits if i <= 0.1]
    high_i = [i for i in e_inits if i >= 0.3]
    bm_low = {e: np.mean([success(enc, learner=BM, eta=e, init=i) for i in low_i]) for e in e_etas}
    bp_low = {e: np.mean([success(enc, learner=BP, eta=e, init=i) for i in low_i]) for e in e_etas}
    gi_low = {e: np.mean([success(enc, learner=GIANT, eta=e, init=i) for i in low_i]) for e in e_etas}
    out.append(
        Claim(
            "4.6.3, Figs 4.17/4.18",
            "3 hidden layers, low init: the over-all algorithms perform very "
            "badly, BACKMODEL succeeds fast for 0.01 <= eta <= 0.6",
            "success by eta "
            + "; ".join(f"{e}: BP {bp_low[e]:.0%} GIANT {gi_low[e]:.0%} BM {bm_low[e]:.0%}" for e in e_etas),
            bool(min(bm_low.values()) >= 0.8 and max(max(bp_low.values()), max(gi_low.values())) <= 0.5),
            "rule: BACKMODEL >= 80% at every eta, BP and GIANT <= 50% at their best eta",
        )
    )
    bp_cells = {(e, i): success(enc, learner=BP, eta=e, init=i) for e in e_etas for i in e_inits}
    good = sorted(k for k, v in bp_cells.items() if v >= 0.5)
    out.append(
        Claim(
            "4.6.3, Fig 4.17",
            "BACKPROP needs a learning rate in a small interval ([0.03, 0.1]) and a high initialisation",
            f"(eta, init) cells with >= 50% success: {good or 'none'}",
            bool(good) and all(0.03 <= e <= 0.1 and i >= 0.3 for e, i in good),
        )
    )
    m_high = {
        r: min(mean_of(enc, learner=r, eta=e, init=i) for e in e_etas for i in high_i)
        for r in (BP, GIANT, BM)
    }
    best = min(m_high.values())
    out.append(
        Claim(
            "4.6.3, Fig 4.18",
            "high init: all algorithms reach nearly the same performance (around eta 0.05)",
            "best mean iterations: " + ", ".join(f"{r} {_f(v)}" for r, v in m_high.items()),
            max(m_high.values()) <= 2 * best,
            "rule: best cells within a factor 2",
        )
    )
    deep = select(rows, task="encoder", cap=g["depth_cap"])
    d = g["depth"]
    bm_d = [mean_of(deep, learner=BM, eta=0.1, hidden_layers=h) for h in d]
    full_d = [mean_of(deep, learner=FULL, eta=0.03, hidden_layers=h) for h in d]
    bp_d = [mean_of(deep, learner=BP, eta=0.03, hidden_layers=h) for h in d]
    out.append(
        Claim(
            "4.6.3, Fig 4.19",
            "layer-wise backward modelling learns deep networks fast, the slow-down "
            "per extra hidden layer is comparably low; BACKPROP is warped by the cap",
            f"mean iterations by depth {d}: BP {', '.join(_f(v) for v in bp_d)}; BM "
            f"{', '.join(_f(v) for v in bm_d)}; FULLBP {', '.join(_f(v) for v in full_d)}",
            min(bm_d[-1], full_d[-1]) < bp_d[-1],
            "rule: at the largest depth a BACKMODEL variant beats BACKPROP",
        )
    )
    one = [mean_of(deep, learner=r, eta=e, hidden_layers=1) for r, e in ((BP, 0.03), (BM, 0.1), (FULL, 0.03))]
    # each rule at its own best learning rate for one hidden layer (init 0.1 and 1.0 pooled)
    best_one = {}
    for r in (BP, BM, FULL):
        by_eta = {e: mean_of(deep, learner=r, eta=e, hidden_layers=1) for e in e_etas}
        by_eta = {e: m for e, m in by_eta.items() if np.isfinite(m)}
        best_one[r] = (
            min(by_eta.items(), key=lambda item: item[1]) if by_eta else (float("nan"), float("nan"))
        )
    out.append(
        Claim(
            "4.6.3",
            "for one hidden layer the improvement through backward modelling is marginal",
            f"1 hidden layer mean iterations at Fig 4.19's learning rates: BP {_f(one[0])}, BM {_f(one[1])}, "
            f"FULLBP {_f(one[2])}; at each rule's best eta: "
            + ", ".join(f"{r} {_f(m)} (eta {e})" for r, (e, m) in best_one.items()),
            min(best_one[BM][1], best_one[FULL][1]) >= 0.5 * best_one[BP][1],
            "rule: at each rule's best learning rate (init 0.1 and 1.0 pooled) the best BACKMODEL variant is "
            "not 2x faster than BACKPROP",
        )
    )

    # Square, Figs 4.20 and 4.21. "BACKPROP, even if trained successfully, differs very much from the target
    # outside the trained area": compared over the runs that learned the training interval (inside MSE <
    # TRAINED; a straight line has ~0.45), all inits pooled, so BACKPROP's failures at low init (straight
    # lines, which extrapolate worst) do not decide the comparison
    trained = {}
    for r in square_errors:
        ins = np.concatenate([v[0] for v in square_errors[r].values()])
        outs = np.concatenate([v[1] for v in square_errors[r].values()])
        ok = ins < TRAINED
        trained[r] = (ins[ok], outs[ok], int(ok.sum()), ins.size)

    def med(a: np.ndarray) -> float:
        return float(np.median(a)) if a.size else float("nan")

    n_text = ", ".join(f"{r} {trained[r][2]}/{trained[r][3]}" for r in trained)
    all_out = {r: med(np.concatenate([v[1] for v in square_errors[r].values()])) for r in square_errors}
    out.append(
        Claim(
            "4.6.4, Fig 4.20",
            "BACKMODELFULLBP extrapolates much better than BACKPROP outside the training interval",
            f"median test MSE on 1.5 < |x| <= 3 over trained runs (inside MSE < {TRAINED}; {n_text}): "
            f"BP {med(trained[BP][1]):.2f}, FULLBP {med(trained[FULL][1]):.2f}; over all runs: "
            f"BP {all_out[BP]:.2f}, FULLBP {all_out[FULL]:.2f}",
            med(trained[FULL][1]) < med(trained[BP][1]),
            "rule: median over the trained runs lower; over all runs BACKPROP's untrained low-init runs "
            "(straight lines) dominate",
        )
    )
    out.append(
        Claim(
            "4.6.4, Fig 4.20",
            "... but tends to be a bit less accurate inside the trained interval",
            f"median test MSE on |x| <= 1.5 over trained runs: BP {med(trained[BP][0]):.4f}, "
            f"FULLBP {med(trained[FULL][0]):.4f}",
            med(trained[FULL][0]) > med(trained[BP][0]),
        )
    )
    sq = select(rows, task="square", setting="noise")
    bp_n = [mean_of(sq, "val_error", learner=BP, init=1.0, noise=n) for n in g["noise"]]
    fb_n = [mean_of(sq, "val_error", learner=FULL, init=1.0, noise=n) for n in g["noise"]]
    diff = max(abs(a - b) for a, b in zip(bp_n, fb_n, strict=True))
    out.append(
        Claim(
            "4.6.4, Fig 4.21",
            "noise is handled by both algorithms in nearly the same way",
            f"validation MSE by noise {g['noise']}: BP {', '.join(f'{v:.3f}' for v in bp_n)}; FULLBP "
            f"{', '.join(f'{v:.3f}' for v in fb_n)}",
            diff < 0.1,
            "rule: curves within 0.1 of each other (init 1.0 for both)",
        )
    )
    return out
