"""Chapter 4 (§4.6) as runnable experiments: Figs 4.10-4.21 as PNGs and ``report.md``.

All sweeps write into one resumable folder ``OUT/runs`` (identical configurations of different figures
run once; a rerun after an interruption continues where it stopped). ``quick`` shrinks seeds, caps and
grids for a smoke run whose numbers mean little.
Claims and verdicts: ``turni_lab/experiments/chapter4_claims.py``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from turni_lab.experiments import plotting as pl
from turni_lab.experiments.report import runs_matrix, select

GIANT, BM, FULL, BP = "backmodelgiant", "backmodel", "backmodel-fullbp", "backprop"
NAMES = {BP: "BACKPROP", GIANT: "BACKMODELGIANT", BM: "BACKMODEL", FULL: "BACKMODELFULLBP"}


def grids(quick: bool) -> dict[str, Any]:
    """The parameter values of every figure (the thesis's where it names them)."""
    if quick:
        return {
            "eta": [0.1, 0.4],
            "eta_bp": [0.1, 0.8],
            "init": [0.01, 0.5],
            "gamma": [0.1, 0.5, 1.0],
            "cap": 1600,
            "cap_bp": (2400, 1600),
            "enc_eta": [0.03, 0.3],
            "enc_init": [0.1, 1.0],
            "enc_cap": 1500,
            "depth": [1, 3],
            "depth_cap": 1500,
            "noise": [0.0, 0.5],
            "sq_cap": 1200,
            "sq_init": [0.1, 1.0],
        }
    return {
        "eta": [0.05, 0.1, 0.2, 0.4],
        "eta_bp": [0.05, 0.1, 0.2, 0.4, 0.8],
        "init": [0.01, 0.1, 0.5, 1.0],
        "gamma": [0.1, 0.3, 0.5, 0.7, 0.9, 0.95, 1.0],
        "cap": 32000,
        "cap_bp": (80000, 40000),
        "enc_eta": [0.01, 0.03, 0.1, 0.3, 0.6],
        "enc_init": [0.01, 0.1, 0.3, 1.0],
        "enc_cap": 22000,
        "depth": [1, 2, 3, 4, 5, 6],
        "depth_cap": 44000,
        "noise": [0.0, 0.1, 0.2, 0.4, 0.6, 0.8, 1.0],
        "sq_cap": 6000,
        "sq_init": [0.001, 0.1, 0.5, 1.0],
    }


def plan(quick: bool, seeds: int) -> list[dict[str, Any]]:
    """Every configuration of chapter 4 (resolved runner tasks), heaviest families first."""
    from turni_lab.experiments.sweeps import grid

    g = grids(quick)
    s = [seeds]
    tasks = grid(
        "parity",
        {
            "n": [4],
            "learner": [GIANT, BM, FULL, BP],
            "init": g["init"],
            "order": ["ordered", "sampled"],
            "eta": g["eta"],
            "cap": [g["cap"]],
            "seeds": s,
        },
    )
    for order, cap in zip(("ordered", "sampled"), g["cap_bp"], strict=True):
        tasks += grid(
            "parity",
            {
                "n": [4],
                "learner": [BP],
                "init": g["init"],
                "order": [order],
                "eta": g["eta_bp"],
                "cap": [cap],
                "seeds": s,
            },
        )
    tasks += grid(
        "parity",
        {
            "n": [4],
            "learner": [GIANT, BM],
            "gamma": g["gamma"],
            "eta": g["eta"],
            "init": [0.1],
            "order": ["ordered"],
            "cap": [g["cap"]],
            "seeds": s,
        },
    )
    tasks += grid(
        "encoder",
        {
            "n": [10],
            "hidden": [5],
            "hidden_layers": [3],
            "learner": [BP, GIANT, BM],
            "eta": g["enc_eta"],
            "init": g["enc_init"],
            "cap": [g["enc_cap"]],
            "seeds": s,
        },
    )
    for rule, eta in ((BP, 0.03), (BM, 0.1), (FULL, 0.03)):  # Fig 4.19's optimal learning rates
        tasks += grid(
            "encoder",
            {
                "n": [10],
                "hidden": [5],
                "hidden_layers": g["depth"],
                "learner": [rule],
                "eta": [eta],
                "init": [0.1, 1.0],
                "cap": [g["depth_cap"]],
                "seeds": s,
            },
        )
    tasks += grid(  # one hidden layer at every learning rate: "the improvement ... is just marginal"
        "encoder",
        {
            "n": [10],
            "hidden": [5],
            "hidden_layers": [1],
            "learner": [BP, BM, FULL],
            "eta": g["enc_eta"],
            "init": [0.1, 1.0],
            "cap": [g["depth_cap"]],
            "seeds": s,
        },
    )
    tasks += grid(
        "square",
        {
            "setting": ["noise"],
            "noise": g["noise"],
            "learner": [BP],
            "init": [1.0],
            "eta": [0.05],
            "cap": [g["sq_cap"]],
            "seeds": s,
        },
    )
    tasks += grid(
        "square",
        {
            "setting": ["noise"],
            "noise": g["noise"],
            "learner": [FULL],
            "init": g["sq_init"][1:],
            "eta": [0.05],
            "cap": [g["sq_cap"]],
            "seeds": s,
        },
    )
    return tasks


def run_all(  # noqa: ANN201
    out: Path,
    quick: bool,
    seeds: int,
    backend: str = "process",
    workers: int | None = None,
    finished_only: bool = False,
):
    """Run (or resume) every sweep of chapter 4; returns all rows. finished_only: run nothing, use the
    configurations already finished in OUT/runs (a partial report of an interrupted run)."""
    from turni_lab.experiments.chapters import rows_of

    return rows_of(plan(quick, seeds), out, backend, workers, finished_only, "chapter 4")


# --- figures -------------------------------------------------------------------------------------------
def _heat(ax, rows, x_key, xs, y_key, ys, title, **cond) -> np.ndarray:  # noqa: ANN001
    """Mean iterations (unsolved at the cap) on a y-x grid; returns the (ny, nx) means."""
    z = np.array([[np.nanmean(runs_matrix(rows, x_key, [x], **{y_key: y}, **cond)) for x in xs] for y in ys])
    pl.surface(ax, xs, ys, z, x_key.replace("_", " "), y_key.replace("_", " "), "iterations")
    ax.set_title(title, fontsize=8)
    return z


def _pooled(rows, key, values, pool_key, pool_values, **cond) -> np.ndarray:  # noqa: ANN001
    """(n_seeds * len(pool_values), len(values)): runs of several values of ``pool_key`` stacked."""
    mats = [runs_matrix(rows, key, values, **{pool_key: p}, **cond) for p in pool_values]
    mats = [m for m in mats if m.size]
    return np.concatenate(mats, axis=0) if mats else np.full((0, len(values)), np.nan)


def figures(out: Path, rows: list[dict[str, Any]], quick: bool) -> list[tuple[str, str]]:
    """Write the PNGs of Figs 4.10-4.19 and 4.21; returns (file, caption) pairs."""
    g = grids(quick)
    par = select(rows, task="parity")
    made = []

    fig, ax = pl.new_figure(1, 2, 4.6)
    for j, (order, cap) in enumerate(zip(("ordered", "sampled"), g["cap_bp"], strict=True)):
        _heat(
            ax[0, j],
            par,
            "eta",
            g["eta_bp"],
            "init",
            g["init"],
            f"BACKPROP, {order}, cap {cap}",
            learner=BP,
            order=order,
            cap=cap,
            gamma=0.5,
        )
    made.append(
        (
            pl.save(fig, out / "fig4_10.png", "Fig 4.10: BACKPROP, 4-Parity, input distribution").name,
            "BACKPROP on 4-Parity: learning rate x init -> iterations; left ordered, right sampled",
        )
    )

    for num, rule in (("4_11", GIANT), ("4_13", BM)):
        fig, ax = pl.new_figure(1, 2, 4.6)
        common = {"learner": rule, "order": "ordered", "init": 0.1, "cap": g["cap"]}
        _heat(
            ax[0, 0], par, "gamma", g["gamma"], "eta", g["eta"], f"{NAMES[rule]}, ordered, init 0.1", **common
        )
        eta = 0.2 if 0.2 in g["eta"] else g["eta"][-1]
        pl.hose(ax[0, 1], g["gamma"], runs_matrix(par, "gamma", g["gamma"], eta=eta, **common))
        ax[0, 1].set(xlabel="partial shift ratio gamma", ylabel="iterations", title=f"slice at eta = {eta}")
        made.append(
            (
                pl.save(
                    fig,
                    out / f"fig{num}.png",
                    f"Fig {num.replace('_', '.')}: {NAMES[rule]}, influence of the partial shift ratio",
                ).name,
                f"{NAMES[rule]}: learning rate x partial shift ratio -> iterations, and a slice",
            )
        )

    for num, rule in (("4_12", GIANT), ("4_14", BM)):
        fig, ax = pl.new_figure(1, 2, 4.6)
        for j, order in enumerate(("ordered", "sampled")):
            _heat(
                ax[0, j],
                par,
                "eta",
                g["eta"],
                "init",
                g["init"],
                f"{NAMES[rule]}, {order}",
                learner=rule,
                order=order,
                cap=g["cap"],
                gamma=0.5,
            )
        made.append(
            (
                pl.save(
                    fig,
                    out / f"fig{num}.png",
                    f"Fig {num.replace('_', '.')}: {NAMES[rule]}, input distribution",
                ).name,
                f"{NAMES[rule]}: learning rate x init -> iterations",
            )
        )

    low = g["init"][0]
    for num, key, values, pool_key, pool, what in (
        ("4_15", "eta", g["eta"], "init", [low], f"learning rate (init {low})"),
        ("4_16", "init", g["init"], "eta", [e for e in g["eta"] if e >= 0.1], "init (0.1 <= eta <= 0.4)"),
    ):
        rules = (BP, GIANT, BM, FULL)
        fig, ax = pl.new_figure(2, 4, 3.2, 2.6)
        for i, order in enumerate(("ordered", "sampled")):
            for j, rule in enumerate(rules):
                runs = _pooled(
                    par, key, values, pool_key, pool, learner=rule, order=order, cap=g["cap"], gamma=0.5
                )
                pl.hose(ax[i, j], values, runs, color=pl.RULE_STYLES[rule]["color"])
                pl.log_x(ax[i, j], values)
                ax[i, j].set(
                    title=f"{NAMES[rule]}, {order}",
                    xlabel=key,
                    ylabel="iterations",
                    ylim=(0, g["cap"] * 1.05),
                )
                ax[i, j].title.set_fontsize(7)
        made.append(
            (
                pl.save(
                    fig,
                    out / f"fig{num}.png",
                    f"Fig {num.replace('_', '.')}: 4-Parity, comparison over {what}",
                ).name,
                f"4-Parity, {what}: rows ordered/sampled; BACKPROP, GIANT, BACKMODEL (+FULLBP)",
            )
        )

    enc = select(rows, task="encoder", hidden_layers=3, cap=g["enc_cap"])
    fig, ax = pl.new_figure(1, 2, 4.6)
    for j, rule in enumerate((BP, BM)):
        _heat(
            ax[0, j],
            enc,
            "eta",
            g["enc_eta"],
            "init",
            g["enc_init"],
            f"{NAMES[rule]}, 10-5-5-5-10",
            learner=rule,
        )
    made.append(
        (
            pl.save(fig, out / "fig4_17.png", "Fig 4.17: Encoder, 3 hidden layers").name,
            "Encoder 10-5-10 with 3 hidden layers: learning rate x init -> iterations",
        )
    )

    fig, ax = pl.new_figure(1, 2, 4.6)
    halves = ([i for i in g["enc_init"] if i <= 0.1], [i for i in g["enc_init"] if i >= 0.3])
    for j, (inits, label) in enumerate(zip(halves, ("low init (<= 0.1)", "high init (>= 0.3)"), strict=True)):
        for rule in (BP, GIANT, BM):
            st = pl.RULE_STYLES[rule]
            pl.hose(
                ax[0, j],
                g["enc_eta"],
                _pooled(enc, "eta", g["enc_eta"], "init", inits, learner=rule),
                label=NAMES[rule],
                color=st["color"],
                linestyle=st["linestyle"],
                hose_color=st["color"],
            )
        pl.log_x(ax[0, j], g["enc_eta"])
        ax[0, j].set(title=label, xlabel="learning rate", ylabel="iterations")
        ax[0, j].legend(fontsize=6)
    made.append(
        (
            pl.save(fig, out / "fig4_18.png", "Fig 4.18: Encoder, 3 hidden layers").name,
            "Encoder, 3 hidden layers: learning rate -> iterations per rule, low / high init",
        )
    )

    deep = select(rows, task="encoder", cap=g["depth_cap"])
    fig, ax = pl.new_figure(1, 2, 4.6)
    for j, init in enumerate((0.1, 1.0)):
        for rule, eta in ((BP, 0.03), (BM, 0.1), (FULL, 0.03)):
            st = pl.RULE_STYLES[rule]
            pl.hose(
                ax[0, j],
                g["depth"],
                runs_matrix(deep, "hidden_layers", g["depth"], learner=rule, eta=eta, init=init),
                label=f"{NAMES[rule]} eta={eta}",
                color=st["color"],
                linestyle=st["linestyle"],
                hose_color=st["color"],
            )
        ax[0, j].set(title=f"init {init}", xlabel="hidden layers", ylabel="iterations")
        ax[0, j].legend(fontsize=6)
    made.append(
        (
            pl.save(fig, out / "fig4_19.png", "Fig 4.19: Encoder 10-5-10, hidden layers").name,
            "Encoder 10-5-10: hidden layers -> iterations (cap 44 000)",
        )
    )

    sq = select(rows, task="square", setting="noise")
    fig, ax = pl.new_figure(1, 2, 4.6)
    panels = ((BP, [1.0], "BACKPROP, init 1.0"), (FULL, g["sq_init"][1:], "BACKMODELFULLBP"))
    for j, (rule, inits, title) in enumerate(panels):
        for k, init in enumerate(inits):
            color = ("black", "tab:red", "tab:green")[k % 3]
            pl.hose(
                ax[0, j],
                g["noise"],
                runs_matrix(sq, "noise", g["noise"], value="val_error", learner=rule, init=init),
                label=f"init {init}",
                color=color,
            )
        ax[0, j].set(title=title, xlabel="noise half-width", ylabel="validation mean squared error")
        ax[0, j].legend(fontsize=6)
    made.append(
        (
            pl.save(fig, out / "fig4_21.png", "Fig 4.21: Square, noisy data").name,
            f"Square: validation MSE after {g['sq_cap']} presentations vs noise",
        )
    )
    return made


def square_extrapolation(out: Path, quick: bool, seeds: int) -> tuple[dict[str, dict[float, Any]], Any]:
    """Fig 4.20: train BACKPROP and BACKMODELFULLBP on Square (eta 0.05, gamma 0.5, 6 000 presentations)
    per init, plot one randomly picked instance each against the target on [-3, 3]; returns per rule and
    init the (inside, outside) test MSEs over seeds (|x| <= 1.5 and > 1.5)."""
    from turni_lab.experiments.sweeps import resolve, train_config
    from worldmodels.tasks import forward_all

    g = grids(quick)
    xs = np.linspace(-3, 3, 150)[:, None]
    inside = np.abs(xs[:, 0]) <= 1.5
    errors: dict[str, dict[float, Any]] = {}
    fig, ax = pl.new_figure(1, 2, 4.6)
    pick = np.random.default_rng(2006)
    for j, rule in enumerate((BP, FULL)):
        errors[rule] = {}
        ax[0, j].plot(xs[:, 0], xs[:, 0] ** 2, color="gray", linewidth=3, alpha=0.5, label="target x^2")
        for k, init in enumerate(g["sq_init"]):
            config = resolve(
                "square",
                {
                    "setting": "extrapolation",
                    "learner": rule,
                    "init": init,
                    "eta": 0.05,
                    "cap": g["sq_cap"],
                    "seeds": seeds,
                },
            )
            _, net, _ = train_config(config)
            y = forward_all(net.spec, net.weights(), xs)[:, :, 0]  # (R, 150)
            se = (y - xs[:, 0] ** 2) ** 2
            errors[rule][init] = (se[:, inside].mean(axis=1), se[:, ~inside].mean(axis=1))
            r = int(pick.integers(net.R))
            ax[0, j].plot(
                xs[:, 0],
                y[r],
                color=("tab:blue", "tab:orange", "tab:green", "tab:red")[k % 4],
                label=f"init {init}",
            )
        ax[0, j].axvspan(-1.5, 1.5, color="c", alpha=0.08)
        ax[0, j].set(title=NAMES[rule], xlabel="x", ylabel="network output", ylim=(-1, 10))
        ax[0, j].legend(fontsize=6)
    pl.save(fig, out / "fig4_20.png", f"Fig 4.20: Square, extrapolation after {g['sq_cap']} presentations")
    return errors, ("fig4_20.png", "Square: network output on [-3, 3] (one random instance per init)")


def main(
    out_dir: Path,
    quick: bool = False,
    seeds: int = 25,
    backend: str = "process",
    workers: int | None = None,
    finished_only: bool = False,
) -> Path:
    """Run chapter 4 (resumable), write Figs 4.10-4.21 and OUT/report.md; returns the report's path.

    finished_only: run no sweep, report on the configurations already finished in OUT/runs."""
    from turni_lab.experiments.chapter4_claims import claims
    from turni_lab.experiments.chapters import measured_with, start
    from turni_lab.experiments.report import write_report
    from turni_lab.experiments.sweeps import code_note

    out, seeds = start(out_dir, quick, seeds)
    rows = run_all(out, quick, seeds, backend, workers, finished_only)
    made = figures(out, rows, quick)
    errors, fig420 = square_extrapolation(out, quick, seeds)
    made.insert(9, fig420)
    intro = (
        f"{measured_with(seeds, quick)} Iterations are pattern presentations; "
        "unsolved runs are counted at the cap. Rows: `runs/results.jsonl`, aggregates: "
        "`runs/summary.json`. Choices: docs/interpretation/experiments.md."
    )
    intro += code_note(rows)
    return write_report(
        out / "report.md",
        "Chapter 4 (§4.6): backward modelling on n-Parity, Encoder, Square",
        intro,
        claims(rows, errors, grids(quick)),
        sorted(made),
    )
