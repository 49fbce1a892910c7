"""The basin map (issue 9): which fraction of tabula-rasa seeds ends in the wrong-signed model, per
strategy, with and without the remedy (``StrategyParams.gate``), around the default setting.

Design: one factor at a time around the default (TurniLinear-v0, Turni controller, white noise sigma
0.05, init 0.1, damping 0.001): sigma in {0.02, 0.05, 0.1, 0.2}, init in {0.01, 0.1, 0.5}, white and
coloured noise, damping {0, 0.001, 0.01}, controller turni and straight: 10 cells (the full factorial,
144 cells x 11 strategies x 100 seeds x 20,000 steps = 3.2e9 agent-steps, is ~1.5 h here, not 5 min).
Each cell is one batched loop of every strategy x ``seeds`` seeds (one runner task, resumable);
the same seed has the same initial model under every strategy. "Wrong-signed" = second-half det < 0.
The gate was fixed on the default cell only (MIDDLE there); every other cell is reported, not retuned.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

DEFAULT: dict[str, Any] = {"sigma": 0.05, "init": "0.1", "noise": "white", "damping": 0.001,
                           "controller": "turni"}  # fmt: skip
FACTORS: dict[str, tuple[Any, ...]] = {
    "sigma": (0.02, 0.05, 0.1, 0.2),
    "init": ("0.01", "0.1", "0.5"),
    "noise": ("white", "coloured"),
    "damping": (0.0, 0.001, 0.01),
    "controller": ("turni", "straight"),
}
# the map's noise colours as the envs' low-pass time constant tau (1 white; 10 the chapter's coloured)
COLOURS: dict[str, float] = {"white": 1.0, "coloured": 10.0}
# (label, strategy, StrategyParams overrides): the thesis's strategies, then the same with the gate
THESIS: tuple[tuple[str, str, dict[str, Any]], ...] = (
    ("MIDDLE a0.1", "middle", {"alpha": 0.1}),
    ("MIDDLE a0.3", "middle", {"alpha": 0.3}),
    ("FAR", "far", {}),
    ("FARLIMIT", "farlimit", {}),
    ("FARADAPT b0.01", "faradapt", {"beta": 0.01}),
    ("FARADAPT b0.1", "faradapt", {"beta": 0.1}),
)
GATED = tuple((f"{lab} +gate", s, {**kw, "gate": True}) for lab, s, kw in THESIS if s != "faradapt")
# (gated FARADAPT is FARADAPT (tested), so it has no +gate entry)
STRATEGIES: tuple[tuple[str, str, dict[str, Any]], ...] = (("passive", "passive", {}),) + THESIS + GATED


def cells() -> list[dict[str, Any]]:
    """The default cell and every one-factor change of it (each a dict of the five factors)."""
    out = [dict(DEFAULT)]
    for name, values in FACTORS.items():
        out += [{**DEFAULT, name: v} for v in values if v != DEFAULT[name]]
    return out


def cell_name(cell: dict[str, Any]) -> str:
    diff = [f"{k} {v}" for k, v in cell.items() if v != DEFAULT[k]]
    return ", ".join(diff) if diff else "default"


def tasks(seeds: int, steps: int, env: str = "TurniLinear-v0", first_seed: int = 0) -> list[dict[str, Any]]:
    """One runner task per cell (Turni-v0: the default cell only, the pymunk loop is ~50x slower), on the
    seeds first_seed .. first_seed + seeds - 1 (the key "first_seed" only when it is not 0)."""
    chosen = cells() if env == "TurniLinear-v0" else [dict(DEFAULT)]
    extra = {"first_seed": int(first_seed)} if first_seed else {}
    return [{"env": env, "seeds": int(seeds), "steps": int(steps), **extra, **c} for c in chosen]


def run_cell(task: dict[str, Any]) -> list[dict[str, Any]]:
    """One cell: every strategy x seeds in one batched loop; one row per (strategy, seed)."""
    from agents.controllers import make_controller
    from agents.loop import build_loop
    from agents.params import ModelParams, WorldParams
    from agents.strategies import StrategyParams
    from agents.summary import summarize

    n = int(task["seeds"])
    labels, names, params = [], [], []
    for label, strategy, kw in STRATEGIES:
        labels += [label] * n
        names += [strategy] * n
        params += [StrategyParams(**kw)] * n
    first = int(task.get("first_seed", 0))
    seeds = list(range(first, first + n)) * len(STRATEGIES)
    loop = build_loop(
        task["env"], make_controller(task["controller"]), names, ["backmodel"] * len(names), seeds, params,
        ModelParams(init=task["init"], damping=float(task["damping"])),
        WorldParams(sigma=float(task["sigma"]), tau=COLOURS[task["noise"]]),
    )  # fmt: skip
    det0 = loop.det()  # the initial model's det: its sign is the basin
    s = summarize(loop.run(int(task["steps"])), loop.model.finite())
    return [
        {"strategy": lab, "seed": int(seed), "det0": float(d0), "det_mean": float(d),
         "abs_turn_mean": float(tu), "abs_forward_mean": float(fw), "diverged": bool(dv)}
        for lab, seed, d0, d, tu, fw, dv in zip(labels, seeds, det0, s.det_mean, s.abs_turn_mean,
                                                 s.abs_forward_mean, s.diverged, strict=True)
    ]  # fmt: skip


def table(rows: list[dict[str, Any]], env: str = "TurniLinear-v0") -> dict[str, dict[str, dict[str, float]]]:
    """cell name -> strategy label -> wrong (fraction det < 0), good (fraction det > 0.5), det (mean),
    wrong_neg / wrong_pos (wrong fraction among seeds starting with det < 0 / > 0), turn (mean |turn|)."""
    out: dict[str, dict[str, dict[str, float]]] = {}
    for cell in cells():
        mine = [r for r in rows if r.get("env") == env and all(r.get(k) == v for k, v in cell.items())]
        if not mine:
            continue
        out[cell_name(cell)] = {}
        for label, _, _ in STRATEGIES:
            rs = [r for r in mine if r["strategy"] == label]
            if not rs:
                continue
            det = np.array([r["det_mean"] for r in rs])
            neg = np.array([r["det0"] < 0 for r in rs])
            wrong = det < 0
            out[cell_name(cell)][label] = {
                "seeds": len(rs), "wrong": float(wrong.mean()), "good": float((det > 0.5).mean()),
                "det": float(np.nanmean(det)), "turn": float(np.nanmean([r["abs_turn_mean"] for r in rs])),
                "wrong_neg": float(wrong[neg].mean()) if neg.any() else float("nan"),
                "wrong_pos": float(wrong[~neg].mean()) if (~neg).any() else float("nan"),
            }  # fmt: skip
    return out


def run(out_dir: Path, seeds: int = 100, steps: int = 20000, backend: str = "process",
        workers: int | None = None, env: str = "TurniLinear-v0",
        first_seed: int = 0) -> list[dict[str, Any]]:  # fmt: skip
    """Run (or resume) the map into ``out_dir`` (results.jsonl); returns every row."""
    from turni_lab.experiments.runner import run_tasks

    desc = f"basin map ({seeds} seeds x {steps} steps per strategy and cell)"
    return run_tasks(run_cell, tasks(seeds, steps, env, first_seed), Path(out_dir), backend=backend,
                     workers=workers, desc=desc)  # fmt: skip


# The escape test (docs/interpretation/loop.md, "Basin (b)"): from a constructed wrong-signed W, which
# strategies turn the sign. (a) one wheel wrong (MIDDLE's basin from a det < 0 start); (b) the forward
# direction wrong, W = P diag(-0.15, 1) P^T in the (forward, turn) basis P = [(1, 1), (1, -1)] / sqrt(2).
_P = np.array([[1.0, 1.0], [1.0, -1.0]]) / np.sqrt(2.0)
CONSTRUCTED: dict[str, np.ndarray] = {
    "a": np.array([[1.0, -0.07], [-0.06, -0.14]]),
    "b": _P @ np.diag([-0.15, 1.0]) @ _P.T,
}
ESCAPE: tuple[tuple[str, str, dict[str, Any]], ...] = (
    ("passive", "passive", {}),
    ("MIDDLE a0.1", "middle", {"alpha": 0.1}),
    *((f"MIDDLE a{a} +gate", "middle", {"alpha": a, "gate": True}) for a in (0.1, 0.2, 0.25, 0.3)),
    ("FAR +gate", "far", {"gate": True}),
    *((f"FARLIMIT k{k} +gate", "farlimit", {"limit": k, "gate": True}) for k in (10, 30, 100)),
    ("FARADAPT b0.01", "faradapt", {}),
)


def run_escape_cell(task: dict[str, Any]) -> list[dict[str, Any]]:
    """Every ESCAPE strategy x seeds from the constructed W ``task['basin']``, default setting; one row
    per (strategy, seed): det over the last 10 % of the steps, first step with det > 0 (-1: never)."""
    from agents.controllers import make_controller
    from agents.loop import build_loop
    from agents.strategies import StrategyParams

    n, steps = int(task["seeds"]), int(task["steps"])
    labels = [lab for lab, _, _ in ESCAPE for _ in range(n)]
    names = [s for _, s, _ in ESCAPE for _ in range(n)]
    params = [StrategyParams(**kw) for _, _, kw in ESCAPE for _ in range(n)]
    seeds = list(range(n)) * len(ESCAPE)
    R = len(seeds)
    loop = build_loop("TurniLinear-v0", make_controller("turni"), names, ["backmodel"] * R, seeds, params)
    ((_, _, net, _),) = loop.model.groups
    net.W[:] = np.broadcast_to(CONSTRUCTED[task["basin"]].T.reshape(4), (R, 4))  # x = W y, row-major W^T
    det = loop.run(steps).det
    end = det[-max(steps // 10, 1) :].mean(axis=0)
    first = np.where((det > 0).any(axis=0), np.argmax(det > 0, axis=0), -1)
    return [
        {"strategy": lab, "seed": int(sd), "det_end": float(d), "first_positive": int(f)}
        for lab, sd, d, f in zip(labels, seeds, end, first, strict=True)
    ]


def run_escape(out_dir: Path, seeds: int = 20, steps: int = 5000) -> list[dict[str, Any]]:
    """Run (or resume) the escape test from both constructed W into ``out_dir``; returns every row."""
    from turni_lab.experiments.runner import run_tasks

    tasks_ = [{"basin": b, "seeds": int(seeds), "steps": int(steps)} for b in CONSTRUCTED]
    return run_tasks(
        run_escape_cell, tasks_, Path(out_dir), backend="inline", desc="escape from a constructed W"
    )


def escape_lines(rows: list[dict[str, Any]]) -> list[str]:
    """The report's table of the escape test: seeds with det > 0 at the end, latest first det > 0."""
    if not rows:
        return []
    n, steps = rows[0]["seeds"], rows[0]["steps"]
    lines = [
        "From a constructed wrong-signed W (default setting otherwise; docs/interpretation/loop.md, "
        f"'Basin (b)'), {n} seeds x {steps} steps: seeds with det > 0 over the last 10 % of the steps, "
        "and the latest first step with det > 0 among them. (a) one wheel wrong, W = "
        f"{CONSTRUCTED['a'].round(2).tolist()}; (b) the forward direction wrong, W = "
        f"{CONSTRUCTED['b'].round(3).tolist()}. Reading (measured on these models when the gate was "
        "kept as the remedy): the gate undoes either basin where the strategy presents the virtual value "
        "undamped and uninterrupted while the gate is open; a larger alpha damps the period-2 overshoot "
        "and FARLIMIT's k = 10 cuts it, so those pairs keep the wrong sign. No second option ships: "
        "lifting alpha or k while the gate is open makes MIDDLE + gate FARADAPT and FARLIMIT + gate "
        "FAR + gate.", "",
        "| strategy | (a) det > 0 at the end | (a) first det > 0 | (b) det > 0 at the end "
        "| (b) first det > 0 |",
        "|---|---|---|---|---|",
    ]  # fmt: skip
    for lab, _, _ in ESCAPE:
        cells_ = []
        for b in CONSTRUCTED:
            rs = [r for r in rows if r["basin"] == b and r["strategy"] == lab]
            ok = [r for r in rs if r["det_end"] > 0]
            firsts = [r["first_positive"] for r in ok]
            cells_ += [f"{len(ok)} of {len(rs)}", str(max(firsts)) if firsts else "never"]
        lines.append(f"| {lab} | " + " | ".join(cells_) + " |")
    return lines + [""]


