"""The cognitive bootstrapping chapter: Fig. 6.2's whole loop, controller and world model learnt together.

``turni figures --chapter bootstrap`` runs it. The homeokinetic controller of :mod:`agents.learning`
as the field runs it (LpzRobots' Sox: y_t = g(C x_t + h), C_0 = c I, the controller's own model
x' = A y + S x + b) against the readings it replaced (issue 11's delay 1, tabula-rasa C, the loop's
world model x = W y as the learning signal), one factor at a time and in full on TurniLinear-v0, on
the pymunk Turni-v0 and on the infra-red TurniIR-v0; with the active world-model strategies and the
remedy for their wrong-signed basin (``+gate``); the prediction rule and fixed controllers (Turni,
Straight, the Braitenberg wanderer) as peers. Every configuration is one task over all seeds on the
resumable sweep runner (rows in ``runs/results.jsonl``, traces in ``runs/traces``); the measures are
those of :mod:`agents.behaviour` over the last quarter of each run (coverage and contacts: the whole run).

Seeds: the defaults of :class:`agents.learning.LearningParams` were chosen on seeds 0-9
(``TUNING_SEED0``; scripts/bootstrap_tuning.py, docs/interpretation/controller.md) and committed before
these runs; the report is on seeds 100, 101, ... (``SEED0``), which they were not chosen on.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from agents.storage import savez, write_text

SEED0 = 100  # first reporting seed (the defaults were chosen on seeds 0-9)
TUNING_SEED0 = 0
BLOCK = 20  # traces are stored as 20-step block means
WINDOW = 400  # and the last WINDOW raw steps
MEASURES = ("det", "mean_abs_y", "var_y", "autocorr", "forward", "backward", "turning", "rest",
            "switching", "entropy", "loop_gain", "c_gain", "coverage", "contacts")  # fmt: skip
LIN, PHY, IR = "TurniLinear-v0", "Turni-v0", "TurniIR-v0"
ENV_SHORT = {LIN: "lin", PHY: "phy", IR: "ir"}
# the factors of the controller, each level with the words the figures and tables use
TIMINGS = {0: "Sox timing", 1: "delay 1"}
INITS = {"identity:0.1": "C0 = 0.1 I", "uniform:0.1": "tabula rasa C0"}
MODELS = {"own": "model Ay+Sx+b", "own-a": "model Ay", "world": "world model Wy"}
REMEDY = "farlimit+gate"  # issue 9's remedy on FARLIMIT (FARADAPT's adaptive threshold gates it)


# -- one configuration over its seeds ----------------------------------------------------------------------
def task(name: str, env: str, controller: str, strategy: str, learner: str, seeds: int, steps: int,
         runs: Path, title: str = "", seed0: int = SEED0, **learning: Any) -> dict[str, Any]:  # fmt: skip
    """The JSON-able task of one configuration (``learning``: LearningParams overrides; ``title``: the
    configuration in words, for figures and tables)."""
    from dataclasses import asdict

    from agents.learning import LEARNING_RULES, LearningParams

    out = {"name": name, "title": title or name, "env": env, "controller": controller, "strategy": strategy,
           "learner": learner, "seeds": int(seeds), "seed0": int(seed0), "steps": int(steps),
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


# -- the plan ----------------------------------------------------------------------------------------------
def homeo_name(env: str, pair: str = "passive/backprop", delay: int | None = None, init: str | None = None,
               model: str | None = None) -> str:  # fmt: skip
    """The configuration key of the homeokinetic controller (None: the default of that factor)."""
    from agents.learning import LearningParams

    d = LearningParams()
    delay = d.ctrl_delay if delay is None else delay
    init = d.ctrl_init if init is None else init
    model = d.ctrl_model if model is None else model
    strategy, learner = pair.split("/")
    parts = [ENV_SHORT[env], "homeo", strategy.replace("+", "_"), learner, f"d{delay}",
             init.split(":")[0][:3], model.replace("-", "")]  # fmt: skip
    return "_".join(parts)


def homeo_title(delay: int, init: str, model: str, pair: str = "passive/backprop") -> str:
    """The configuration in words: timing, C_0, model (and the strategy/learner if not passive)."""
    words = f"{TIMINGS[delay]}, {INITS.get(init, init)}, {MODELS[model]}"
    return words if pair == "passive/backprop" else f"{words}; {pair.replace('/', ' / ')}"


def plan(
    runs: Path, seeds: int, steps: int, physics_steps: int, seed0: int = SEED0
) -> dict[str, dict[str, Any]]:
    """name -> task of every configuration of the chapter: on TurniLinear-v0 every combination of
    timing x C_0 x model; on the pymunk robots the default and each factor changed alone, plus issue
    11's reading (delay 1, tabula rasa, world model); the strategies with the default controller."""
    from agents.learning import LearningParams

    d = LearningParams()
    t: dict[str, dict[str, Any]] = {}

    def add(name: str, env: str, controller: str, pair: str, title: str, **kw: Any) -> None:
        strategy, learner = pair.split("/")
        n = steps if env == LIN else physics_steps
        t[name] = task(name, env, controller, strategy, learner, seeds, n, runs, title, seed0, **kw)

    def homeo(env: str, pair: str = "passive/backprop", delay: int | None = None, init: str | None = None,
              model: str | None = None, rule: str = "homeokinesis", **kw: Any) -> None:  # fmt: skip
        dl = d.ctrl_delay if delay is None else delay
        it = d.ctrl_init if init is None else init
        md = d.ctrl_model if model is None else model
        name = homeo_name(env, pair, dl, it, md) + ("" if rule == "homeokinesis" else "_pred")
        title = homeo_title(dl, it, md, pair) + ("" if rule == "homeokinesis" else " (prediction rule)")
        for key, value in kw.items():
            name, title = f"{name}_{key}", f"{title}, {key.replace('ctrl_', '')} {value}"
        add(name, env, rule, pair, title, ctrl_delay=dl, ctrl_init=it, ctrl_model=md, **kw)

    for delay in TIMINGS:  # TurniLinear-v0: every combination
        for init in INITS:
            for model in MODELS:
                homeo(LIN, delay=delay, init=init, model=model)
    for pair in ("passive/backmodel", "middle/backmodel", "farlimit/backmodel", "faradapt/backmodel",
                 "middle+gate/backmodel", f"{REMEDY}/backmodel"):  # fmt: skip
        homeo(LIN, pair)
    homeo(LIN, ctrl_gradient="exact")
    homeo(LIN, rule="prediction")
    add("lin_turni_passive_backprop", LIN, "turni", "passive/backprop", "fixed Turni controller")
    add("lin_straight_passive_backprop", LIN, "straight", "passive/backprop", "fixed Straight controller")
    for env in (PHY, IR):  # the pymunk robots: one factor at a time, and issue 11's reading
        homeo(env)
        homeo(env, delay=1 - d.ctrl_delay)
        homeo(env, init="uniform:0.1" if d.ctrl_init.startswith("identity") else "identity:0.1")
        homeo(env, model="own-a" if d.ctrl_model == "own" else "own")
        homeo(env, delay=1, init="uniform:0.1", model="world")
        homeo(env, f"{REMEDY}/backmodel")
    homeo(PHY, "farlimit/backmodel")
    add("phy_turni_passive_backprop", PHY, "turni", "passive/backprop", "fixed Turni controller")
    add("phy_straight_passive_backprop", PHY, "straight", "passive/backprop", "fixed Straight controller")
    add(
        "ir_braitenberg_passive_backprop", IR, "braitenberg", "passive/backprop", "fixed Braitenberg wanderer"
    )
    return t


