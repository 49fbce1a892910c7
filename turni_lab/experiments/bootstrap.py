"""The cognitive bootstrapping chapter: Fig. 6.2's whole loop, controller and world model learnt together.

``turni figures --chapter bootstrap`` runs it. From tabula rasa (C uniform in [-0.1, 0.1], h = 0, the
model W uniform in [-0.1, 0.1]) the learnt controllers of :mod:`agents.learning` (homeokinesis,
prediction) run against the fixed ones (Turni, Straight), with and without active learning in the
world model (passive/BACKPROP and BACKMODEL; MIDDLE, FARLIMIT, FARADAPT), on TurniLinear-v0 and on
the pymunk Turni-v0. Every configuration is one task over all seeds on the resumable sweep runner
(rows in ``runs/results.jsonl``, traces in ``runs/traces``); the measures are those of
:mod:`agents.behaviour` over the last quarter of each run (coverage and contacts: the whole run).

Seeds: 100, 101, ... — the controller's defaults (ctrl_gradient der, eps 0.1, eps_h 0.01, reg 0.01,
clip 0.01, delay 1) were chosen on seeds 0-9 of 5,000-step TurniLinear-v0 runs (passive/BACKPROP,
docs/interpretation/controller.md), so every number here is on seeds and settings they were not
chosen on. ``report.md`` puts each target of the issue beside the measured number.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from agents.storage import savez, write_text

SEED0 = 100  # first seed (the defaults were chosen on seeds 0-9)
BLOCK = 20  # traces are stored as 20-step block means
WINDOW = 400  # and the last WINDOW raw steps
MEASURES = ("det", "mean_abs_y", "var_y", "autocorr", "forward", "backward", "turning", "rest",
            "switching", "entropy", "loop_gain", "c_gain", "coverage", "contacts")  # fmt: skip


# -- one configuration over its seeds ----------------------------------------------------------------------
def task(name: str, env: str, controller: str, strategy: str, learner: str, seeds: int, steps: int,
         runs: Path, **learning: Any) -> dict[str, Any]:  # fmt: skip
    """The JSON-able task of one configuration (``learning``: LearningParams overrides)."""
    from dataclasses import asdict

    from agents.learning import LEARNING_RULES, LearningParams

    out = {"name": name, "env": env, "controller": controller, "strategy": strategy, "learner": learner,
           "seeds": int(seeds), "seed0": SEED0, "steps": int(steps),
           "traces": str(runs / "traces")}  # fmt: skip
    if controller in LEARNING_RULES:
        out["learning_params"] = asdict(LearningParams(**learning))
    elif learning:
        raise ValueError(
            f"learning parameters {sorted(learning)} given for the fixed controller {controller}"
        )
    return out


def run_config(task: dict[str, Any]) -> list[dict[str, Any]]:
    """Run one configuration over its seeds, write its traces, return one row of measures per seed."""
    from agents import behaviour
    from agents.compare import split_strategy
    from agents.learning import LearningParams, make_any_controller
    from agents.loop import build_loop
    from agents.strategies import StrategyParams

    seeds = [task["seed0"] + k for k in range(task["seeds"])]
    R = len(seeds)
    strategy, gate = split_strategy(task["strategy"])  # "+gate": issue 9's remedy (StrategyParams.gate)
    controller = make_any_controller(
        task["controller"], None, LearningParams(**task.get("learning_params", {}))
    )
    loop = build_loop(
        task["env"], controller, [strategy] * R, [task["learner"]] * R, seeds, StrategyParams(gate=gate)
    )
    trace = loop.run(int(task["steps"]))
    record = controller.record() if hasattr(controller, "record") else None
    world = loop.world
    m = behaviour.measure(trace, record, arena_size=getattr(world, "arena_size", None),
                          contacts=getattr(world, "contacts", None))  # fmt: skip
    _save(task, trace, record, seeds)
    rows = []
    for r, seed in enumerate(seeds):
        row: dict[str, Any] = {"seed": seed, "regime": str(m["regime"][r])}
        row.update({k: float(m[k][r]) for k in MEASURES})
        row["finite"] = bool(loop.model.finite()[r])
        if loop.model.linear and loop.model.n_in == loop.model.n_obs == 2:  # W of eq. 6.3
            row["W"] = loop.model.matrix()[r].tolist()
        if record is not None:
            row["C"] = controller.C[r].tolist()
            row["h"] = controller.h[r].tolist()
        rows.append(row)
    return rows


def trace_path(task: dict[str, Any]) -> Path:
    return Path(task["traces"]) / f"{task['name']}.npz"


def _save(task: dict[str, Any], trace: Any, record: Any, seeds: list[int]) -> None:
    S = trace.steps
    n = S // BLOCK

    def blocks(a: np.ndarray) -> np.ndarray:
        a = np.asarray(a, dtype=np.float32)
        return a[: n * BLOCK].reshape(n, BLOCK, *a.shape[1:]).mean(axis=1)

    arrays = {"seeds": np.array(seeds), "block": np.array(BLOCK)}
    for key in ("det", "forward", "turn"):
        arrays[key] = blocks(getattr(trace, key))
        arrays[f"window_{key}"] = getattr(trace, key)[S - min(S, WINDOW) :]
    arrays["abs_y"] = blocks(np.abs(trace.y).mean(axis=2))
    arrays["window_y"] = trace.y[S - min(S, WINDOW) :]
    if trace.pose is not None:
        arrays["pose"] = trace.pose[::5]
    if record is not None:
        for key in record._fields:
            arrays[f"record_{key}"] = getattr(record, key)
    path = trace_path(task)
    path.parent.mkdir(parents=True, exist_ok=True)
    savez(path, compress=False, **arrays)  # atomically (agents.storage)


def plan(runs: Path, seeds: int, steps: int, physics_steps: int) -> dict[str, dict[str, Any]]:
    """name -> task of every configuration of the chapter."""
    lin, phy = "TurniLinear-v0", "Turni-v0"
    t: dict[str, dict[str, Any]] = {}

    def add(name: str, env: str, controller: str, pair: str, **kw: Any) -> None:
        strategy, learner = pair.split("/")
        n = steps if env == lin else physics_steps
        t[name] = task(name, env, controller, strategy, learner, seeds, n, runs, **kw)

    for pair in ("passive/backprop", "passive/backmodel", "middle/backmodel", "farlimit/backmodel",
                 "faradapt/backmodel"):  # fmt: skip
        add(f"lin_homeo_{pair.replace('/', '_')}", lin, "homeokinesis", pair)
    for pair in ("middle+gate/backmodel", "farlimit+gate/backmodel"):  # with issue 9's remedy
        add(f"lin_homeo_{pair.replace('/', '_').replace('+', '_')}", lin, "homeokinesis", pair)
    add("lin_homeo_passive_backprop_delay0", lin, "homeokinesis", "passive/backprop", ctrl_delay=0)
    add("lin_homeo_passive_backprop_exact", lin, "homeokinesis", "passive/backprop", ctrl_gradient="exact")
    for pair in ("passive/backprop", "farlimit/backmodel"):
        add(f"lin_pred_{pair.replace('/', '_')}", lin, "prediction", pair)
        add(f"lin_turni_{pair.replace('/', '_')}", lin, "turni", pair)
    add("lin_straight_passive_backprop", lin, "straight", "passive/backprop")
    add("phy_homeo_passive_backprop", phy, "homeokinesis", "passive/backprop")
    add("phy_homeo_farlimit_backmodel", phy, "homeokinesis", "farlimit/backmodel")
    add("phy_homeo_passive_backprop_delay0", phy, "homeokinesis", "passive/backprop", ctrl_delay=0)
    add("phy_homeo_farlimit_backmodel_delay0", phy, "homeokinesis", "farlimit/backmodel", ctrl_delay=0)
    add("phy_pred_passive_backprop", phy, "prediction", "passive/backprop")
    add("phy_turni_passive_backprop", phy, "turni", "passive/backprop")
    add("phy_straight_passive_backprop", phy, "straight", "passive/backprop")
    ir = "TurniIR-v0"  # issue 10's infra-red robot: 2 wheel + 8 IR sensors, C is 2 x 10
    add("ir_homeo_passive_backprop", ir, "homeokinesis", "passive/backprop")
    add("ir_braitenberg_passive_backprop", ir, "braitenberg", "passive/backprop")
    return t


# -- figures -----------------------------------------------------------------------------------------------
def _load(task: dict[str, Any]) -> dict[str, np.ndarray]:
    with np.load(trace_path(task), allow_pickle=False) as data:
        return {k: data[k] for k in data.files}


def fig_traces(t: dict[str, dict[str, Any]], figs: Path, names: list[str]) -> Path:
    """Single-seed traces like Fig. 6.7: det, forward and turning speed over the run (block means) and
    the last steps raw, first seed of each configuration."""
    from turni_lab.experiments.plotting import new_figure, save

    fig, axes = new_figure(2, len(names), width=3.6, height=2.8)
    for j, name in enumerate(names):
        tr = _load(t[name])
        x = (np.arange(tr["det"].shape[0]) + 0.5) * int(tr["block"])
        ax = axes[0, j]
        ax.plot(x, tr["det"][:, 0], color="black", label="det W")
        ax.plot(x, tr["forward"][:, 0], color="red", linestyle=":", label="forward speed")
        ax.plot(x, tr["turn"][:, 0], color="blue", linestyle="--", linewidth=0.8, label="turning speed")
        ax.plot(x, tr["abs_y"][:, 0], color="green", linewidth=0.8, label="|y|")
        ax.set_title(f"{name}, seed {int(tr['seeds'][0])}", fontsize=7)
        ax.set_ylim(-1.1, 1.1)
        ax.legend(fontsize=5, loc="lower right")
        ax = axes[1, j]
        w = tr["window_y"].shape[0]
        ax.plot(np.arange(w), tr["window_y"][:, 0, 0], color="purple", linewidth=0.7, label="y1")
        ax.plot(np.arange(w), tr["window_y"][:, 0, 1], color="orange", linewidth=0.7, label="y2")
        ax.set_title(f"the last {w} steps: commands", fontsize=7)
        ax.set_ylim(-1.1, 1.1)
        ax.legend(fontsize=5, loc="lower right")
    return save(fig, figs / "bootstrap_traces.png", "single seeds: det, speeds and commands (cf. Fig. 6.7)")


def fig_matrices(t: dict[str, dict[str, Any]], figs: Path, names: list[str]) -> Path:
    """The controller matrix C of the first seed over time, and the gains |L|, |C| over seeds."""
    from turni_lab.experiments.plotting import hose, new_figure, save

    fig, axes = new_figure(2, len(names), width=3.6, height=2.8)
    for j, name in enumerate(names):
        tr = _load(t[name])
        steps, C = tr["record_steps"], tr["record_C"]  # (K,), (K, R, 2, n)
        ax = axes[0, j]
        for a in range(C.shape[2]):
            for b in range(C.shape[3]):
                ax.plot(steps, C[:, 0, a, b], linewidth=0.9, label=f"C{a + 1}{b + 1}")
        ax.plot(steps, tr["record_h"][:, 0, 0], color="grey", linestyle=":", label="h1")
        ax.plot(steps, tr["record_h"][:, 0, 1], color="black", linestyle=":", label="h2")
        ax.set_title(f"{name}: C of seed {int(tr['seeds'][0])}", fontsize=7)
        ax.legend(fontsize=5, ncol=2, loc="lower left")
        ax = axes[1, j]
        hose(ax, steps, tr["record_loop_gain"].T, label="|L| (loop gain)", color="black", mark_x=False)
        hose(ax, steps, tr["record_c_gain"].T, label="|C|", color="red", hose_color="red", mark_x=False)
        ax.axhline(1.0, color="grey", linewidth=0.5)
        ax.set_title("largest singular values, mean ± std over seeds", fontsize=7)
        ax.set_xlabel("step", fontsize=7)
        ax.legend(fontsize=5, loc="upper left")
    return save(fig, figs / "bootstrap_matrices.png", "the controller matrix C and the gains over time")


def fig_distributions(
    t: dict[str, dict[str, Any]], rows: dict[str, list[dict[str, Any]]], figs: Path
) -> Path:
    """Per configuration, every seed's mean |y|, var y, det and (Turni-v0) coverage."""
    from turni_lab.experiments.plotting import new_figure, save

    names = list(t)
    keys = (("mean_abs_y", 0.3), ("var_y", 0.05), ("det", 0.5), ("coverage", 0.3))
    fig, axes = new_figure(1, len(keys), width=3.4, height=0.22 * len(names) + 1.2)
    jitter = np.random.default_rng(0)
    for ax, (key, target) in zip(axes[0], keys, strict=True):
        for i, name in enumerate(names):
            v = np.array([r[key] for r in rows.get(name, [])], dtype=float)
            ax.scatter(v, i + jitter.uniform(-0.2, 0.2, v.size), s=4, alpha=0.6)
        ax.axvline(target, color="grey", linestyle="--", linewidth=0.6)
        ax.set_yticks(range(len(names)))
        ax.set_yticklabels(names if key == "mean_abs_y" else [], fontsize=5)
        ax.set_title(f"{key} (target line {target})", fontsize=7)
        ax.tick_params(labelsize=6)
        ax.invert_yaxis()
    return save(fig, figs / "bootstrap_distributions.png", "over seeds (last quarter; coverage: whole run)")


