"""The report's investigations: the split by initial det sign, noise colour and level, the headline."""

from __future__ import annotations

from typing import Any

import numpy as np

from turni_lab.experiments.chapter6.claims import claims
from turni_lab.experiments.chapter6.measures import fmt, initial_det_signs, per_seed
from turni_lab.experiments.chapter6.plan import HIGH_DAMPING, SIGMAS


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