def default_names() -> dict[str, str]:
    """env -> the configuration key of the default homeokinetic controller (passive/BACKPROP)."""
    return {env: homeo_name(env) for env in (LIN, PHY, IR)}


def issue11_names() -> dict[str, str]:
    """env -> issue 11's reading (delay 1, tabula rasa, the world model as the learning signal)."""
    return {env: homeo_name(env, delay=1, init="uniform:0.1", model="world") for env in (LIN, PHY, IR)}


# -- figures -----------------------------------------------------------------------------------------------
def _load(task: dict[str, Any]) -> dict[str, np.ndarray]:
    with np.load(trace_path(task), allow_pickle=False) as data:
        return {k: data[k] for k in data.files}


def _paths(ax: Any, tr: dict[str, np.ndarray], title: str, n: int = 3) -> None:
    """Paths of the first n seeds in the 1 m arena (a dot at the end: turning in place is a dot)."""
    for r in range(min(n, tr["pose"].shape[1])):
        xy = tr["pose"][:, r, :2]
        (line,) = ax.plot(xy[:, 0], xy[:, 1], linewidth=0.4, label=f"seed {int(tr['seeds'][r])}")
        ax.plot(xy[-1, 0], xy[-1, 1], "o", markersize=3, color=line.get_color())
    ax.set_xlim(-0.5, 0.5)
    ax.set_ylim(-0.5, 0.5)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)", fontsize=7)
    ax.set_ylabel("y (m)", fontsize=7)
    ax.set_title(title, fontsize=7)
    ax.tick_params(labelsize=6)
    ax.legend(fontsize=5, loc="upper right")


