"""Benchmarks of every part, each compared against a peer measured in the same run.

Every section is a module ``<package>/benchmark.py`` with ``SECTION`` (a name) and
``run(quick: bool) -> dict[str, float]`` returning flat, named figures such as
``worldmodels/backprop/4-6-1/R1000/us_per_presentation``. This command prints them and writes one flat
JSON object (``--json FILE``).
"""

from __future__ import annotations

import argparse
import importlib
import platform
import time

SECTIONS: dict[str, str] = {
    "worldmodels": "worldmodels.benchmark",
    "envs": "turni_env.benchmark",
    "loop": "agents.benchmark",
    "controller": "agents.learning_benchmark",
    "sweeps": "turni_lab.experiments.benchmark",
    "basins": "turni_lab.experiments.chapter6.benchmark",
    "rl": "agents.rl_benchmark",
    "files": "agents.storage_benchmark",
}
HELP = "benchmarks: print figures and write them as JSON"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--json", metavar="FILE", default=None, help="write the figures as one flat JSON object"
    )
    parser.add_argument(
        "--only",
        default=",".join(SECTIONS),
        help=f"comma-separated sections to run, of {', '.join(SECTIONS)}. Default: all.",
    )
    parser.add_argument(
        "--quick", action="store_true", help="smaller sizes for a smoke run (figures are noisier)"
    )


def main(args: argparse.Namespace) -> int:
    from agents.storage import write_json
    from turni_lab.cli.params import UsageError

    wanted = list(dict.fromkeys(s.strip() for s in args.only.split(",") if s.strip()))  # each once
    if not wanted:
        raise UsageError(f"--only: expected sections of {', '.join(SECTIONS)}, got {args.only!r}")
    unknown = [s for s in wanted if s not in SECTIONS]
    if unknown:
        import difflib

        hints = [m for s in unknown for m in difflib.get_close_matches(s, list(SECTIONS), n=1)]
        hint = f" (did you mean {', '.join(hints)}?)" if hints else ""
        raise UsageError(f"--only: unknown sections {', '.join(unknown)}; known: {', '.join(SECTIONS)}{hint}")
    figures: dict[str, object] = {
        "meta/python": platform.python_version(),
        "meta/machine": platform.machine(),
        "meta/quick": bool(args.quick),
    }
    for section in wanted:
        module = importlib.import_module(SECTIONS[section])
        start = time.perf_counter()
        result = module.run(quick=args.quick)
        figures.update(result)
        figures[f"meta/{section}/seconds"] = round(time.perf_counter() - start, 2)
        for key, value in result.items():
            print(f"{key:70s} {value:.4g}" if isinstance(value, float) else f"{key:70s} {value}")
        if (
            args.json
        ):  # written after every section (atomically, strict JSON): a long run keeps what it measured
            write_json(args.json, dict(sorted(figures.items())))
    if args.json:
        print(f"wrote {args.json}")
    return 0
