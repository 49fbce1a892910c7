"""The pre-registered grid of issue 20: every remedy of the wrong-signed basin on settings nobody tuned it on.

The grid, the candidates, the measures and the decision rule are written down in
docs/interpretation/loop.md, "The pre-registered grid", and were committed before the grid was run.
In short: a Latin-hypercube sample of ``N_CELLS`` cells of (eta, gamma, sigma, tau, damping, init,
controller) on TurniLinear-v0 (fixed sample seed ``SAMPLE_SEED``) plus ``V0_CELLS`` of the same cells
on Turni-v0 (the pymunk robot, smaller: it runs on the reference path, ~50x slower); in each cell every
candidate of ``CANDIDATES`` on the reporting seeds ``FIRST_SEED`` .. ``FIRST_SEED + seeds - 1`` from a
tabula-rasa start, and the same candidates from the identity start W = I (the control) on the first
``control_seeds`` of them. One runner task per (cell, start), resumable (``turni_lab.experiments.runner``).

Per seed: final det (mean over the last 10 % of the steps), second-half active fraction, |forward|,
|turn|, mean active run, and whether it diverged. ``table`` turns the rows into the per-cell distribution
(quantiles of final det), the wrong-signed fraction (final det < 0), the fraction of seeds with final det
>= 0.8 x the identity-start median of the same candidate and cell, and the character checks.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

SAMPLE_SEED = 20  # the Latin hypercube's own seed (issue 20)
N_CELLS = 40  # TurniLinear-v0 cells
V0_CELLS = 4  # the first V0_CELLS cells again on Turni-v0
FIRST_SEED = 5000  # reporting seeds 5000 .. 5099; never used to tune anything (tuning: 0-99, 1000-1099)
SEEDS, CONTROL_SEEDS, STEPS = 100, 20, 10000
V0_SEEDS, V0_CONTROL_SEEDS, V0_STEPS = 20, 5, 3000
CHUNK = 1000  # steps per loop.run call (only the statistics are kept, not the traces)
# the continuous factors: (low, high, log scale)
RANGES: dict[str, tuple[float, float, bool]] = {
    "eta": (0.03, 0.3, True),
    "gamma": (0.25, 0.8, False),
    "sigma": (0.02, 0.2, True),
    "damping": (0.0, 0.01, False),
    "init": (0.1, 1.0, True),
}
TAUS = (1.0, 10.0)  # white noise, the chapter's coloured noise
CONTROLLERS = ("turni", "straight", "sine")
# the "sine" controller: two wheels with different periods and a phase shift (neither turni nor straight)
SINE: dict[str, Any] = {"amplitude": "1,0.8", "period": "62.83,40", "phase": "0,1"}
# (label, strategy, learner, StrategyParams overrides); "thesis" names the strategy whose character it keeps
CANDIDATES: tuple[tuple[str, str, str, dict[str, Any]], ...] = (
    ("passive/backprop", "passive", "backprop", {}),
    ("passive/backmodel", "passive", "backmodel", {}),
    ("MIDDLE", "middle", "backmodel", {}),
    ("MIDDLE +gate", "middle", "backmodel", {"gate": True}),
    ("MIDDLE query", "middle", "backmodel-query", {}),
    ("FAR", "far", "backmodel", {}),
    ("FAR +gate", "far", "backmodel", {"gate": True}),
    ("FAR query", "far", "backmodel-query", {}),
    ("FARLIMIT", "farlimit", "backmodel", {}),
    ("FARLIMIT +gate", "farlimit", "backmodel", {"gate": True}),
    ("FARLIMIT k30 +gate", "farlimit", "backmodel", {"gate": True, "limit": 30}),
    ("FARLIMIT query", "farlimit", "backmodel-query", {}),
    ("FARLIMIT query +gate", "farlimit", "backmodel-query", {"gate": True}),
    ("FARADAPT", "faradapt", "backmodel", {}),
    ("FARADAPT query", "faradapt", "backmodel-query", {}),
)
THESIS = {"MIDDLE": "middle", "FAR": "far", "FARLIMIT": "farlimit", "FARADAPT": "faradapt"}
WRONG_TARGET, DET_RATIO, DET_SHARE = 0.02, 0.8, 0.95  # the targets per cell
MIDDLE_ACTIVE = 0.95  # MIDDLE keeps its character if active on >= 95 % of the second-half steps
SWITCH_ACTIVE = 0.01  # a switching strategy is erased (passive in effect) below 1 % active steps


def latin_hypercube(n: int, d: int, rng: np.random.Generator) -> np.ndarray:
    """(n, d) points in [0, 1)^d, one in each of the n strata of every dimension (McKay et al. 1979):
    per dimension a random permutation of the strata plus a uniform offset inside each (numpy only; the
    project does not depend on scipy, whose qmc.LatinHypercube is this)."""
    strata = np.stack([rng.permutation(n) for _ in range(d)], axis=1)
    return (strata + rng.uniform(size=(n, d))) / n


def cells() -> list[dict[str, Any]]:
    """The N_CELLS Latin-hypercube cells (seed SAMPLE_SEED): continuous factors on their (log) ranges,
    tau and controller from their strata; values rounded to 4 significant digits."""
    names = list(RANGES)
    u = latin_hypercube(N_CELLS, len(names) + 2, np.random.default_rng(SAMPLE_SEED))
    out = []
    for row in u:
        cell: dict[str, Any] = {}
        for k, name in enumerate(names):
            lo, hi, log = RANGES[name]
            v = (
                math.exp(math.log(lo) + row[k] * (math.log(hi) - math.log(lo)))
                if log
                else lo + row[k] * (hi - lo)
            )
            cell[name] = float(f"{v:.4g}")
        cell["tau"] = TAUS[int(row[len(names)] * len(TAUS))]
        cell["controller"] = CONTROLLERS[int(row[len(names) + 1] * len(CONTROLLERS))]
        out.append(cell)
    return out


def cell_name(i: int, env: str = "TurniLinear-v0") -> str:
    return f"{'v0-' if env == 'Turni-v0' else ''}c{i:02d}"


def tasks(first_seed: int = FIRST_SEED, seeds: int = SEEDS, control_seeds: int = CONTROL_SEEDS,
          steps: int = STEPS, v0: bool = True) -> list[dict[str, Any]]:  # fmt: skip
    """One task per (cell, start): the tabula-rasa task and the identity-start control of each cell;
    the Turni-v0 cells last (smaller sizes, V0_*)."""
    out = []
    for i, cell in enumerate(cells()):
        for start, n in (("tabula rasa", seeds), ("identity", control_seeds)):
            out.append({"cell": cell_name(i), "env": "TurniLinear-v0", "start": start, "seeds": n,
                        "first_seed": int(first_seed), "steps": int(steps), **cell})  # fmt: skip
    if v0:
        for i, cell in enumerate(cells()[:V0_CELLS]):
            for start, n in (("tabula rasa", V0_SEEDS), ("identity", V0_CONTROL_SEEDS)):
                out.append({"cell": cell_name(i, "Turni-v0"), "env": "Turni-v0", "start": start, "seeds": n,
                            "first_seed": int(first_seed), "steps": V0_STEPS, **cell})  # fmt: skip
    return out


def _controller(name: str) -> Any:
    from agents.controllers import ControllerParams, make_controller

    return make_controller(name, ControllerParams(**SINE) if name == "sine" else None)


def run_cell(task: dict[str, Any]) -> list[dict[str, Any]]:
    """Every candidate x seeds of one (cell, start) in one batched loop; one row per (candidate, seed)."""
    from agents.loop import build_loop
    from agents.params import ModelParams, WorldParams
    from agents.strategies import StrategyParams
    from agents.summary import active_runs

    n, first, steps = int(task["seeds"]), int(task["first_seed"]), int(task["steps"])
    labels = [lab for lab, _, _, _ in CANDIDATES for _ in range(n)]
    names = [s for _, s, _, _ in CANDIDATES for _ in range(n)]
    learners = [lr for _, _, lr, _ in CANDIDATES for _ in range(n)]
    params = [StrategyParams(**kw) for _, _, _, kw in CANDIDATES for _ in range(n)]
    seeds = list(range(first, first + n)) * len(CANDIDATES)
    init = "identity" if task["start"] == "identity" else str(task["init"])
    mp = ModelParams(
        init=init, eta=float(task["eta"]), gamma=float(task["gamma"]), damping=float(task["damping"])
    )
    wp = WorldParams(sigma=float(task["sigma"]), tau=float(task["tau"]))
    loop = build_loop(task["env"], _controller(task["controller"]), names, learners, seeds, params, mp, wp)
    det0 = loop.det()
    R, half, tail = len(seeds), steps // 2, max(steps // 10, 1)
    sums = {k: np.zeros(R) for k in ("forward", "turn", "active", "runs")}
    det_tail, finite, done = np.zeros(R), np.ones(R, dtype=bool), 0
    while done < steps:
        c = min(CHUNK, steps - done)
        tr = loop.run(c)
        finite &= np.isfinite(tr.det).all(axis=0) & np.isfinite(tr.shift_norm).all(axis=0)
        lo = max(half - done, 0)  # the second half's rows of this chunk
        if lo < c:
            assert tr.forward is not None and tr.turn is not None, "the grid's worlds have two wheels"
            sums["forward"] += np.abs(tr.forward[lo:]).sum(axis=0)
            sums["turn"] += np.abs(tr.turn[lo:]).sum(axis=0)
            n_runs, n_act = active_runs(tr.active[lo:])
            sums["active"] += n_act
            sums["runs"] += n_runs
        lo = max(steps - tail - done, 0)
        if lo < c:
            det_tail += tr.det[lo:].astype(np.float64).sum(axis=0)
        done += c
    finite &= loop.model.finite()
    n2 = steps - half
    with np.errstate(invalid="ignore", divide="ignore"):
        mean_run = np.where(sums["runs"] > 0, sums["active"] / np.maximum(sums["runs"], 1), 0.0)
    det_final = np.where(finite, det_tail / tail, np.nan)
    return [
        {"candidate": lab, "seed": int(sd), "det0": float(d0), "det_final": float(d),
         "active_fraction": float(a / n2), "mean_active_run": float(mr), "abs_forward": float(fw / n2),
         "abs_turn": float(tu / n2), "diverged": not bool(ok)}
        for lab, sd, d0, d, a, mr, fw, tu, ok in zip(labels, seeds, det0, det_final, sums["active"], mean_run,
                                                       sums["forward"], sums["turn"], finite, strict=True)
    ]  # fmt: skip


def run(
    out_dir: Path, backend: str = "process", workers: int | None = 2, **sizes: Any
) -> list[dict[str, Any]]:
    """Run (or resume) the grid into ``out_dir`` (results.jsonl); returns every row."""
    from turni_lab.experiments.runner import run_tasks

    return run_tasks(run_cell, tasks(**sizes), Path(out_dir), backend=backend, workers=workers,
                     desc="issue-20 grid (cells x starts)")  # fmt: skip


# --- the measures and the decision rule (fixed before the grid was run) --------------------------------


def table(rows: list[dict[str, Any]]) -> dict[str, dict[str, dict[str, float]]]:
    """cell -> candidate -> measures: seeds, wrong (fraction final det < 0, diverged seeds count as
    wrong), q05/q25/median/q75 of final det, ident_median (identity-start median), near (fraction of
    seeds with final det >= DET_RATIO x ident_median), active, forward, turn, run (means)."""
    out: dict[str, dict[str, dict[str, float]]] = {}
    cellz = sorted({r["cell"] for r in rows})
    for c in cellz:
        mine = [r for r in rows if r["cell"] == c]
        out[c] = {}
        for lab, _, _, _ in CANDIDATES:
            tr = [r for r in mine if r["candidate"] == lab and r["start"] == "tabula rasa"]
            idn = [r for r in mine if r["candidate"] == lab and r["start"] == "identity"]
            if not tr:
                continue
            det = np.array([r["det_final"] for r in tr], dtype=np.float64)
            bad = ~np.isfinite(det)
            ident = np.array([r["det_final"] for r in idn], dtype=np.float64)
            ident_median = float(np.nanmedian(ident)) if np.isfinite(ident).any() else float("nan")
            q = np.nanquantile(det, [0.05, 0.25, 0.5, 0.75]) if (~bad).any() else [np.nan] * 4
            near = (
                (det >= DET_RATIO * ident_median) & ~bad
                if math.isfinite(ident_median)
                else np.zeros_like(bad)
            )
            out[c][lab] = {
                "seeds": len(tr), "wrong": float(((det < 0) | bad).mean()), "diverged": float(bad.mean()),
                "q05": float(q[0]), "q25": float(q[1]), "median": float(q[2]), "q75": float(q[3]),
                "ident_median": ident_median, "near": float(near.mean()),
                "active": float(np.mean([r["active_fraction"] for r in tr])),
                "forward": float(np.nanmean([r["abs_forward"] for r in tr])),
                "turn": float(np.nanmean([r["abs_turn"] for r in tr])),
                "run": float(np.mean([r["mean_active_run"] for r in tr])),
            }  # fmt: skip
    return out


def keeps_character(label: str, e: dict[str, float]) -> bool:
    """The pre-registered character check in one cell: MIDDLE mixes on >= MIDDLE_ACTIVE of the steps;
    a switching strategy is active on >= SWITCH_ACTIVE of them (FARLIMIT's limit holds by construction)."""
    if label.startswith("MIDDLE"):
        return e["active"] >= MIDDLE_ACTIVE
    if label.startswith(("FAR", "FARLIMIT", "FARADAPT")):
        return e["active"] >= SWITCH_ACTIVE
    return True


def meets(e: dict[str, float]) -> bool:
    """Both targets in one cell: wrong <= WRONG_TARGET and near >= DET_SHARE."""
    return e["wrong"] <= WRONG_TARGET and e["near"] >= DET_SHARE


def verdicts(tab: dict[str, dict[str, dict[str, float]]]) -> dict[str, dict[str, Any]]:
    """candidate -> cells met, cells whose character holds, worst wrong, worst near, score (the order of
    the decision rule: cells met, then min near, then -max wrong)."""
    out = {}
    for lab, _, _, _ in CANDIDATES:
        es = [tab[c][lab] for c in tab if lab in tab[c]]
        if not es:
            continue
        met = sum(meets(e) for e in es)
        char = sum(keeps_character(lab, e) for e in es)
        worst_wrong, worst_near = max(e["wrong"] for e in es), min(e["near"] for e in es)
        out[lab] = {"cells": len(es), "met": met, "character": char, "worst_wrong": worst_wrong,
                    "worst_near": worst_near, "mean_wrong": float(np.mean([e["wrong"] for e in es])),
                    "score": (met, worst_near, -worst_wrong)}  # fmt: skip
    return out


def family(label: str) -> str | None:
    """The thesis strategy a candidate belongs to (None for the passive baselines)."""
    head = label.split()[0]
    return THESIS.get(head)


def decide(tab: dict[str, dict[str, dict[str, float]]]) -> dict[str, Any]:
    """The decision rule (docs/interpretation/loop.md, "The pre-registered grid"): per thesis strategy the
    best candidate that keeps its character in every cell; the recommendation is the best of those."""
    v = verdicts(tab)
    best: dict[str, str] = {}
    erased: dict[str, list[str]] = {}
    for lab, info in v.items():
        fam = family(lab)
        if fam is None:
            continue
        if info["character"] < info["cells"]:
            erased.setdefault(fam, []).append(lab)
            continue
        if fam not in best or info["score"] > v[best[fam]]["score"]:
            best[fam] = lab
    overall = max(best.values(), key=lambda lab: v[lab]["score"]) if best else None
    return {"verdicts": v, "best": best, "erased": erased, "recommended": overall}


def report_lines(rows: list[dict[str, Any]]) -> list[str]:
    """The grid's report: per candidate the cells where both targets are met, the worst and mean
    wrong-signed fraction, the worst share of seeds near the identity start, character; the decision;
    then per cell the distribution of final det (q05 / median / q95-free quartiles) against the control."""
    tab = table(rows)
    dec = decide(tab)
    v = dec["verdicts"]
    tab = {c: e for c, e in tab.items() if e}  # cells whose tabula-rasa task has finished
    n_lin = sum(1 for c in tab if not c.startswith("v0-"))
    lines = [
        "## The pre-registered grid (issue 20)", "",
        f"{n_lin} TurniLinear-v0 cells (Latin hypercube, seed {SAMPLE_SEED}) and {len(tab) - n_lin} Turni-v0 "
        f"cells; reporting seeds {FIRST_SEED}-{FIRST_SEED + SEEDS - 1} (tabula rasa; Turni-v0 "
        f"{FIRST_SEED}-{FIRST_SEED + V0_SEEDS - 1}), identity-start control on the first {CONTROL_SEEDS} "
        f"({V0_CONTROL_SEEDS} on Turni-v0); {STEPS} steps ({V0_STEPS} on Turni-v0). Final det = mean det "
        "over the last 10 % of the steps. Targets per cell: wrong-signed <= 2 %, final det >= 0.8 x the "
        "identity-start median in >= 95 % of seeds. Decision rule: docs/interpretation/loop.md.", "",
        "| candidate | cells met (of all) | worst wrong | mean wrong | worst share near identity | "
        "character kept (cells) |", "|---|---|---|---|---|---|",
    ]  # fmt: skip
    for lab, info in v.items():
        lines.append(f"| {lab} | {info['met']} / {info['cells']} | {info['worst_wrong']:.2f} | "
                     f"{info['mean_wrong']:.3f} | {info['worst_near']:.2f} | {info['character']} / "
                     f"{info['cells']} |")  # fmt: skip
    rec = dec["recommended"]
    lines += ["", f"Decision (by the pre-registered rule): recommended **{rec}**.", ""]
    for fam, lab in dec["best"].items():
        info = v[lab]
        lines.append(
            f"- {fam.upper()}: best remedy that keeps its character: {lab} (targets met in "
            f"{info['met']} of {info['cells']} cells, worst wrong {info['worst_wrong']:.2f})."
        )
    for fam, labs in dec["erased"].items():
        lines.append(f"- {fam.upper()}: erased by (character lost in some cell): {', '.join(labs)}.")
    lines += ["", "Per cell: final det q05 / q25 / median / q75 (identity-start median) and wrong-signed "
              "fraction, for each candidate:", ""]  # fmt: skip
    cellz = list(tab)
    cellinfo = {cell_name(i): c for i, c in enumerate(cells())}
    lines += ["| cell | setting |", "|---|---|"]
    for c in cellz:
        base = cellinfo.get(c.removeprefix("v0-"), {})
        lines.append(f"| {c} | {', '.join(f'{k} {val}' for k, val in base.items())} |")
    lines.append("")
    for lab, _, _, _ in CANDIDATES:
        head = "| cell | q05 | q25 | median | q75 | identity median | near | wrong | active |"
        lines += [f"**{lab}**", "", head, "|---|---|---|---|---|---|---|---|---|"]
        for c in cellz:
            e = tab[c].get(lab)
            if e is None:
                continue
            keys = ("q05", "q25", "median", "q75", "ident_median", "near", "wrong", "active")
            lines.append(f"| {c} | " + " | ".join(f"{e[k]:.2f}" for k in keys) + " |")
        lines.append("")
    return lines


def main(out_dir: Path, backend: str = "process", workers: int | None = 2) -> Path:
    """Run (or resume) the grid into ``out_dir`` and write ``out_dir/grid.md`` (returned)."""
    import json
    import time

    from agents.storage import write_text

    out = Path(out_dir)
    start = time.perf_counter()
    rows = run(out, backend=backend, workers=workers)
    wall = time.perf_counter() - start
    lines = report_lines(rows)
    lines.insert(2, f"(This invocation: {wall:.0f} s wall time; finished tasks in {out} are reused.)")
    path = out / "grid.md"
    write_text(path, "\n".join(lines) + "\n")
    write_text(out / "grid_table.json", json.dumps(table(rows), indent=1))
    return path


def cli(argv: list[str] | None = None) -> int:
    """``python -m turni_lab.experiments.chapter6.grid OUT [WORKERS]``; ``--help`` says so and runs nothing
    (it used to start the ~35-min grid into a folder named ``--help``)."""
    import argparse

    parser = argparse.ArgumentParser(
        prog="python -m turni_lab.experiments.chapter6.grid",
        description="Run (or resume) the pre-registered grid of issue 20 into OUT and write OUT/grid.md "
        "(~35 min on 2 busy cores; docs/interpretation/loop.md).",
    )
    parser.add_argument("out", metavar="OUT", help="output folder (results.jsonl, grid.md); resumable")
    parser.add_argument("workers", metavar="WORKERS", nargs="?", type=int, default=2,
                        help="worker processes (default 2)")  # fmt: skip
    args = parser.parse_args(argv)
    if args.workers < 1:
        parser.error(f"WORKERS must be an integer >= 1, got {args.workers}")
    print(main(Path(args.out), workers=args.workers))
    return 0


if __name__ == "__main__":
    raise SystemExit(cli())
