"""Reproduce the thesis's figures of one chapter as PNGs, with a report.md of claims and measurements.

Chapter 4: Figs 4.10-4.21 (n-Parity, Encoder, Square); chapter 5: Figs 5.2-5.4 (PROPSELECTION,
queries); chapter 6: the sensorimotor-loop figures (experiments.chapter6). Sweeps are resumable: run
the same command again after an interruption and finished configurations are not redone.
"""

from __future__ import annotations

import argparse
import importlib
import sys
import time

HELP = "reproduce the thesis's figures and write a report"
CHAPTERS = {
    4: "turni_lab.experiments.chapter4",
    5: "turni_lab.experiments.chapter5",
    6: "turni_lab.experiments.chapter6",
    "robot": "turni_lab.experiments.robot",  # Fig. 6.1's robot: TurniIR-v0 (issue 10)
    "bootstrap": "turni_lab.experiments.bootstrap",  # issue 11: controller and model learnt together
    "bodies": "turni_lab.experiments.bodies",  # issue 18: Gymnasium's continuous-control bodies
}


def _chapter(text: str) -> int | str:
    """4, 5, 6 as numbers, any other name as given (checked in main)."""
    return int(text) if text.strip().isdigit() else text.strip().lower()


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--chapter",
        type=_chapter,
        default=None,
        help="4, 5, 6, robot (TurniIR-v0, Fig. 6.1's robot), bootstrap (learnt controllers) or bodies "
        "(Gymnasium's continuous-control envs, the mujoco extra); required",
    )
    parser.add_argument("--out", default=None, help="output folder (PNGs, report.md, runs/; required)")
    parser.add_argument(
        "--quick", action="store_true", default=None, help="tiny grids, caps and seeds: a smoke run"
    )
    parser.add_argument(
        "--config",
        metavar="FILE",
        default=None,
        help="TOML file of these options (e.g. OUT/config.toml; the command line wins)",
    )
    parser.add_argument(
        "--seeds", type=int, default=None, help="runs per configuration. Default: 25 (thesis)."
    )
    parser.add_argument("--first-seed", type=int, default=None, metavar="K",
                        help="chapter 6: the seeds K .. K+N-1 (the chapter's runs and the basin map; a "
                        "held-out run is one flag). Default: 0.")  # fmt: skip
    parser.add_argument("--backend", default=None,
                        help="process (default), ray (a local Ray's services listen on all network "
                        "interfaces) or inline")  # fmt: skip
    parser.add_argument(
        "--workers", type=int, default=None, help="parallel workers (default: os.cpu_count())"
    )
    parser.add_argument(
        "--finished-only",
        action="store_true",
        default=None,
        help="run nothing: figures and report from the configurations already finished in OUT/runs (4, 5)",
    )
    parser.add_argument(
        "--sb3",
        action="store_true",
        default=None,
        help="chapter 6: also compare the strategies with PPO curiosity and random actions "
        "(experiments.rl_compare, the rl extra; ~6 min per env) into OUT/sb3, the report's last section",
    )
    parser.add_argument(
        "--basins",
        action="store_true",
        default=None,
        help="chapter 6: also run (or resume) the basin map, which seeds end wrong-signed (100 seeds x "
        "20,000 steps per strategy and cell, ~5 min on 2 cores) into OUT/basins. Without it the report "
        "shows the cells already finished there, or says how to run it",
    )


OPTIONS = {"chapter": (object, ...), "out": (str, ...), "quick": (bool, False), "seeds": (int, 25),
           "first_seed": (int, 0), "backend": (str, "process"), "workers": (int, None),
           "finished_only": (bool, False), "sb3": (bool, False), "basins": (bool, False)}  # fmt: skip


def main(args: argparse.Namespace) -> int:
    from turni_lab.cli.params import apply_config, check_output

    apply_config(args, OPTIONS)  # UsageError: one line, exit 2 (turni_lab.cli.cli)
    args.out = check_output(args.out, "--out", "dir")
    args.chapter = _chapter(str(args.chapter))
    if args.chapter not in CHAPTERS:
        print(
            "turni figures: error: --chapter must be one of 4, 5, 6, robot, bootstrap, bodies, "
            f"got {args.chapter}",
            file=sys.stderr,
        )
        return 2
    if args.seeds < 1:
        print(f"turni figures: error: --seeds must be >= 1, got {args.seeds}", file=sys.stderr)
        return 2
    if args.first_seed < 0:
        print(f"turni figures: error: --first-seed must be >= 0, got {args.first_seed}", file=sys.stderr)
        return 2
    if args.first_seed and args.chapter != 6:
        print(f"turni figures: error: --first-seed is for chapter 6, got --chapter {args.chapter}",
              file=sys.stderr)  # fmt: skip
        return 2
    if args.backend not in ("process", "ray", "inline"):
        print(
            f"turni figures: error: --backend must be process, ray or inline, got {args.backend!r}",
            file=sys.stderr,
        )
        return 2
    if args.workers is not None and args.workers < 1:
        print(f"turni figures: error: --workers must be >= 1, got {args.workers}", file=sys.stderr)
        return 2
    if args.sb3 and args.chapter not in (6, "robot"):
        print(f"turni figures: error: --sb3 is for chapter 6, got --chapter {args.chapter}", file=sys.stderr)
        return 2
    if args.basins and args.chapter != 6:
        print(
            f"turni figures: error: --basins is for chapter 6, got --chapter {args.chapter}", file=sys.stderr
        )
        return 2
    if args.finished_only and args.chapter == 6:
        print("turni figures: error: --finished-only is for chapters 4 and 5 (chapter 6 reuses finished "
              "configurations anyway)", file=sys.stderr)  # fmt: skip
        return 2
    if args.finished_only:
        from turni_lab.experiments.runner import RESULTS, read_results

        if not (args.out / "runs" / RESULTS).exists() or not read_results(args.out / "runs", repair=False):
            print(
                f"turni figures: error: --finished-only: no finished configurations in "
                f"{args.out / 'runs' / RESULTS} (run without --finished-only first)",
                file=sys.stderr,
            )
            return 2
    if args.sb3:
        from agents.rl import missing_extra

        if missing := missing_extra():
            print(f"turni figures: error: --sb3: {missing}", file=sys.stderr)
            return 2
    name = CHAPTERS[args.chapter]
    try:
        module = importlib.import_module(name)
    except ModuleNotFoundError as err:
        if err.name != name:
            raise
        print(
            f"turni figures: error: chapter {args.chapter} is not available ({name} is missing)",
            file=sys.stderr,
        )
        return 2
    start = time.perf_counter()
    from turni_lab.cli.params import write_config

    if not args.finished_only:
        write_config(args.out, {name: getattr(args, name) for name in OPTIONS if name != "out"}, "figures")
    kwargs = {"quick": args.quick, "seeds": args.seeds, "backend": args.backend, "workers": args.workers}
    if args.chapter in (4, 5):
        kwargs.update(finished_only=args.finished_only)
    else:
        kwargs.update(sb3=args.sb3)
        if args.chapter == 6:
            kwargs.update(basins=args.basins, first_seed=args.first_seed)
    try:
        report = module.main(args.out, **kwargs)
    except KeyboardInterrupt:
        return 130
    except ImportError as err:  # e.g. the ray extra
        print(f"turni figures: error: {err}", file=sys.stderr)
        return 2
    print(f"chapter {args.chapter}: wrote {report} in {time.perf_counter() - start:.0f} s", file=sys.stderr)
    return 0