def fig_behaviour(t: dict[str, dict[str, Any]], figs: Path, names: list[str]) -> Path:
    """What emerges, as a reader of Der and Martius knows it: the robot's paths in the arena, the
    controller matrix C of one seed over time, and the loop gain |L| (largest singular value of
    L = M G' C + S) with |C| over seeds."""
    from turni_lab.experiments.plotting import hose, new_figure, save

    fig, axes = new_figure(3, len(names), width=3.4, height=3.0)
    for j, name in enumerate(names):
        tr = _load(t[name])
        env = t[name]["env"].replace("-v0", "")
        _paths(axes[0, j], tr, f"{env}: {t[name]['title']}\npaths of three seeds, 20,000 steps")
        steps, C = tr["record_steps"], tr["record_C"]  # (K,), (K, R, m, n)
        ax = axes[1, j]
        for a in range(C.shape[2]):
            for b in range(min(C.shape[3], 2)):  # the wheel columns (TurniIR-v0: the IR columns are small)
                ax.plot(steps, C[:, 0, a, b], linewidth=0.9, label=f"C{a + 1}{b + 1}")
        if C.shape[3] > 2:
            ir = np.abs(C[:, 0, :, 2:]).max(axis=(1, 2))
            ax.plot(steps, ir, color="grey", linewidth=0.8, linestyle="--", label="max |C| of the IR columns")
        ax.set_title(f"the controller matrix C of seed {int(tr['seeds'][0])}", fontsize=7)
        ax.set_xlabel("step", fontsize=7)
        ax.set_ylabel("entry of C", fontsize=7)
        ax.tick_params(labelsize=6)
        ax.legend(fontsize=5, ncol=2, loc="lower left")
        ax = axes[2, j]
        hose(ax, steps, tr["record_loop_gain"].T, label="loop gain |L|", color="black", mark_x=False)
        hose(ax, steps, tr["record_c_gain"].T, label="|C|", color="red", hose_color="red", mark_x=False)
        ax.axhline(1.0, color="grey", linewidth=0.5)
        ax.set_title("largest singular values, mean ± std over seeds", fontsize=7)
        ax.set_xlabel("step", fontsize=7)
        ax.set_ylabel("singular value", fontsize=7)
        ax.tick_params(labelsize=6)
        ax.legend(fontsize=5, loc="lower right")
    return save(
        fig, figs / "bootstrap_behaviour.png", "what emerges: paths, the controller matrix, the loop gain"
    )