def fig_arena(t: dict[str, dict[str, Any]], figs: Path, names: list[str]) -> Path:
    """Turni-v0 paths of the first three seeds (a dot at the end: a robot turning in place is a dot)."""
    from turni_lab.experiments.plotting import new_figure, save

    fig, axes = new_figure(1, len(names), width=3.0, height=3.0)
    for ax, name in zip(axes[0], names, strict=True):
        tr = _load(t[name])
        for r in range(min(3, tr["pose"].shape[1])):
            xy = tr["pose"][:, r, :2]
            (line,) = ax.plot(xy[:, 0], xy[:, 1], linewidth=0.4, label=f"seed {int(tr['seeds'][r])}")
            ax.plot(xy[-1, 0], xy[-1, 1], "o", markersize=3, color=line.get_color())
        ax.set_xlim(-0.5, 0.5)
        ax.set_ylim(-0.5, 0.5)
        ax.set_aspect("equal")
        ax.set_title(name, fontsize=7)
        ax.legend(fontsize=5)
    return save(fig, figs / "bootstrap_arena.png", "Turni-v0: paths (1 m arena; coverage grid 10 x 10)")


# -- report ------------------------------------------------------------------------------------------------
def _stat(rows: list[dict[str, Any]], key: str) -> str:
    v = np.array([r[key] for r in rows], dtype=float)
    v = v[np.isfinite(v)]
    return "–" if v.size == 0 else f"{v.mean():.2f}±{v.std():.2f}"


