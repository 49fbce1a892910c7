"""``turni compare``: every strategy/learner pair over many seeds (thesis chapter 6, Fig. 6.3).

Example (the thesis's five pairs, the default ``--runs``; ``make demo`` adds MIDDLE, FAR, FARLIMIT and
FARADAPT with the learner backmodel-query)::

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
import sys
import time
from typing import Any

from turni_lab.cli.params import check_output, provenance, write_config
from turni_lab.cli.run import (
    TOP_LEVEL,
    add_common_arguments,
    add_force_argument,
    check_controller_env,
    learning_parameters,
    option,
    parameters,
    positive_int,
    read_config,
    trusted_packages,
)

HELP = "compare strategy/learner pairs over many seeds (chapter 6)"
DEFAULT_RUNS = "passive/backprop,passive/backmodel,middle/backmodel,farlimit/backmodel,faradapt/backmodel"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_common_arguments(parser)
    parser.add_argument(
        "--runs",
        default=None,
        help="comma-separated strategy/learner pairs; a strategy with the suffix +gate "
        f"runs with the remedy (--gate, e.g. middle+gate/backmodel). Default: {DEFAULT_RUNS}.",
    )
    parser.add_argument("--seeds", type=int, default=None, help="seeds per pair (K .. K+N-1). Default: 25.")
    parser.add_argument(
        "--first-seed",
        type=int,
        default=None,
        metavar="K",
        help="first seed K: the seeds K .. K+N-1 (a held-out run is one flag). Default: 0.",
    )
    parser.add_argument("--out", default=None, metavar="DIR", help="output folder. Default: runs/compare.")
    parser.add_argument("--backend", default=None, choices=["process", "inline", "ray"],
                        help="where the pairs run: a local process pool, this process, or Ray (a local "
                        "Ray's services listen on all network interfaces). Default: inline (a pair takes "
                        "~1 s; measured faster than a pool here).")  # fmt: skip
    parser.add_argument("--workers", type=int, default=None, help="parallel pairs. Default: the CPU count.")
    parser.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    parser.add_argument("--sb3", action="store_true",
                        help="also compare the world model reached after the same steps by PPO on the "
                        "||v|| and on the E reward and by random actions (experiments.rl_compare; rl extra; "
                        "~20-40 s per PPO run). Writes DIR/sb3/rl_compare.md and .json.")  # fmt: skip
    parser.add_argument("--sb3-seeds", type=int, default=None,
                        help="seeds of the --sb3 comparison. Default: 5.")  # fmt: skip
    add_force_argument(parser)


def check_runs(runs: str) -> str:
    """ValueError for a pair whose +gate has nothing to gate (passive never queries); a doubled +gate
    is refused by agents.strategies.split_gate."""
    for part in (p.strip() for p in runs.split(",")):
        strategy = part.split("/")[0].strip().lower()
        if strategy.startswith("passive+gate"):
            raise ValueError(f"--runs: {part!r}: +gate gates the active queries, and passive makes none")
    return runs


def check_needs(env, controller, cp, lp, pairs, seeds, steps, workers, backend, out, params) -> None:  # noqa: ANN001
    """Before any work: the pairs running at once fit in memory, their traces on the disk of ``out``,
    config.toml can hold every parameter (ValueError naming what does not)."""
    import os

    from agents.storage import check_memory, check_space
    from agents.types import Trace
    from turni_lab.cli.params import config_toml

    physical = env != "TurniLinear-v0"
    one = Trace.empty(1, 1, pose=physical, contact=physical)
    per_step = sum(a.nbytes for a in one.arrays().values())  # bytes per step and seed
    at_once = 1 if backend == "inline" else min(workers or os.cpu_count() or 1, len(pairs))
    what = f"{len(pairs)} pairs x {seeds} seeds x {steps} steps ({per_step} bytes per step and seed)"
    check_memory(at_once * seeds * steps * per_step, f"{what}, {at_once} at once,")
    check_space(out, len(pairs) * seeds * steps * per_step + (1 << 20), f"--out {out} ({what})")
    config_toml(params, "compare")  # UsageError for a value TOML cannot hold


def check_controller_motors(
    env: str, controller: Any, world_params: Any = None, controller_params: Any = None
) -> None:
    """Before any work: ``controller`` can drive ``env``'s motors (a sine's per-motor lists have one value
    per motor, a policy answers in the env's action bounds) and the world parameters apply to it
    (``--sigma`` is the Turni envs' noise), checked on one replica of the env as the pool's workers
    build it; ValueError naming the values and the motor count otherwise."""
    from agents.controllers import per_motor
    from agents.loop import bind_controller
    from agents.world import make_world

    name = getattr(controller, "name", "")
    world = make_world(env, 1, world_params)
    try:
        if name == "sine" and controller_params is not None:  # name the flag whose list does not fit
            n = int(world.n_motors)
            for flag in ("amplitude", "period", "phase"):
                try:
                    per_motor(f"--{flag}", getattr(controller_params, flag), n)
                except ValueError as err:
                    raise ValueError(f"env {env} has {n} motor{'s' * (n != 1)}: {err}") from None
        bind_controller(controller, world)
    finally:
        close = getattr(world, "close", None)
        if callable(close):
            close()


def main(args: argparse.Namespace) -> int:
    from dataclasses import asdict

    from agents.compare import make_task, parse_pairs
    from agents.learning import make_any_controller
    from agents.storage import FolderClaim
    from agents.world import check_env_id, import_gym_packages

    try:
        allowed = {**TOP_LEVEL, "runs": 0, "seeds": 0, "first_seed": 0, "out": 0, "backend": 0, "workers": 0,
                   "sb3_seeds": 0}  # fmt: skip
        config = read_config(args, allowed)
        sp, mp, wp, cp = parameters(args, config)
        gym_packages = import_gym_packages(trusted_packages(args, config))
        env = check_env_id(option(args, config, "env", TOP_LEVEL["env"]))
        controller = option(args, config, "controller", TOP_LEVEL["controller"])
        lp = learning_parameters(args, config)
        built = make_any_controller(controller, cp, lp)
        check_controller_env(getattr(built, "name", ""), env)
        check_controller_motors(env, built, wp, cp)
        runs = option(args, config, "runs", DEFAULT_RUNS)
        if not isinstance(runs, str):
            raise ValueError(
                f"runs must be a string like 'passive/backprop,farlimit/backmodel', got {runs!r}"
            )
        pairs = parse_pairs(check_runs(runs))
        seeds = positive_int("seeds", option(args, config, "seeds", 25))
        first_seed = option(args, config, "first_seed", 0)
        if isinstance(first_seed, bool) or not isinstance(first_seed, int) or first_seed < 0:
            raise ValueError(f"first-seed must be an integer >= 0, got {first_seed!r}")
        steps = positive_int("steps", option(args, config, "steps", TOP_LEVEL["steps"]))
        out = check_output(option(args, config, "out", "runs/compare"), "--out", "dir")
        assert out is not None, "--out has a default (runs/compare), so check_output cannot return None"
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
        params = {"env": env, "controller": controller, "runs": ",".join(f"{s}/{lr}" for s, lr in pairs),
                  "seeds": seeds, "first_seed": first_seed, "steps": steps, "backend": backend,
                  "workers": workers, "sb3_seeds": sb3_seeds, **asdict(sp), **asdict(mp), **asdict(wp),
                  **asdict(cp), **asdict(lp)}  # fmt: skip
        if gym_packages:  # recorded; a --config of it is refused until --gym-packages repeats them
            params["gym_packages"] = ",".join(gym_packages)
        check_needs(env, controller, cp, lp, pairs, seeds, steps, workers, backend, out, params)
        from turni_lab.experiments.runner import check_results

        check_results(out)
        claim = FolderClaim(out, "compare", force=args.force)
    except ValueError as err:
        print(f"turni compare: error: {err}", file=sys.stderr)
        return 2

    from agents.compare import run_pair, summarize_pairs, table, traces_current
    from agents.storage import task_key, write_json
    from agents.summary import basin_line
    from turni_lab.experiments.runner import RESULTS, read_results, run_tasks

    kw = {"learning_params": lp, "gym_packages": gym_packages, "first_seed": first_seed}
    tasks = [
        make_task(env, controller, s, lr, seeds, steps, sp, mp, wp, cp, out / "traces", **kw)
        for s, lr in pairs
    ]
    write_config(out, params, "compare")
    finished = set(read_results(out, repair=False)) if (out / RESULTS).exists() else set()
    reused = [t["label"] for t in tasks if task_key(t) in finished and traces_current(t)]
    start = time.perf_counter()
    from turni_lab.cli.notice import first_compile

    try:
        with first_compile():  # "compiling (once)" when the kernels compile in this process (inline)
            result_rows = run_tasks(run_pair, tasks, out, backend=backend, workers=workers,
                                    desc=f"compare ({seeds} seeds x {steps} steps per pair)",
                                    progress=not args.no_progress, reuse=traces_current)  # fmt: skip
    except KeyboardInterrupt:
        print(f"turni compare: interrupted. Every finished pair is kept: rows in {out / RESULTS}, "
              f"traces in {out / 'traces'}; run the same command again to finish the rest.",
              file=sys.stderr)  # fmt: skip
        return 130
    wall = time.perf_counter() - start
    entries = summarize_pairs(tasks, result_rows)
    summary = {
        "env": env, "controller": controller, "seeds": seeds,
        "seed_range": [first_seed, first_seed + seeds - 1],
        "steps": steps, "wall_seconds": round(wall, 2),
        "reused_pairs": reused,
        "averages": "second half of each run; mean and std over seeds; diverged = count of replicas with a "
                    "non-finite value (excluded from the means)",
        "parameters": params, **provenance(), "runs": entries,
    }  # fmt: skip
    write_json(out / "summary.json", summary)
    print(f"\n{env}, controller {controller}, {seeds} seeds ({first_seed}-{first_seed + seeds - 1}) "
          f"x {steps} "
          "steps per pair "
          f"(second-half averages, mean over seeds):\n")  # fmt: skip
    print(table(entries))
    print("\nHow the seeds split (second-half det; the mean above averages over these groups):")
    for e in entries:
        print("  " + basin_line(e))
    ran = len(tasks) - len(reused)
    note = f" (reused {len(reused)} finished pairs: {', '.join(reused)})" if reused else ""
    print(f"\nwall time {wall:.1f} s for {ran} pairs{note}; wrote {out / 'summary.json'}, "
          f"traces in {out / 'traces'}")  # fmt: skip
    claim.release()  # the rows and traces are written; figures and --sb3 write their own files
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