def figure(tab: dict[str, dict[str, dict[str, float]]], path: Path, key: str = "wrong") -> Path:
    """Heat map: strategies (rows) x cells (columns), the fraction of wrong-signed seeds in each."""
    from turni_lab.experiments.plotting import new_figure, save

    names = list(tab)
    labels = [lab for lab, _, _ in STRATEGIES if any(lab in tab[c] for c in names)]
    z = np.array([[tab[c].get(lab, {}).get(key, np.nan) for c in names] for lab in labels])
    fig, axes = new_figure(1, 1, width=1.0 + 0.75 * len(names), height=0.9 + 0.32 * len(labels))
    ax = axes[0, 0]
    image = ax.imshow(z, cmap="Reds", vmin=0.0, vmax=1.0, aspect="auto")
    ax.set_xticks(range(len(names)), names, rotation=35, ha="right", fontsize=7)
    ax.set_yticks(range(len(labels)), labels, fontsize=7)
    for i in range(z.shape[0]):
        for j in range(z.shape[1]):
            if np.isfinite(z[i, j]):
                ax.text(j, i, f"{z[i, j]:.2f}", ha="center", va="center", fontsize=6,
                        color="white" if z[i, j] > 0.5 else "black")  # fmt: skip
    ax.set_xlabel("cell (one factor changed from the default)", fontsize=8)
    ax.set_ylabel("strategy (BACKMODEL)", fontsize=8)
    fig.colorbar(image, ax=ax, label="fraction of seeds ending wrong-signed (det < 0)")
    return save(fig, path, title="Basin map: wrong-signed fraction (second-half det < 0)")