def _counts(rows: list[dict[str, Any]]) -> str:
    from agents.behaviour import REGIMES

    return " ".join(f"{k[0]}{sum(r['regime'] == k for r in rows)}" for k in REGIMES)


def table(t: dict[str, dict[str, Any]], rows: dict[str, list[dict[str, Any]]]) -> list[str]:
    cols = ("det", "mean_abs_y", "var_y", "autocorr", "switching", "entropy", "loop_gain", "c_gain",
            "coverage", "contacts")  # fmt: skip
    head = "| configuration | regimes a/s/d/q | " + " | ".join(cols) + " |"
    lines = [head, "|" + "---|" * (len(cols) + 2)]
    for name in t:
        rs = rows.get(name, [])
        lines.append(f"| {name} | {_counts(rs)} | " + " | ".join(_stat(rs, c) for c in cols) + " |")
    return lines


def targets(t: dict[str, dict[str, Any]], rows: dict[str, list[dict[str, Any]]]) -> list[str]:
    """The issue's targets beside the measured numbers."""
    lin = rows.get("lin_homeo_passive_backprop", [])
    ok = [r["regime"] == "active" and r["det"] > 0.5 for r in lin]
    frac = float(np.mean(ok)) if ok else float("nan")
    steps = t["lin_homeo_passive_backprop"]["steps"]
    lines = [
        "| target | measured | verdict |",
        "|---|---|---|",
        f"| TurniLinear-v0, homeokinesis (passive/BACKPROP): mean \\|y\\| > 0.3, var > 0.05 and det > 0.5 in "
        f">= 90 % of seeds within 20,000 steps | {frac:.0%} of {len(ok)} seeds at step {steps} "
        f"(last quarter) | {'met' if frac >= 0.9 else 'missed'} |",
    ]
    for name in (
        "lin_homeo_passive_backmodel",
        "lin_homeo_farlimit_backmodel",
        "lin_homeo_faradapt_backmodel",
    ):
        rs = rows.get(name, [])
        f = float(np.mean([r["regime"] == "active" and r["det"] > 0.5 for r in rs])) if rs else float("nan")
        lines.append(f"| the same with {name.split('homeo_')[1]} | {f:.0%} of {len(rs)} seeds | "
                     f"{'met' if f >= 0.9 else 'missed'} |")  # fmt: skip
    for name in ("phy_homeo_passive_backprop", "phy_homeo_passive_backprop_delay0",
                 "phy_homeo_farlimit_backmodel_delay0"):  # fmt: skip
        rs = rows.get(name, [])
        cov = np.array([r["coverage"] for r in rs], dtype=float)
        n = t[name]["steps"]
        if cov.size:
            lines.append(
                f"| Turni-v0 ({name}): coverage >= 30 % of a 10 x 10 grid in 20,000 steps | mean "
                f"{cov.mean():.0%}, median {np.median(cov):.0%}, >= 30 % in {np.mean(cov >= 0.3):.0%} of "
                f"{cov.size} seeds ({n} steps) | {'met' if np.median(cov) >= 0.3 else 'missed'} (median) |"
            )
    return lines


