"""The robot chapter (``turni figures --chapter robot``): does active learning buy a better world model for
the behaviour given up? Built on the instrument of :mod:`turni_lab.experiments.wmbench` (issue 19).

Phases, each a set of resumable tasks on the process pool (``OUT/runs/results.jsonl``):

1. **tuning** (passive runs only, seeds :data:`wmbench.TUNE_SEEDS`): the world model's learning rate,
   damping, initial weight scale and class (``residual``: predict the change with an identity skip
   path) from a grid (:func:`wmbench.tuning_grid`), chosen by the passive online model's on-policy MSE,
   then frozen for every method and reporting seed;
2. **methods** on the reporting seeds ``first_seed ..``: passive, every strategy's parameter swept, the
   eps-random sweep, random and (``sb3``) PPO on each curiosity reward, on each setting
   (:data:`wmbench.SETTINGS`; Reacher-v5 with the mujoco extra); also passive with the thesis's model
   (eta 0.1, damping 0.001, init 0.1, no skip path: issue 10's run) for the learner's diagnosis;
3. **matched**: eps-random with eps set to each strategy's measured active fraction.

Writes ``OUT/benchmark.json`` (``{setting: {method: {on_policy_mse, off_policy_mse, jacobian_error,
own_steps, contacts_per_1000, offline_fit_mse, ...}}}``), ``OUT/figures/pareto-<setting>.png`` and
``OUT/report.md`` (tables with the baselines, the figures, the targets and a reading).
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path
from typing import Any

from agents.storage import write_text
from turni_lab.experiments import wmbench as wm

QUICK_NOTE = " --quick (a smoke run: the numbers test nothing)"
FULL: dict[str, Any] = {
    "steps": 3000, "n_probe": 500, "max_seeds": 5, "offline_iter": wm.OFFLINE_ITER, "grid": None
}  # fmt: skip
QUICK: dict[str, Any] = {"steps": 200, "n_probe": 40, "max_seeds": 1, "offline_iter": 30, "grid": 2}
QUICK_SETTINGS = ("TurniIR-v0", "TurniLinear-v0")
QUICK_METHODS = ("passive", "far", "eps_random@0.1")


def check_options(
    methods: list[str] | None = None,
    test_sets: list[str] | None = None,
    probes: int | None = None,
    eps: list[float] | None = None,
    first_seed: int = 0,
    seeds: int = 5,
) -> None:
    """Bad input as a UsageError (one line, exit 2) before any work."""
    import difflib

    from turni_lab.cli.params import UsageError

    for m in methods or []:
        try:
            kind, _ = wm.parse_method(m)
        except ValueError as err:
            raise UsageError(f"--methods: {err}") from None
        if kind == "ppo":
            from agents.rl import missing_extra

            if missing := missing_extra():
                raise UsageError(f"--methods {m}: {missing}")
    for t in test_sets or []:
        if t not in wm.TEST_SETS:
            close = difflib.get_close_matches(t, wm.TEST_SETS, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise UsageError(f"--test-sets: unknown test set {t!r}{hint}; known: {', '.join(wm.TEST_SETS)}")
    if probes is not None and (isinstance(probes, bool) or not isinstance(probes, int) or probes < 1):
        raise UsageError(f"--probes must be an integer >= 1, got {probes!r}")
    for e in eps or []:
        if not (isinstance(e, (int, float)) and 0.0 <= e <= 1.0):
            raise UsageError(f"--eps must be in [0, 1], got {e!r}")
    if isinstance(first_seed, bool) or not isinstance(first_seed, int) or first_seed < 0:
        raise UsageError(f"--first-seed must be an integer >= 0, got {first_seed!r}")
    overlap = sorted(set(range(first_seed, first_seed + seeds)) & set(wm.TUNE_SEEDS))
    if overlap:
        raise UsageError(
            f"--first-seed {first_seed}: reporting seeds {overlap} are tuning seeds "
            f"{list(wm.TUNE_SEEDS)}; choose seeds disjoint from them"
        )


def split(rows: list[dict[str, Any]], phase: str) -> dict[str, list[dict[str, Any]]]:
    """setting -> rows of ``phase``."""
    out: dict[str, list[dict[str, Any]]] = {}
    for r in rows:
        if r["phase"] == phase:
            out.setdefault(r["setting"], []).append(r)
    return out


def main(
    out_dir: Path,
    quick: bool = False,
    seeds: int = 5,
    backend: str = "process",
    workers: int | None = None,
    first_seed: int = 0,
    methods: list[str] | None = None,
    test_sets: list[str] | None = None,
    probes: int | None = None,
    eps: list[float] | None = None,
    settings: list[str] | None = None,
    sb3: bool = False,
    **_: Any,
) -> Path:
    """Run the three phases (resumably), write benchmark.json, the figures and ``OUT/report.md``."""
    from turni_lab.experiments.runner import run_tasks

    size = QUICK if quick else FULL
    seeds = min(int(seeds), size["max_seeds"])
    check_options(methods, test_sets, probes, eps, first_seed, seeds)
    os.environ.setdefault("MPLBACKEND", "Agg")
    out = Path(out_dir)
    steps, n_probe, iters = size["steps"], int(probes or size["n_probe"]), size["offline_iter"]
    settings = list(settings or (QUICK_SETTINGS if quick else wm.SETTINGS))
    missing = [s for s in settings if not wm.available(s)]  # the MuJoCo bodies without the mujoco extra
    settings = [s for s in settings if s not in missing]
    report_seeds = list(range(first_seed, first_seed + seeds))
    tune_seeds = list(wm.TUNE_SEEDS[:1] if quick else wm.TUNE_SEEDS)
    if quick and methods is None:
        methods = list(QUICK_METHODS) + (["ppo"] if sb3 else [])
    extra = [wm.method_name("eps_random", e) for e in eps or []]
    method_list = {
        s: list(dict.fromkeys(wm.methods_of(methods, s in wm.SHORT_LIST, sb3) + extra)) for s in settings
    }
    start = time.perf_counter()

    def run(tasks: list[dict[str, Any]], desc: str) -> list[dict[str, Any]]:
        return run_tasks(wm.run_config, tasks, out / "runs", backend=backend, workers=workers, desc=desc)

    def job(s: str, method: str, model: dict[str, Any], phase: str) -> dict[str, Any]:
        seeds_of = tune_seeds if phase == "tuning" else report_seeds
        return wm.task(s, method, seeds_of, steps, n_probe, model, phase, 0 if phase == "tuning" else iters)

    tuned = sorted(set(wm.TUNE_SETTING[s] for s in settings))
    grid = [(s, m) for s in tuned for m in wm.tuning_grid(s)[: size["grid"]]]
    tune_rows = run([job(s, "passive", m, "tuning") for s, m in grid], "robot: tuning (passive)")
    chosen = {s: wm.choose_model(split(tune_rows, "tuning")[s]) for s in tuned}
    model = {s: chosen[wm.TUNE_SETTING[s]][0] for s in settings}
    tasks = [job(s, m, model[s], "methods") for s in settings for m in method_list[s]]
    tasks += [job(s, "passive", wm.THESIS_MODEL, "thesis") for s in settings]
    rows = run(tasks, "robot: methods")
    stats = {s: wm.summarise(r) for s, r in split(rows, "methods").items()}
    matched = []
    for s in settings:
        done = {float(wm.parse_method(m)[1] or 0.0) for m in stats[s] if m.startswith("eps_random")}
        matched += [
            job(s, wm.method_name("eps_random", e), model[s], "methods")
            for e in wm.matched_eps(stats[s], done)
        ]
    if matched:
        rows += run(matched, "robot: eps-random at matched behaviour")
        stats = {s: wm.summarise(r) for s, r in split(rows, "methods").items()}
    thesis = {s: wm.summarise(r)["passive"] for s, r in split(rows, "thesis").items()}
    wall = time.perf_counter() - start
    bench = wm.benchmark(stats)
    write_text(out / "benchmark.json", json.dumps(bench, indent=1, allow_nan=False) + "\n")
    shown = [e for e in ERRORS if test_sets is None or e[0] in test_sets]
    figures = {
        s: pareto_figure(s, stats[s], out / "figures" / f"pareto-{s.replace('/', '-')}.png", shown)
        for s in settings
    }
    info = {
        "seeds": report_seeds,
        "tune_seeds": tune_seeds,
        "steps": steps,
        "n_probe": n_probe,
        "quick": quick,
        "wall": wall,
        "missing": missing,
        "workers": workers,
    }
    return write_report(out, stats, thesis, chosen, figures, info)


# -- figure ---------------------------------------------------------------------------------------------
ERRORS = (
    ("on_policy", "on-policy MSE"),
    ("off_policy", "off-policy MSE"),
    ("jacobian", "motor Jacobian error (relative)"),
)
COLOURS = {
    "middle": "tab:purple",
    "far": "tab:red",
    "farlimit": "tab:orange",
    "faradapt": "tab:green",
    "eps_random": "tab:grey",
}


def curves(stats: dict[str, dict[str, Any]]) -> dict[str, list[str]]:
    """kind -> its methods, ordered by own steps; eps-random's curve runs from passive (eps 0) to random."""
    out: dict[str, list[str]] = {}
    for m in stats:
        kind = m.split("@")[0]
        if kind in COLOURS:
            out.setdefault(kind, []).append(m)
    if "eps_random" in out:
        out["eps_random"] += [m for m in ("passive", "random") if m in stats]
    return {k: sorted(v, key=lambda m: stats[m]["own_steps"]) for k, v in out.items()}