def report_lines(tab: dict[str, dict[str, dict[str, float]]], image: str, seeds: int | str, steps: int | str,
                 turni_v0: dict[str, dict[str, float]] | None = None) -> list[str]:  # fmt: skip
    """The report's "Basin map" section: the figure, a table of wrong fractions and the targets."""
    names = list(tab)
    labels = [lab for lab, _, _ in STRATEGIES if any(lab in tab[c] for c in names)]
    lines = [
        "### The basin map: which seeds end wrong-signed", "",
        f"{seeds} seeds x {steps} steps per strategy and cell, BACKMODEL, TurniLinear-v0; one factor at a "
        "time around the default (the full factorial is ~1.5 h here). Cell entries: fraction of seeds with "
        "second-half det < 0 (wrong-signed) / fraction with det > 0.5. '+gate' is the remedy "
        "(StrategyParams.gate, docs/interpretation/loop.md 'The gate'), fixed on the default cell and "
        "not retuned on any other. Gated FARADAPT is FARADAPT (tested), so it has no row of its own.", "",
        f"![basin map]({image})", "",
        "| strategy | " + " | ".join(names) + " |", "|---" * (len(names) + 1) + "|",
    ]  # fmt: skip
    for lab in labels:
        cells_ = [tab[c].get(lab) for c in names]
        lines.append(f"| {lab} | " + " | ".join(
            "" if e is None else f"{e['wrong']:.2f} / {e['good']:.2f}" for e in cells_) + " |")  # fmt: skip
    if turni_v0:
        lines += ["", "Turni-v0 (pymunk robot) at the default, same measure:", "",
                  "| strategy | wrong / good | det |", "|---|---|---|"]  # fmt: skip
        lines += [
            f"| {lab} | {e['wrong']:.2f} / {e['good']:.2f} | {e['det']:.3f} |" for lab, e in turni_v0.items()
        ]
    lines += ["", *decides(tab), "", *targets(tab)]
    return lines