def write_report(out: Path, t: dict[str, dict[str, Any]], rows: dict[str, list[dict[str, Any]]],
                 figures: dict[str, Path], seeds: int, quick: bool, wall: float) -> Path:  # fmt: skip
    lines = [
        "# Bootstrapping: controller and world model learnt together (Fig. 6.2's whole loop)",
        "",
        f"{seeds} seeds per configuration (seeds {SEED0}..{SEED0 + seeds - 1}), "
        f"{t['lin_homeo_passive_backprop']['steps']} steps on TurniLinear-v0, "
        f"{t['phy_homeo_passive_backprop']['steps']} on Turni-v0"
        f"{' (QUICK smoke run: not the numbers of the issue)' if quick else ''}; wall time {wall:.0f} s. "
        "Measures over the last quarter of each run (agents/behaviour.py); coverage and contacts over "
        "the whole run. Regimes: a = active (mean |y| > 0.3, var > 0.05), s = saturated (constant ±1), "
        "d = dead (|y| < 0.1), q = quiet (the rest). Derivations and choices: "
        "docs/interpretation/controller.md.",
        "",
        "## The issue's targets",
        "",
        *targets(t, rows),
        "",
        "## All configurations (mean ± std over seeds)",
        "",
        *table(t, rows),
        "",
    ]
    for key, path in figures.items():
        lines += [f"## {key}", "", f"![{key}]({path.relative_to(out)})", ""]
    path = out / "report.md"
    write_text(path, "\n".join(lines) + "\n")  # atomically
    return path