def pareto_figure(
    setting: str, stats: dict[str, dict[str, Any]], path: Path, errors: list[tuple[str, str]] | None = None
) -> Path:
    """Error on each test set against own steps kept (and contact-free distance, on the robots), as a
    PNG at ``path``."""
    from agents.storage import atomic_write
    from turni_lab.experiments.plotting import pyplot

    fig = draw_pareto(setting, stats, errors)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_write(path) as fh:  # a killed run leaves no half-written PNG
        fig.savefig(fh, dpi=120, format="png")
    pyplot().close(fig)
    return path


def draw_pareto(
    setting: str, stats: dict[str, dict[str, Any]], errors: list[tuple[str, str]] | None = None
) -> Any:
    """The Pareto figure (matplotlib Figure) of :func:`pareto_figure`."""
    from turni_lab.experiments.plotting import new_figure

    xs = [("own_steps", "own steps kept (fraction of the controller's commands)")]
    if stats.get("passive", {}).get("distance_free_per_1000") is not None:
        xs.append(("distance_free_per_1000", "contact-free distance (m per 1000 steps)"))
    errors = list(ERRORS) if errors is None else errors
    fig, axes = new_figure(len(errors), len(xs), width=4.0, height=2.8)
    lines = curves(stats)
    for i, (test, ylabel) in enumerate(errors):
        key = f"online_{test}"
        for j, (xk, xlabel) in enumerate(xs):
            ax = axes[i, j]
            for kind, ms in lines.items():
                pts = [(stats[m][xk], stats[m][key]) for m in ms if stats[m][key] is not None]
                if pts:
                    ax.plot(
                        *zip(*pts, strict=True),
                        "o-" if kind != "eps_random" else "s--",
                        ms=3,
                        lw=1,
                        color=COLOURS[kind],
                        label=kind.replace("_", "-"),
                    )
            for m in (m for m in stats if m.split("@")[0] == "ppo" and stats[m][key] is not None):
                marker = "D" if m == "ppo" else "v"
                ax.plot(stats[m][xk], stats[m][key], marker, ms=5, color="tab:brown", label=m, zorder=4)
            if "passive" in stats and stats["passive"][key] is not None:
                p = stats["passive"]
                ax.plot(p[xk], p[key], "*", ms=10, color="tab:blue", label="passive", zorder=5)
                ax.axhline(p[key] * 0.5, color="tab:blue", ls=":", lw=0.8, label="0.5 x passive")
                if p[f"no_change_{test}"] is not None and test != "jacobian":
                    ax.axhline(p[f"no_change_{test}"], color="black", ls="--", lw=0.8, label="no change")
                if p[f"offline_{test}"] is not None:
                    ax.axhline(
                        p[f"offline_{test}"],
                        color="tab:cyan",
                        ls="-.",
                        lw=0.8,
                        label="offline fit, passive data",
                    )
            if xk == "own_steps":
                ax.axvline(0.8, color="black", ls=":", lw=0.6)
            ax.set_yscale("log")
            ax.set_xlabel(xlabel, fontsize=7)
            ax.set_ylabel(ylabel, fontsize=7)
            ax.tick_params(which="both", labelsize=6)
            ax.set_title(f"{ylabel} against {xlabel.split(' (')[0]}", fontsize=7)
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="center right", fontsize=6, frameon=False)
    fig.suptitle(
        f"{setting}: world-model error against behaviour kept (online model, mean over seeds)", fontsize=8
    )
    legend_share = 1.7 / (4.0 * len(xs) + 1.7)  # inches of the legend column over the figure's width
    fig.set_size_inches(4.0 * len(xs) + 1.7, 2.8 * len(errors))
    # fixed margins (tight_layout measures every log-axis label: seconds per figure on a loaded machine)
    fig.subplots_adjust(left=0.1, right=0.97 - legend_share, bottom=0.07, top=0.93, hspace=0.55, wspace=0.3)
    return fig