def decides(tab: dict[str, dict[str, dict[str, float]]]) -> list[str]:
    """What decides the basin: the initial det's sign (wrong fraction among negative- vs positive-start
    seeds at the default), and how far each factor moves the wrong fraction of the thesis's strategies."""
    d = tab.get("default", {})
    out = ["What decides the basin, measured:", ""]
    for lab, _, _ in THESIS:
        if lab in d:
            e = d[lab]
            out.append(f"- {lab}: wrong-signed {e['wrong_neg']:.2f} of the seeds that started with det < 0, "
                       f"{e['wrong_pos']:.2f} of those that started with det > 0.")  # fmt: skip
    for factor, values in FACTORS.items():
        spans = []
        for lab, _, _ in THESIS:
            raw = [tab.get(cell_name({**DEFAULT, factor: v}), {}).get(lab, {}).get("wrong") for v in values]
            vals = [v for v in raw if v is not None]
            if vals:
                spans.append(max(vals) - min(vals))
        if spans:
            out.append(f"- {factor} ({', '.join(str(v) for v in values)}): moves the thesis strategies' "
                       f"wrong fraction by up to {max(spans):.2f} (mean {np.mean(spans):.2f}).")  # fmt: skip
    return out


def targets(tab: dict[str, dict[str, dict[str, float]]]) -> list[str]:
    """Issue 9's targets for the remedied pairs, each with its measured number and verdict."""
    d, d0 = tab.get("default", {}), tab.get("damping 0.0", {})
    passive_turn = d.get("passive", {}).get("turn", float("nan"))
    head = ("| remedied pair | seeds det > 0.5 at the default (target >= 0.95) | mean det, damping 0 "
            "(target >= 0.9) | \\|turn\\| / passive \\|turn\\| (target >= 0.8) |")  # fmt: skip
    lines = ["Targets of the remedy (fixed before the map was run):", "", head, "|---|---|---|---|"]
    for label in [g[0] for g in GATED] + ["FARADAPT b0.01", "FARADAPT b0.1"]:
        if label not in d:
            continue
        good, det0, turn = d[label]["good"], d0.get(label, {}).get("det", float("nan")), d[label]["turn"]
        ratio = turn / passive_turn

        def mark(ok: bool) -> str:
            return "met" if ok else "**missed**"

        name = label + (" (= gated)" if label.startswith("FARADAPT") else "")
        lines.append(f"| {name} | {good:.2f} {mark(good >= 0.95)} | {det0:.3f} {mark(det0 >= 0.9)} "
                     f"| {ratio:.2f} {mark(ratio >= 0.8)} |")  # fmt: skip
    return lines + [""]
