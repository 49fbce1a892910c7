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
from pathlib import Path

HELP = "reproduce the thesis's figures and write a report"
CHAPTERS = {
    4: "turni_lab.experiments.chapter4",
    5: "turni_lab.experiments.chapter5",
    6: "turni_lab.experiments.chapter6",
    "robot": "turni_lab.experiments.robot",  # Fig. 6.1's robot: TurniIR-v0 (issue 10)
}


def _chapter(text: str) -> int | str:
    return int(text) if text.strip().isdigit() else text.strip()


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--chapter", type=_chapter, required=True, help="4, 5, 6 or robot (TurniIR-v0, Fig. 6.1's robot)"
    )
    parser.add_argument("--out", type=Path, required=True, help="output folder (PNGs, report.md, runs/)")
    parser.add_argument("--quick", action="store_true", help="tiny grids, caps and seeds: a smoke run")
    parser.add_argument("--seeds", type=int, default=25, help="runs per configuration. Default: 25 (thesis).")
    parser.add_argument("--backend", default="process", help="process (default), ray or inline")
    parser.add_argument(
        "--workers", type=int, default=None, help="parallel workers (default: os.cpu_count())"
    )
    parser.add_argument(
        "--finished-only",
        action="store_true",
        help="run nothing: figures and report from the configurations already finished in OUT/runs (4, 5)",
    )
    parser.add_argument(
        "--sb3",
        action="store_true",
        help="chapter 6: also compare the strategies with PPO curiosity and random actions "
        "(experiments.rl_compare, the rl extra; ~6 min per env) into OUT/sb3, the report's last section",
    )


def main(args: argparse.Namespace) -> int:
    if args.chapter not in CHAPTERS:
        print(
            f"turni figures: error: --chapter must be one of 4, 5, 6, robot, got {args.chapter}",
            file=sys.stderr,
        )
        return 2
    if args.seeds < 1:
        print(f"turni figures: error: --seeds must be >= 1, got {args.seeds}", file=sys.stderr)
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
    if args.finished_only and args.chapter == 6:
        print("turni figures: error: --finished-only is for chapters 4 and 5 (chapter 6 reuses finished "
              "configurations anyway)", file=sys.stderr)  # fmt: skip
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
    kwargs = {"quick": args.quick, "seeds": args.seeds, "backend": args.backend, "workers": args.workers}
    if args.chapter in (4, 5):
        kwargs.update(finished_only=args.finished_only)
    else:
        kwargs.update(sb3=args.sb3)
    try:
        report = module.main(args.out, **kwargs)
    except KeyboardInterrupt:
        return 130
    except ImportError as err:  # e.g. the ray extra
        print(f"turni figures: error: {err}", file=sys.stderr)
        return 2
    print(f"chapter {args.chapter}: wrote {report} in {time.perf_counter() - start:.0f} s", file=sys.stderr)
    return 0
