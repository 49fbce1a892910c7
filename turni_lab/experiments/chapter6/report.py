"""``report.md`` of chapter 6 and ``main``: run every configuration, draw the figures, write the report."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from agents.storage import write_text
from turni_lab.experiments.chapter6.claims import claims
from turni_lab.experiments.chapter6.figures import fig_6_3, fig_6_4, fig_6_5, fig_6_6, fig_6_7
from turni_lab.experiments.chapter6.investigations import headline, investigations
from turni_lab.experiments.chapter6.measures import _key
from turni_lab.experiments.chapter6.plan import HIGH_DAMPING, plan


def _cell(text: str) -> str:
    """Text for a markdown table cell: pipes escaped, one line."""
    return " ".join(text.replace("|", "\\|").split())


def sb3_section(out: Path) -> list[str]:
    """The SB3 comparison (issue 6, experiments.rl_compare) if it was run into ``out/sb3``, else how to."""
    rl = out / "sb3" / "rl_compare.md"
    if rl.exists():
        return ["", rl.read_text()]
    how = f"`turni figures --chapter 6 --sb3 --out {out}`"
    return ["", "## The strategies against PPO curiosity and random actions", "",
            f"Not run for this report: {how} adds it here (~6 min per env).", ""]  # fmt: skip


def write_report(out: Path, t: dict[str, dict[str, Any]], rows: list[dict[str, Any]],
                 figures: dict[str, Path], seeds: int, steps: int, quick: bool,
                 wall: float, basin_lines: list[str] | None = None, first_seed: int = 0) -> Path:  # fmt: skip
    found = claims(t, rows)
    n_ok = sum(v == "reproduces" for c in found.values() for _, _, v in c)
    n_all = sum(len(c) for c in found.values())
    lines = [
        "# Chapter 6 reproduced: active learning in the sensorimotor loop (TurniLinear-v0)",
        "",
        f"{seeds} seeds x {steps} steps per configuration (seeds {first_seed}-{first_seed + seeds - 1})"
        f"{' (quick run: numbers are rough)' if quick else ''}; "
        f"{len({_key(v) for v in t.values()})} configurations ({wall:.0f} s in this invocation; finished "
        "configurations in runs/ are reused). Seed sets: the remedies were tuned on seeds 0-99 (the gate) "
        "and 1000-1099 (issue 20's review); issue 20's grid reports on 5000-5099 (`--first-seed` moves this "
        "report's seeds). Measures are second-half "
        "averages per seed, then mean ± std over seeds; det = det W (1: W = A, 0: W = W_deg). Defaults "
        "unless a figure varies them: damping 0.001, alpha 0.1, rho 0.1, k 10 (pause 1), beta 0.01 "
        "(rho_0 = rho), "
        "eta 0.1, gamma 0.5, white Gaussian noise sigma 0.05, Turni controller omega 0.1 rad/step, "
        f"tabula rasa init 0.1 (uniform). High damping = {HIGH_DAMPING}. "
        "Choices: docs/interpretation/loop.md.",
        "",
        f"**{n_ok} of {n_all} claims reproduce.** Each test below was fixed before the numbers were seen "
        "(one later change made a verdict stricter: 'marginal' for differences under 5 %). One reading was "
        "decided by a claim: FARLIMIT's pause after k active steps is one step, because with 'disabled until "
        "the shift drops' the Fig. 6.5 text (low threshold ~ MIDDLE) cannot hold (measured active fraction "
        "0.002 at rho 0.001); docs/interpretation/loop.md, 'FARLIMIT'.",
        "",
        *headline(t, rows),
    ]
    captions = {
        "6.3": "Model and behaviour of Turni: passive BACKPROP / BACKMODEL, MIDDLE, FARLIMIT",
        "6.4": "det W for damping none / 0.001 / high (passive, MIDDLE, FARLIMIT)",
        "6.5": "FARLIMIT for different thresholds rho",
        "6.6": "FARADAPT, slow (beta 0.01) and fast (beta 0.1) adaptation, with the threshold",
        "6.7": "FARADAPT with the Turni and the Straight controller",
    }
    for fig, items in found.items():
        image = figures[fig].relative_to(out)
        lines += [f"## Fig. {fig}: {captions[fig]}", "", f"![Fig. {fig}]({image})", "",
                  "| thesis claim | measured | verdict |", "|---|---|---|"]  # fmt: skip
        lines += [f"| {_cell(claim)} | {_cell(measured)} | {verdict} |" for claim, measured, verdict in items]
        lines.append("")
    lines += ["## Investigations", ""] + investigations(t, rows, seeds) + (basin_lines or [])
    lines += sb3_section(out)
    path = out / "report.md"
    write_text(path, "\n".join(lines) + "\n")  # atomically
    return path


def main(out_dir: Path, quick: bool = False, seeds: int = 25, backend: str = "process",
         workers: int | None = None, sb3: bool = False, basins: bool = False,
         first_seed: int = 0) -> Path:  # fmt: skip
    """Run every chapter-6 configuration, draw Figs 6.3-6.7 and write ``out_dir/report.md`` (returned).

    sb3: also run the comparison with PPO curiosity and random actions (experiments.rl_compare, the rl
    extra) into ``out_dir/sb3``; its report becomes the last section (a finished one is reused).
    basins: also run (or resume) the basin map (chapter6.basins, 100 seeds per strategy and cell, ~5 min
    on 2 cores) into ``out_dir/basins``. Without it the report includes the cells already finished there
    and says which were run; with none, how to run it. first_seed K: every run (and the basin map) on the
    seeds K .. K+N-1, so a held-out report is one flag; the report names the seeds.
    """
    import time

    from agents.compare import run_pair, traces_current
    from turni_lab.experiments.runner import run_tasks

    os.environ.setdefault("MPLBACKEND", "Agg")
    out = Path(out_dir)
    steps = 4000 if quick else 20000
    seeds = min(seeds, 5) if quick else seeds
    runs = out / "runs"
    t = plan(runs, seeds, steps, first_seed)
    unique = list({_key(task): task for task in t.values()}.values())
    start = time.perf_counter()
    rows = run_tasks(
        run_pair, unique, runs, backend=backend, workers=workers, desc="chapter 6 configurations",
        reuse=traces_current,  # a finished pair whose trace file another configuration overwrote is redone
    )  # fmt: skip
    wall = time.perf_counter() - start
    figs = out / "figures"
    figures = {"6.3": fig_6_3(t, figs), "6.4": fig_6_4(t, figs), "6.5": fig_6_5(t, rows, figs),
               "6.6": fig_6_6(t, figs), "6.7": fig_6_7(t, figs)}  # fmt: skip
    if sb3:
        from turni_lab.experiments import rl_compare

        rl_compare.main(out / "sb3", quick=quick, seeds=min(seeds, 5))
    from turni_lab.experiments.chapter6 import drift

    basin_lines = drift.report_lines(out, figs) + basin_map(
        out, quick, backend, workers, run=basins, first_seed=first_seed
    )
    return write_report(out, t, rows, figures, seeds, steps, quick, wall, basin_lines, first_seed)


def basin_map(out: Path, quick: bool, backend: str, workers: int | None, run: bool = True,
              first_seed: int = 0) -> list[str]:  # fmt: skip
    """The basin map (chapter6.basins) in ``out/basins``: its figure and the report's section.

    run: run (or resume) it first; otherwise only the cells already finished in ``out/basins`` are shown
    (the section says how many seeds and steps they had), or a line saying how to run it.
    """
    from turni_lab.experiments.chapter6 import basins
    from turni_lab.experiments.runner import read_results

    seeds, steps = (5, 2000) if quick else (100, 20000)
    v0_seeds, v0_steps = (2, 300) if quick else (20, 10000)  # pymunk: ~50x the linear world's cost
    if run:
        basins.run(out / "basins", seeds, steps, backend, workers, first_seed=first_seed)
        basins.run(
            out / "basins", v0_seeds, v0_steps, backend, workers, env="Turni-v0", first_seed=first_seed
        )
        basins.run_escape(out / "basins" / "escape", *((5, 1000) if quick else (20, 5000)))
    rows = [r for rs in read_results(out / "basins", repair=False).values() for r in rs]
    linear = [r for r in rows if r.get("env") == "TurniLinear-v0"]
    how = f"`turni figures --chapter 6 --basins --out {out}`"
    if not linear:
        return ["### The basin map: which seeds end wrong-signed", "",
                f"Not run for this report: {how} runs it (100 seeds x 20,000 steps per strategy and cell, "
                "~5 min on 2 cores, resumable) and adds it here.", ""]  # fmt: skip
    seed_text, step_text = _sizes(linear)  # as run: "100", or "5-100" when runs differ
    tab = basins.table(linear)
    image = basins.figure(tab, out / "figures" / "basin_map.png")
    v0_rows = [r for r in rows if r.get("env") == "Turni-v0"]
    v0 = basins.table(v0_rows, env="Turni-v0").get("default") if v0_rows else None
    lines = basins.report_lines(tab, str(image.relative_to(out)), seed_text, step_text, v0)
    lo, hi = min(r["seed"] for r in linear), max(r["seed"] for r in linear)
    lines.insert(2, f"Seeds {lo}-{hi} (`--first-seed` moves them; the gate was fixed on seeds 0-99).")
    lines.insert(3, "")
    if not run:
        lines.insert(2, "")
        lines.insert(2, f"(Read from {out / 'basins'}, finished by an earlier {how}: {len(tab)} of "
                     f"{len(basins.cells())} cells.)")  # fmt: skip
    if v0:
        v0_seed_text, v0_step_text = _sizes(v0_rows)
        lines.insert(-1, f"(Turni-v0 row: {v0_seed_text} seeds x {v0_step_text} steps; the pymunk loop is "
                     "the reference path, ~50x slower than the compiled linear world.)")  # fmt: skip
    escape = [r for rs in read_results(out / "basins" / "escape", repair=False).values() for r in rs]
    return lines + basins.escape_lines(escape)


def _sizes(rows: list[dict[str, Any]]) -> tuple[str, str]:
    """The seeds and steps per cell the rows were run with ("100", or "5-100" when runs differ)."""
    out = []
    for key in ("seeds", "steps"):
        vals = sorted({int(r[key]) for r in rows})
        out.append(str(vals[0]) if len(vals) == 1 else f"{vals[0]}-{vals[-1]}")
    return out[0], out[1]