def fig_commands(t: dict[str, dict[str, Any]], figs: Path, names: list[str]) -> Path:
    """TurniLinear-v0, first seed: the two wheel commands over the last 100 steps (slow modes against
    the period-2 jitter of the delay-1 reading) and det W with |y| over the whole run (cf. Fig. 6.7)."""
    from turni_lab.experiments.plotting import new_figure, save

    fig, axes = new_figure(2, len(names), width=3.3, height=2.6)
    for j, name in enumerate(names):
        tr = _load(t[name])
        ax = axes[0, j]
        y = tr["window_y"][-100:, 0]
        k = np.arange(
            tr["det"].shape[0] * int(tr["block"]) - y.shape[0], tr["det"].shape[0] * int(tr["block"])
        )
        ax.plot(k, y[:, 0], color="purple", linewidth=0.8, label="left wheel y1")
        ax.plot(k, y[:, 1], color="orange", linewidth=0.8, label="right wheel y2")
        ax.set_ylim(-1.1, 1.1)
        ax.set_title(f"{t[name]['title']}\ncommands, the last 100 steps", fontsize=7)
        ax.set_xlabel("step", fontsize=7)
        ax.set_ylabel("command", fontsize=7)
        ax.tick_params(labelsize=6)
        ax.legend(fontsize=5, loc="lower right")
        ax = axes[1, j]
        x = (np.arange(tr["det"].shape[0]) + 0.5) * int(tr["block"])
        ax.plot(x, tr["det"][:, 0], color="black", label="det of the world model")
        ax.plot(x, tr["abs_y"][:, 0], color="green", linewidth=0.8, label="|y| (20-step means)")
        ax.set_ylim(-1.1, 1.1)
        ax.set_title(f"seed {int(tr['seeds'][0])}: the whole run", fontsize=7)
        ax.set_xlabel("step", fontsize=7)
        ax.tick_params(labelsize=6)
        ax.legend(fontsize=5, loc="lower right")
    return save(fig, figs / "bootstrap_commands.png", "TurniLinear-v0: commands and the world model")


def fig_distributions(
    t: dict[str, dict[str, Any]], rows: dict[str, list[dict[str, Any]]], figs: Path
) -> Path:
    """Per configuration, every seed's mean |y|, det, lag-1 autocorrelation and coverage."""
    from turni_lab.experiments.plotting import new_figure, save

    names = list(t)
    keys = (("mean_abs_y", 0.3, "mean |y|"), ("det", 0.5, "det of the world model"),
            ("autocorr", 0.0, "lag-1 autocorrelation of y"),
            ("coverage", 0.5, "coverage of the arena"))  # fmt: skip
    fig, axes = new_figure(1, len(keys), width=3.4, height=0.16 * len(names) + 1.0)
    jitter = np.random.default_rng(0)
    labels = [f"{t[n]['env'].replace('-v0', '')}: {t[n]['title']}" for n in names]
    for ax, (key, target, words) in zip(axes[0], keys, strict=True):
        for i, name in enumerate(names):
            v = np.array([r[key] for r in rows.get(name, [])], dtype=float)
            ax.scatter(v, i + jitter.uniform(-0.2, 0.2, v.size), s=3, alpha=0.6)
        ax.axvline(target, color="grey", linestyle="--", linewidth=0.6)
        ax.set_yticks(range(len(names)))
        ax.set_yticklabels(labels if key == "mean_abs_y" else [], fontsize=5)
        ax.set_title(f"{words}\n(dashed: {target:g})", fontsize=7)
        ax.set_xlabel(words, fontsize=6)
        ax.tick_params(labelsize=6)
        ax.set_ylim(len(names) - 0.5, -0.5)
    return save(fig, figs / "bootstrap_distributions.png", "every seed (last quarter; coverage: whole run)")


def fig_arena(t: dict[str, dict[str, Any]], figs: Path, names: list[str]) -> Path:
    """Paths of the first three seeds of every pymunk configuration."""
    from turni_lab.experiments.plotting import new_figure, save

    cols = 4
    rows_n = (len(names) + cols - 1) // cols
    fig, axes = new_figure(rows_n, cols, width=2.9, height=3.0)
    for k, ax in enumerate(axes.flat):
        if k >= len(names):
            ax.axis("off")
            continue
        name = names[k]
        _paths(ax, _load(t[name]), f"{t[name]['env'].replace('-v0', '')}: {t[name]['title']}")
    return save(fig, figs / "bootstrap_arena.png", "paths in the 1 m arena (coverage grid 10 x 10)")


