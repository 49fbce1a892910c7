"""``turni compare``: every strategy/learner pair over many seeds (thesis chapter 6, Fig. 6.3).

Example (the project's main job, ``make demo``)::

    turni compare --env TurniLinear-v0 --controller turni \\
        --runs passive/backprop,passive/backmodel,middle/backmodel,farlimit/backmodel,faradapt/backmodel \\
        --seeds 25 --steps 20000 --out runs/compare

Prints a table of second-half averages (mean over seeds) and writes ``DIR/summary.json`` (one entry
per pair under ``"runs"``), ``DIR/traces/<strategy>_<learner>.npz`` (per-step traces, each (steps,
seeds)), ``DIR/figures/*.png`` (mean line with a ±std hose over seeds) and ``DIR/results.jsonl`` (one
row per seed; a second run with the same options resumes: finished pairs are not redone). Ctrl-C keeps
every finished pair.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from turni_lab.cli.run import (
    TOP_LEVEL,
    add_common_arguments,
    learning_parameters,
    option,
    parameters,
    positive_int,
    read_config,
)

HELP = "compare strategy/learner pairs over many seeds (chapter 6)"
DEFAULT_RUNS = "passive/backprop,passive/backmodel,middle/backmodel,farlimit/backmodel,faradapt/backmodel"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_common_arguments(parser)
    parser.add_argument(
        "--runs", default=None, help=f"comma-separated strategy/learner pairs. Default: {DEFAULT_RUNS}."
    )
    parser.add_argument("--seeds", type=int, default=None, help="seeds per pair (0 .. N-1). Default: 25.")
    parser.add_argument("--out", default=None, metavar="DIR", help="output folder. Default: runs/compare.")
    parser.add_argument("--backend", default=None, choices=["process", "inline", "ray"],
                        help="where the pairs run: a local process pool, this process, or Ray. "
                        "Default: inline (a pair takes ~1 s; measured faster than a pool here).")  # fmt: skip
    parser.add_argument("--workers", type=int, default=None, help="parallel pairs. Default: the CPU count.")
    parser.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    parser.add_argument("--sb3", action="store_true",
                        help="also compare the world model reached after the same steps by PPO on the "
                        "||v|| and on the E reward and by random actions (experiments.rl_compare; rl extra; "
                        "~20-40 s per PPO run). Writes DIR/sb3/rl_compare.md and .json.")  # fmt: skip
    parser.add_argument("--sb3-seeds", type=int, default=None,
                        help="seeds of the --sb3 comparison. Default: 5.")  # fmt: skip


def main(args: argparse.Namespace) -> int:
    from agents.compare import make_task, parse_pairs
    from agents.learning import make_any_controller
    from agents.world import check_env_id

    try:
        allowed = {**TOP_LEVEL, "runs": 0, "seeds": 0, "out": 0, "backend": 0, "workers": 0, "sb3_seeds": 0}
        config = read_config(args, allowed)
        sp, mp, wp, cp = parameters(args, config)
        env = check_env_id(option(args, config, "env", TOP_LEVEL["env"]))
        controller = option(args, config, "controller", TOP_LEVEL["controller"])
        lp = learning_parameters(args, config)
        make_any_controller(controller, cp, lp)  # validates the name
        pairs = parse_pairs(option(args, config, "runs", DEFAULT_RUNS))
        seeds = positive_int("seeds", option(args, config, "seeds", 25))
        steps = positive_int("steps", option(args, config, "steps", TOP_LEVEL["steps"]))
        out = Path(option(args, config, "out", "runs/compare"))
        backend = option(args, config, "backend", "inline")
        if backend not in ("process", "inline", "ray"):
            raise ValueError(f"backend must be process, inline or ray, got {backend!r}")
        workers = option(args, config, "workers", None)
        if workers is not None:
            positive_int("workers", workers)
        sb3_seeds = positive_int("sb3-seeds", option(args, config, "sb3_seeds", 5))
        if args.sb3:
            from agents.rl import missing_extra

            if missing := missing_extra():
                raise ValueError(f"--sb3: {missing}")
    except ValueError as err:
        print(f"turni compare: error: {err}", file=sys.stderr)
        return 2

    from agents.compare import run_pair, summarize_pairs, table
    from turni_lab.experiments.runner import RESULTS, run_tasks
    from turni_lab.experiments.summary import finite_or_none

    tasks = [
        make_task(env, controller, s, lr, seeds, steps, sp, mp, wp, cp, out / "traces", learning_params=lp)
        for s, lr in pairs
    ]
    start = time.perf_counter()
    try:
        result_rows = run_tasks(run_pair, tasks, out, backend=backend, workers=workers,
                                desc=f"compare ({seeds} seeds x {steps} steps per pair)",
                                progress=not args.no_progress)  # fmt: skip
    except KeyboardInterrupt:
        print(f"turni compare: interrupted. Every finished pair is kept: rows in {out / RESULTS}, "
              f"traces in {out / 'traces'}; run the same command again to finish the rest.",
              file=sys.stderr)  # fmt: skip
        return 130
    wall = time.perf_counter() - start
    entries = summarize_pairs(tasks, result_rows)
    summary = {
        "env": env, "controller": controller, "seeds": seeds, "steps": steps, "wall_seconds": round(wall, 2),
        "averages": "second half of each run; mean and std over seeds; diverged = count of replicas with a "
                    "non-finite value (excluded from the means)",
        "runs": entries,
    }  # fmt: skip
    out.mkdir(parents=True, exist_ok=True)
    (out / "summary.json").write_text(json.dumps(finite_or_none(summary), indent=1) + "\n")
    print(f"\n{env}, controller {controller}, {seeds} seeds x {steps} steps per pair "
          f"(second-half averages, mean over seeds):\n")  # fmt: skip
    print(table(entries))
    print(f"\nwall time {wall:.1f} s; wrote {out / 'summary.json'}, traces in {out / 'traces'}")
    if not args.no_figures:
        from turni_lab.experiments.chapter6 import plot_pairs

        paths = plot_pairs(entries, out / "figures", title=f"{env}, controller {controller}")
        print(f"figures: {', '.join(str(p) for p in paths)}")
    if args.sb3:
        from turni_lab.experiments import rl_compare

        report = rl_compare.main(out / "sb3", seeds=sb3_seeds, steps=steps, envs=(env,))
        print(report.read_text())
        print(f"wrote {report}")
    return 0