# -- report ---------------------------------------------------------------------------------------------
def _f(v: float | None, d: int = 3) -> str:
    return "–" if v is None else f"{v:.{d}g}"


def _ratio(a: float | None, b: float | None) -> float | None:
    return None if a is None or b is None or b == 0 else a / b


def research_check(stats: dict[str, dict[str, Any]], predictor: str = "online") -> list[dict[str, Any]]:
    """Per strategy configuration: the research target's three parts (issue 19): own steps >= 0.8;
    off-policy or Jacobian error <= 0.5 x passive's; and >= 1.5 x better than eps-random at eps = its
    measured active fraction on that measure. ``predictor``: the online model (the target) or the
    offline fit on each method's data (what the data bought)."""
    p = stats.get("passive")
    out: list[dict[str, Any]] = []
    if p is None:
        return out
    for m, s in stats.items():
        if m.split("@")[0] not in wm.STRATEGY_SWEEPS:
            continue
        eps = wm.matched(s["own_steps"])
        e = stats.get(wm.method_name("eps_random", eps))
        row: dict[str, Any] = {"method": m, "own_steps": s["own_steps"], "eps": eps, "met": False}
        for test in ("off_policy", "jacobian"):
            k = f"{predictor}_{test}"
            row[f"{test}_vs_passive"] = _ratio(s[k], p[k])
            row[f"{test}_eps_over_strategy"] = _ratio(e[k], s[k]) if e is not None else None
            ok = (
                s["own_steps"] >= 0.8
                and row[f"{test}_vs_passive"] is not None
                and row[f"{test}_vs_passive"] <= 0.5
                and (row[f"{test}_eps_over_strategy"] or 0) >= 1.5
            )
            row["met"] = row["met"] or ok
        out.append(row)
    return out