# -- report ------------------------------------------------------------------------------------------------
def _stat(rows: list[dict[str, Any]], key: str) -> str:
    v = np.array([r[key] for r in rows], dtype=float)
    v = v[np.isfinite(v)]
    return "–" if v.size == 0 else f"{v.mean():.2f}±{v.std():.2f}"


def _median(rows: list[dict[str, Any]], key: str) -> float:
    v = np.array([r[key] for r in rows], dtype=float)
    v = v[np.isfinite(v)]
    return float(np.median(v)) if v.size else float("nan")


def _counts(rows: list[dict[str, Any]]) -> str:
    from agents.behaviour import REGIMES

    return " ".join(f"{k[0]}{sum(r['regime'] == k for r in rows)}" for k in REGIMES)


def _active(rows: list[dict[str, Any]]) -> float:
    return float(np.mean([r["regime"] == "active" for r in rows])) if rows else float("nan")


def per_1000(rows: list[dict[str, Any]], steps: int) -> float:
    """Median wall contacts per 1000 steps."""
    return _median(rows, "contacts") * 1000.0 / steps


def table(t: dict[str, dict[str, Any]], rows: dict[str, list[dict[str, Any]]]) -> list[str]:
    cols = ("det", "mean_abs_y", "var_y", "autocorr", "switching", "entropy", "loop_gain", "c_gain",
            "coverage", "contacts")  # fmt: skip
    head = "| env | configuration | key | regimes a/s/d/q | " + " | ".join(cols) + " | median coverage |"
    lines = [head, "|" + "---|" * (len(cols) + 5)]
    for name, k in t.items():
        rs = rows.get(name, [])
        cov = _median(rs, "coverage")
        lines.append(f"| {k['env']} | {k['title']} | `{name}` | {_counts(rs)} | "
                     + " | ".join(_stat(rs, c) for c in cols)
                     + f" | {'–' if not np.isfinite(cov) else f'{cov:.0%}'} |")  # fmt: skip
    return lines


def target_lines(t: dict[str, dict[str, Any]], rows: dict[str, list[dict[str, Any]]]) -> list[str]:
    """The issue's targets beside the measured numbers (the default controller, passive/BACKPROP)."""
    names = default_names()
    lin, phy, ir = (rows.get(names[e], []) for e in (LIN, PHY, IR))
    brait = rows.get("ir_braitenberg_passive_backprop", [])
    a_lin = _active(lin)
    ok_lin = [r["regime"] == "active" and r["det"] > 0.5 for r in lin]
    lin_met = a_lin >= 0.95 and _median(lin, "det") > 0.5 and _median(lin, "autocorr") > 0
    cov_phy = _median(phy, "coverage")
    a_ir, cov_ir = _active(ir), _median(ir, "coverage")
    steps_ir = t[names[IR]]["steps"]
    return [
        "| target | measured | verdict |",
        "|---|---|---|",
        f"| TurniLinear-v0: >= 95 % of seeds active (mean \\|y\\| > 0.3, var > 0.05), det > 0.5 and lag-1 "
        f"autocorrelation > 0 in the median | active {a_lin:.0%} of {len(lin)} seeds (active with det > 0.5: "
        f"{np.mean(ok_lin) if ok_lin else float('nan'):.0%}); median det {_median(lin, 'det'):.2f}, median "
        f"autocorrelation {_median(lin, 'autocorr'):+.2f} | {'met' if lin_met else 'missed'} |",
        f"| Turni-v0: coverage median >= 50 % | median {cov_phy:.0%}, mean "
        f"{np.nanmean([r['coverage'] for r in phy]) if phy else float('nan'):.0%} of {len(phy)} seeds | "
        f"{'met' if cov_phy >= 0.5 else 'missed'} |",
        f"| TurniIR-v0: >= 50 % of seeds active | {a_ir:.0%} of {len(ir)} seeds | "
        f"{'met' if a_ir >= 0.5 else 'missed'} |",
        f"| TurniIR-v0: coverage median >= 30 % | median {cov_ir:.0%} | "
        f"{'met' if cov_ir >= 0.3 else 'missed'} |",
        f"| TurniIR-v0: contacts per 1000 steps beside the Braitenberg wanderer's | homeokinesis median "
        f"{per_1000(ir, steps_ir):.2f}, Braitenberg median {per_1000(brait, steps_ir):.2f} | reported |",
    ]


