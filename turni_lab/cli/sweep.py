"""Sweep a parameter grid of a chapter-4/5 task (n-Parity, Encoder, Square) on a process pool or Ray.

Every parameter flag takes a comma-separated list; the full grid (cartesian product) runs, one task per
configuration with all its seeds batched in one process. Rows go to OUT/results.jsonl as each task
finishes (rerun the same command to resume), the per-configuration aggregate to OUT/summary.json.

Example: turni sweep parity --n 4 --learner backprop,backmodel-fullbp --eta 0.05,0.1,0.2,0.4
         --init 0.01,0.1 --order ordered,sampled --seeds 25 --cap 32000 --out runs/parity4
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

HELP = "sweep a parameter grid of the chapter-4/5 tasks (process pool or Ray)"
_TASKS = ("parity", "encoder", "square")


def _groups():  # noqa: ANN202 - the parameter dataclasses, imported lazily (numba) only when run
    from turni_lab.experiments.sweeps import GROUPS, TASK_PARAMS
    from worldmodels.selection import QueryParams

    return TASK_PARAMS, (*GROUPS, QueryParams)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from turni_lab.cli.params import add_dataclass_arguments

    task_params, groups = _groups()
    parser.add_argument(
        "task", choices=_TASKS, help="the task: parity (§4.6.2), encoder (§4.6.3), square (§4.6.4)"
    )
    seen: set[str] = set()
    for cls in (*task_params.values(), *groups):
        names = {f.name for f in dataclasses.fields(cls)}
        group = parser.add_argument_group(cls.__name__, (cls.__doc__ or "").splitlines()[0])
        add_dataclass_arguments(group, cls, lists=True, skip=tuple(seen | {"seeds"}))
        seen |= names
    parser.add_argument(
        "--seeds", type=int, default=None, help="runs per configuration (thesis: 25). Default: 25."
    )
    parser.add_argument("--out", type=Path, required=True, help="output folder (results.jsonl, summary.json)")
    parser.add_argument("--backend", default="process", help="process (default), ray or inline")
    parser.add_argument("--address", default=None, help="Ray cluster address (with --backend ray)")
    parser.add_argument(
        "--workers", type=int, default=None, help="parallel workers (default: os.cpu_count())"
    )
    parser.add_argument("--dry-run", action="store_true", help="print the grid size and exit")
    from turni_lab.experiments.sweeps import COMMON_DEFAULTS, TASK_DEFAULTS

    def show(values: dict) -> str:
        return ", ".join(f"--{k.replace('_', '-')} {v}" for k, v in values.items())

    parser.epilog = (
        "Defaults of the sweeps that differ from those listed above (thesis §4.6): "
        + show(COMMON_DEFAULTS)
        + "; "
        + "; ".join(f"{task}: {show(values)}" for task, values in TASK_DEFAULTS.items())
        + ". The QueryParams flags (virtual inputs as queries, §5.2) are used only with --strategy."
    )


def _lists(args: argparse.Namespace) -> dict[str, list]:
    """The swept values given on the command line (flags not given keep their defaults)."""
    task_params, groups = _groups()
    lists: dict[str, list] = {}
    for cls in (*task_params.values(), *groups):
        for f in dataclasses.fields(cls):
            value = getattr(args, f.name, None)
            if f.name != "seeds" and value is not None and f.name not in lists:
                lists[f.name] = value
    if args.seeds is not None:
        lists["seeds"] = [args.seeds]
    return lists


def main(args: argparse.Namespace) -> int:
    from turni_lab.experiments.runner import BACKENDS

    task_params, _ = _groups()
    lists = _lists(args)
    own = {f.name for f in dataclasses.fields(task_params[args.task])}
    foreign = sorted(
        {n for cls in task_params.values() for f in dataclasses.fields(cls) for n in [f.name]} - own
    )
    given = [n for n in foreign if n in lists]
    if given:
        flags = ", ".join("--" + n.replace("_", "-") for n in given)
        print(f"turni sweep: error: {flags} is not a parameter of {args.task}", file=sys.stderr)
        return 2
    empty = [n for n, v in lists.items() if len(v) == 0]
    if empty:
        print(f"turni sweep: error: --{empty[0].replace('_', '-')} got an empty list", file=sys.stderr)
        return 2
    if args.backend not in BACKENDS:
        print(
            f"turni sweep: error: --backend must be one of {', '.join(BACKENDS)}, got {args.backend!r}",
            file=sys.stderr,
        )
        return 2
    if args.workers is not None and args.workers < 1:
        print(f"turni sweep: error: --workers must be >= 1, got {args.workers}", file=sys.stderr)
        return 2
    from turni_lab.experiments.sweeps import grid

    try:
        tasks = grid(args.task, lists)
    except (ValueError, TypeError) as err:
        print(f"turni sweep: error: {err}", file=sys.stderr)
        return 2
    seeds = tasks[0]["seeds"] if tasks else 0
    print(f"{args.task}: {len(tasks)} configurations x {seeds} seeds -> {args.out}", file=sys.stderr)
    if args.dry_run:
        return 0
    from turni_lab.experiments.runner import run_tasks
    from turni_lab.experiments.summary import write_summary
    from turni_lab.experiments.sweeps import run_config

    try:
        rows = run_tasks(
            run_config,
            tasks,
            args.out,
            backend=args.backend,
            workers=args.workers,
            address=args.address,
            desc=f"turni sweep {args.task}",
        )
    except ImportError as err:
        print(f"turni sweep: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    path = write_summary(args.out, tasks, rows)
    from turni_lab.experiments.sweeps import code_warning

    warning = code_warning(rows)
    if warning:
        print(f"turni sweep: warning: {warning}", file=sys.stderr)
    print(f"wrote {len(rows)} rows to {args.out / 'results.jsonl'} and {path}", file=sys.stderr)
    return 0