def write_report(
    out: Path,
    stats: dict[str, dict[str, dict[str, Any]]],
    thesis: dict[str, dict[str, Any]],
    chosen: dict[str, tuple[dict[str, Any], list[tuple[dict[str, Any], float]]]],
    figures: dict[str, Path],
    info: dict[str, Any],
) -> Path:
    seeds, tune = info["seeds"], info["tune_seeds"]
    lines = [
        "# The robot chapter: does active learning buy a better world model for the behaviour given up?",
        "",
        f"Generated by `turni figures --chapter robot`{QUICK_NOTE if info['quick'] else ''}. "
        f"Reporting seeds {seeds[0]}-{seeds[-1]} ({len(seeds)} per method), tuning seeds "
        f"{', '.join(map(str, tune))} (passive runs only); {info['steps']} steps a run; test sets of "
        f"{info['n_probe']} noise-free transitions per seed from env seeds the runs did not use. "
        f"Wall time of this invocation {info['wall']:.0f} s "
        "(finished tasks are reused from OUT/runs). Numbers: mean over seeds.",
        "",
        "Test sets: **on-policy**, the restricted controller's own transitions; **off-policy**, states of "
        f"the controller's runs with a uniform command applied every {wm.OFF_EVERY}th step; **Jacobian**, "
        "the relative error |J_hat - J|_F / |J|_F of the motor block d x_hat_wheels / d y at the off-policy "
        "inputs (contact-free, outside the dead band) against the truth: TurniLinear-v0's A, TurniIR-v0's "
        "diag(g)(1 - m)/(1 - d) (wheel gains, motor lag, dead band). The thesis's det is the determinant "
        "of that motor Jacobian at the loop's own input: it belongs to the Jacobian test taken on-policy. "
        "Predictors: **online** (the loop's model after the run), **offline** (the same architecture fitted "
        f"offline on the run's own data, full-batch L-BFGS, <= {wm.OFFLINE_ITER} iterations), **ridge** "
        "(linear least squares with a bias on the run's data), **zero**, **no change** (x_hat_{t+1} = x_t); "
        "a diagnostic, **ridge + history**: the ridge fit that also sees the step before (u_t, u_{t-1}), "
        "a model class the loop does not feed (its model sees u_t only): the ceiling of a richer model. "
        "Methods: passive (the controller alone), the strategies (parameter swept), eps-random (the "
        "controller's command replaced by a uniform one on an eps fraction of the steps), random, and "
        "with --sb3 PPO (SB3, MlpPolicy, rollouts of "
        f"{wm.PPO_N_STEPS}) whose only reward is a curiosity of agents.rl (ppo: the shift ||v||, "
        "ppo@error: the error E, of the curiosity wrapper's own model: the setting's MLP with the tuned "
        "eta, damping and init, no skip path); PPO's first transitions then train the benchmark's online "
        "model in order, so every method's online model learns the same way from its own data.",
        "",
        "## The learner, tuned on passive runs only",
        "",
    ]
    for s, (_, table) in chosen.items():
        lines += [
            f"{s}, passive, seeds {', '.join(map(str, tune))}: online on-policy MSE per model "
            "(chosen: the first row; frozen for every method and seed)",
            "",
            "| eta | damping | init scale | hidden units (0: linear) | residual (Δx, skip path) "
            "| on-policy MSE |",
            "|---|---|---|---|---|---|",
        ]
        lines += [
            f"| {m['eta']:g} | {m['damping']:g} | {m.get('init', '0.1')} "
            f"| {m.get('hidden', wm.SETTINGS[s].hidden)} | {m['residual']} | {v:.3g} |"
            for m, v in table
        ]
        lines.append("")
    lines += [
        "On the reporting seeds, passive: the thesis's model (eta 0.1, damping 0.001, no skip path) "
        "against the tuned one, with the baselines (on-policy MSE):",
        "",
        "| setting | no change | thesis model, online | tuned model, online | offline fit | ridge "
        "| ridge + history | no change / tuned online | no change / offline | no change / ridge + history "
        "| tuned online / offline |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for s, st in stats.items():
        p, t = st.get("passive"), thesis.get(s)
        if p is None:
            continue
        lines.append(
            f"| {s} | {_f(p['no_change_on_policy'])} | {_f(t['online_on_policy'] if t else None)} "
            f"| {_f(p['online_on_policy'])} | {_f(p['offline_on_policy'])} | {_f(p['ridge_on_policy'])} "
            f"| {_f(p.get('ridge_history_on_policy'))} "
            f"| {_f(_ratio(p['no_change_on_policy'], p['online_on_policy']), 2)} "
            f"| {_f(_ratio(p['no_change_on_policy'], p['offline_on_policy']), 2)} "
            f"| {_f(_ratio(p['no_change_on_policy'], p.get('ridge_history_on_policy')), 2)} "
            f"| {_f(_ratio(p['online_on_policy'], p['offline_on_policy']), 2)} |"
        )
    if info.get("missing"):
        lines += ["", f"Not run (the mujoco extra is not installed): {', '.join(info['missing'])}."]
    lines += ["", "## Targets", ""] + target_lines(stats) + ["", "## Reading", ""] + reading(stats)
    for s, st in stats.items():
        lines += [
            "",
            f"## {s} (controller: {wm.SETTINGS[s].controller})",
            "",
            "| method | own steps | contacts/1000 | contact-free m/1000 | on-policy: online | offline "
            "| ridge | off-policy: online | offline | Jacobian: online | offline |",
            "|---|---|---|---|---|---|---|---|---|---|---|",
        ]
        p = st.get("passive")
        if p is not None:
            for b in ("zero", "no_change"):
                lines.append(
                    f"| *{b.replace('_', ' ')}* | | | | {_f(p[f'{b}_on_policy'])} | | | "
                    f"{_f(p[f'{b}_off_policy'])} | | {_f(p[f'{b}_jacobian'])} | |"
                )
        for m, v in st.items():
            lines.append(
                f"| {m} | {_f(v['own_steps'])} | {_f(v['contacts_per_1000'])} "
                f"| {_f(v['distance_free_per_1000'])} | {_f(v['online_on_policy'])} "
                f"| {_f(v['offline_on_policy'])} | {_f(v['ridge_on_policy'])} "
                f"| {_f(v['online_off_policy'])} | {_f(v['offline_off_policy'])} "
                f"| {_f(v['online_jacobian'])} | {_f(v['offline_jacobian'])} |"
            )
        lines += ["", f"![{s}: error against behaviour kept]({figures[s].relative_to(out)})", ""]
        for predictor, what in (
            ("online", "the online model: the target"),
            ("offline", "the offline fit on each method's data: what the data bought"),
        ):
            lines += [
                f"Research target per strategy configuration, {what} (own steps >= 0.8; error <= 0.5 x "
                "passive; >= 1.5 x better than eps-random at eps = its active fraction):",
                "",
                "| method | own steps | eps | off-policy / passive | eps-random's / its (>= 1.5?) "
                "| Jacobian / passive | eps-random's / its (>= 1.5?) | met |",
                "|---|---|---|---|---|---|---|---|",
            ]
            for r in research_check(st, predictor):
                lines.append(
                    f"| {r['method']} | {_f(r['own_steps'])} | {r['eps']:g} "
                    f"| {_f(r['off_policy_vs_passive'], 2)} | {_f(r['off_policy_eps_over_strategy'], 2)} "
                    f"| {_f(r['jacobian_vs_passive'], 2)} "
                    f"| {_f(r['jacobian_eps_over_strategy'], 2)} | {'**yes**' if r['met'] else 'no'} |"
                )
            lines.append("")
    path = out / "report.md"
    write_text(path, "\n".join(lines) + "\n")
    return path


def target_lines(stats: dict[str, dict[str, dict[str, Any]]]) -> list[str]:
    """The issue's targets, measured: the instrument's (TurniIR-v0) and the research target's (each)."""
    lines = []
    p = stats.get("TurniIR-v0", {}).get("passive")
    if p is not None:
        a = _ratio(p["no_change_on_policy"], p["online_on_policy"])
        b = _ratio(p["online_on_policy"], p["offline_on_policy"])
        lines.append(
            f"- Instrument (TurniIR-v0, passive, on-policy): online beats no change by {_f(a, 2)} x (target "
            f">= 2: {'met' if a is not None and a >= 2 else 'missed'}); online / offline fit on its own "
            f"data {_f(b, 2)} (target <= 2: {'met' if b is not None and b <= 2 else 'missed'})."
        )
    for s, st in stats.items():
        met_data = [r["method"] for r in research_check(st, "offline") if r["met"]]
        met = [r["method"] for r in research_check(st) if r["met"]]
        lines.append(
            f"- Research target on {s}, online model: "
            + (f"met by {', '.join(met)}." if met else "no strategy configuration meets it.")
            + " At the offline fit on each method's data: "
            + (f"met by {', '.join(met_data)}." if met_data else "none meets it.")
        )
    return lines


def reading(stats: dict[str, dict[str, dict[str, Any]]]) -> list[str]:
    """Per setting: the best strategy keeping >= 80 % of the controller's steps against eps-random at its
    behaviour and passive, online and at the offline fit (generated from the numbers)."""
    lines = []
    for s, st in stats.items():
        rows = [r for r in research_check(st) if r["own_steps"] >= 0.8]
        for test, name in (("off_policy", "off-policy MSE"), ("jacobian", "Jacobian error")):
            ranked = [r for r in rows if r[f"{test}_vs_passive"] is not None]
            if not ranked:
                continue
            best = min(ranked, key=lambda r: r[f"{test}_vs_passive"])
            m, e = best["method"], wm.method_name("eps_random", best["eps"])
            off = st[m][f"offline_{test}"], st["passive"][f"offline_{test}"]
            eps_line = (
                f"{e} (same behaviour) reaches {_f(st[e][f'online_{test}'])}"
                if e in st
                else "eps-random was not run at its behaviour"
            )
            lines.append(
                f"- {s}, {name}: the best strategy keeping >= 80 % of the controller's steps is {m} "
                f"({_f(best['own_steps'], 2)} kept): {_f(st[m][f'online_{test}'])} against passive's "
                f"{_f(st['passive'][f'online_{test}'])} ({_f(best[f'{test}_vs_passive'], 2)} x); {eps_line}. "
                f"At the offline fit on each one's data: {_f(off[0])} against passive's {_f(off[1])}."
            )
    return lines