def write_report(out: Path, t: dict[str, dict[str, Any]], rows: dict[str, list[dict[str, Any]]],
                 figures: dict[str, Path], seeds: int, seed0: int, quick: bool,
                 wall: float) -> Path:  # fmt: skip
    from dataclasses import asdict

    from agents.learning import LearningParams

    d = asdict(LearningParams())
    defaults = ", ".join(f"{k} = {v}" for k, v in d.items() if k != "ctrl_record")
    lines = [
        "# Bootstrapping: controller and world model learnt together (Fig. 6.2's whole loop)",
        "",
        f"{seeds} seeds per configuration (reporting seeds {seed0}..{seed0 + seeds - 1}; the defaults were "
        f"chosen on seeds {TUNING_SEED0}..{TUNING_SEED0 + 9}), {t[default_names()[LIN]]['steps']} steps on "
        f"TurniLinear-v0, {t[default_names()[PHY]]['steps']} on Turni-v0 and TurniIR-v0"
        f"{' (QUICK smoke run: not the numbers of the issue)' if quick else ''}; wall time {wall:.0f} s. "
        f"The default controller: {defaults}. Measures over the last quarter of each run "
        "(agents/behaviour.py); coverage (10 x 10 cells) and contacts over the whole run. Regimes: a = "
        "active (mean |y| > 0.3, var > 0.05), s = saturated (constant ±1), d = dead (|y| < 0.1), q = "
        "quiet (the rest). Derivations and choices: docs/interpretation/controller.md.",
        "",
        "## The issue's targets (the default controller, passive/BACKPROP)",
        "",
        *target_lines(t, rows),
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
         workers: int | None = None, seed0: int = SEED0, **_: Any) -> Path:  # fmt: skip
    """Run every configuration (resumable), draw the figures, write ``out_dir/report.md``."""
    import time

    from turni_lab.experiments.runner import run_tasks, task_key

    os.environ.setdefault("MPLBACKEND", "Agg")
    out = Path(out_dir)
    seeds = min(seeds, 4) if quick else seeds
    steps, physics_steps = (3000, 1500) if quick else (20000, 20000)
    runs = out / "runs"
    t = plan(runs, seeds, steps, physics_steps, seed0)
    start = time.perf_counter()
    # the pymunk configurations first: they are the slow ones, so the pool's last tasks are short
    order = sorted(t.values(), key=lambda k: (k["env"] == LIN, k["env"] == PHY))
    flat = run_tasks(
        run_config, order, runs, backend=backend, workers=workers, desc="bootstrap configurations"
    )
    wall = time.perf_counter() - start
    by_key: dict[str, list[dict[str, Any]]] = {}
    for row in flat:
        by_key.setdefault(row["task_key"], []).append(row)
    rows = {name: by_key.get(task_key(k), []) for name, k in t.items()}
    figs = out / "figures"
    dn, old = default_names(), issue11_names()
    pymunk = [n for n, k in t.items() if k["env"] != LIN and k["controller"] == "homeokinesis"]
    lin_factor = [dn[LIN], homeo_name(LIN, delay=1), homeo_name(LIN, init="uniform:0.1"), old[LIN]]
    figures = {
        "What emerges: paths, the controller matrix, the loop gain": fig_behaviour(
            t, figs, [dn[PHY], dn[IR], old[PHY]]
        ),
        "TurniLinear-v0: the commands of one seed": fig_commands(t, figs, list(dict.fromkeys(lin_factor))),
        "Every seed": fig_distributions(t, rows, figs),
        "Paths of every pymunk configuration": fig_arena(
            t, figs, pymunk + ["phy_turni_passive_backprop", "ir_braitenberg_passive_backprop"]
        ),
    }
    return write_report(out, t, rows, figures, seeds, seed0, quick, wall)


if __name__ == "__main__":  # pragma: no cover
    import sys

    print(main(Path(sys.argv[1] if len(sys.argv) > 1 else "runs/bootstrap"), quick="--quick" in sys.argv))