def main(out_dir: Path, quick: bool = False, seeds: int = 25, backend: str = "process",
         workers: int | None = None, **_: Any) -> Path:  # fmt: skip
    """Run every configuration (resumable), draw the figures, write ``out_dir/report.md``."""
    import time

    from turni_lab.experiments.runner import run_tasks, task_key

    os.environ.setdefault("MPLBACKEND", "Agg")
    out = Path(out_dir)
    seeds = min(seeds, 4) if quick else seeds
    steps, physics_steps = (3000, 1500) if quick else (20000, 20000)
    runs = out / "runs"
    t = plan(runs, seeds, steps, physics_steps)
    start = time.perf_counter()
    # the pymunk configurations first: they are the slow ones, so the pool's last tasks are short
    order = sorted(t.values(), key=lambda k: k["env"] == "TurniLinear-v0")
    flat = run_tasks(
        run_config, order, runs, backend=backend, workers=workers, desc="bootstrap configurations"
    )
    wall = time.perf_counter() - start
    by_key: dict[str, list[dict[str, Any]]] = {}
    for row in flat:
        by_key.setdefault(row["task_key"], []).append(row)
    rows = {name: by_key.get(task_key(k), []) for name, k in t.items()}
    figs = out / "figures"
    figures = {
        "Single seeds (cf. Fig. 6.7)": fig_traces(
            t,
            figs,
            ["lin_homeo_passive_backprop", "lin_pred_passive_backprop", "phy_homeo_passive_backprop_delay0"],
        ),
        "The controller matrix C over time": fig_matrices(
            t,
            figs,
            ["lin_homeo_passive_backprop", "lin_pred_passive_backprop", "phy_homeo_passive_backprop_delay0"],
        ),
        "Distributions over seeds": fig_distributions(t, rows, figs),
        "Turni-v0 paths": fig_arena(
            t,
            figs,
            ["phy_homeo_passive_backprop", "phy_homeo_passive_backprop_delay0", "phy_turni_passive_backprop"],
        ),
    }
    return write_report(out, t, rows, figures, seeds, quick, wall)


if __name__ == "__main__":  # pragma: no cover
    import sys

    print(main(Path(sys.argv[1] if len(sys.argv) > 1 else "runs/bootstrap"), quick="--quick" in sys.argv))
