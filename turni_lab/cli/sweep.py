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
import math
import sys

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
        "task", nargs="?", choices=_TASKS, default=None,
        help="the task: parity (§4.6.2), encoder (§4.6.3), square (§4.6.4) (or the config's task)",
    )  # fmt: skip
    parser.add_argument("--config", metavar="FILE", default=None,
                        help="TOML file: task, seeds, backend, workers and any parameter as a value or a "
                        "list (e.g. OUT/config.toml); the command line wins")  # fmt: skip
    seen: set[str] = set()
    for cls in (*task_params.values(), *groups):
        names = {f.name for f in dataclasses.fields(cls)}
        group = parser.add_argument_group(cls.__name__, (cls.__doc__ or "").splitlines()[0])
        add_dataclass_arguments(group, cls, lists=True, skip=tuple(seen | {"seeds"}))
        seen |= names
    parser.add_argument(
        "--seeds", type=int, default=None, help="runs per configuration (thesis: 25). Default: 25."
    )
    parser.add_argument("--out", default=None, help="output folder (results.jsonl, summary.json; required)")
    parser.add_argument("--backend", default=None, help="process (default), ray or inline")
    parser.add_argument(
        "--address",
        default=None,
        help="join the running Ray cluster at this address (with --backend ray; the tasks then run "
        "wherever that cluster's nodes are, and it exposes whatever it was started with). Without it "
        "--backend ray starts a local Ray without the dashboard, but Ray 2.60's own services still "
        "listen on all network interfaces (~15 TCP ports): on an untrusted network use the process backend",
    )
    parser.add_argument("--no-progress", action="store_true", default=None, help="no progress bar")
    parser.add_argument(
        "--workers", type=int, default=None, help="parallel workers (default: os.cpu_count())"
    )
    parser.add_argument("--dry-run", action="store_true", help="print the grid size and exit")
    parser.add_argument("--force", action="store_true",
                        help="write into an --out folder that holds another command's results")  # fmt: skip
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


TOP = {"task": (str, ...), "out": (str, ...), "seeds": (int, None), "backend": (str, "process"),
       "address": (str, None), "workers": (int, None), "no_progress": (bool, False),
       "dry_run": (bool, False), "force": (bool, False)}  # fmt: skip


def _lists(args: argparse.Namespace, config: dict | None = None) -> dict[str, list]:
    """The swept values: command line, then the config (a value or a list), flags not given keep
    their defaults."""
    import typing

    from turni_lab.cli.params import UsageError, check_config_value

    task_params, groups = _groups()
    lists: dict[str, list] = {}
    for cls in (*task_params.values(), *groups):
        hints = typing.get_type_hints(cls)
        for f in dataclasses.fields(cls):
            if f.name == "seeds" or f.name in lists:
                continue
            value = getattr(args, f.name, None)
            if value is None and config and f.name in config:
                raw = config[f.name]
                items = raw if isinstance(raw, list) else [raw]
                if not items:
                    raise UsageError(f"config key {f.name!r}: got an empty list")
                value = [check_config_value(f.name, v, hints[f.name]) for v in items]
            if value is not None:
                lists[f.name] = value
    if args.seeds is not None:
        lists["seeds"] = [args.seeds]
    return lists


def _config(args: argparse.Namespace) -> dict:
    """The --config TOML, checked: every key a sweep option or a parameter (did-you-mean otherwise)."""
    import difflib

    from turni_lab.cli.params import UsageError, apply_config, load_config

    config = {k.replace("-", "_"): v for k, v in load_config(args.config).items()}
    task_params, groups = _groups()
    params = {f.name for cls in (*task_params.values(), *groups) for f in dataclasses.fields(cls)}
    for key in config:
        if key not in params and key not in TOP:
            close = difflib.get_close_matches(key, sorted(params | set(TOP)), n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise UsageError(f"config file {args.config!r}: unknown key {key!r}{hint}")
    if args.task is None and "task" not in config:
        raise UsageError(f"the task is required: turni sweep TASK with TASK one of {', '.join(_TASKS)} "
                         "(or task = ... in --config)")  # fmt: skip
    apply_config(args, TOP, {k: v for k, v in config.items() if k in TOP})
    if args.task not in _TASKS:
        raise UsageError(f"task must be one of {', '.join(_TASKS)}, got {args.task!r}")
    return {k: v for k, v in config.items() if k in params}


TASK_BYTES = 16_384  # memory of one resolved configuration and its rows, generously (measured ~5 KB)


def _unique(values: list) -> list:
    import json

    return list({json.dumps(v, sort_keys=True, default=str): v for v in values}.values())


def _resolved(tasks: list[dict], lists: dict[str, list]) -> dict:
    """Every parameter of the sweep for its config.toml: the swept lists as resolved, and each other
    parameter's resolved value (the defaults, so the file repeats this sweep even if they change)."""
    out: dict = {}
    for key in tasks[0] if tasks else {}:
        if key in ("task", "seeds"):
            continue
        values = _unique([t.get(key) for t in tasks])
        if key in lists:
            out[key] = values if len(values) > 1 else values[0]
        elif len(values) == 1 and all(key in t for t in tasks):
            out[key] = values[0]
    return out


def _canonical_task(task: dict, defaults: dict) -> dict:
    """A resolved configuration in one spelling (the resume key hashes its JSON text): a float field
    given as 1 and its default 1.0 are one task, and so are the shift scheme "auto" and the scheme it
    resolves to for the learner (``LearnParams.for_rule``)."""
    out = {}
    for key, value in task.items():
        if isinstance(value, int) and not isinstance(value, bool) and isinstance(defaults.get(key), float):
            value = float(value)
        out[key] = value
    if "shift_method" in out and isinstance(out.get("learner"), str):  # "auto" and None as they resolve
        from worldmodels.params import LearnParams

        scheme = LearnParams(shift_method=out["shift_method"], shift_early_stop=out.get("shift_early_stop"),
                             penalty_lambda=out.get("penalty_lambda")).for_rule(out["learner"])  # fmt: skip
        out.update(shift_method=scheme.shift_method, shift_early_stop=scheme.shift_early_stop)
    return out


def main(args: argparse.Namespace) -> int:
    from turni_lab.cli.params import UsageError, check_output

    task_params, groups = _groups()
    defaults = {
        f.name: f.default for cls in (*task_params.values(), *groups) for f in dataclasses.fields(cls)
    }
    from turni_lab.experiments.runner import BACKENDS

    params_config = _config(args)  # UsageError: one line, exit 2 (turni_lab.cli.cli)
    args.out = check_output(args.out, "--out", "dir")
    lists = _lists(args, params_config)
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
    if args.address is not None and args.backend != "ray":
        raise UsageError(f"--address is for --backend ray, got --backend {args.backend}")
    from turni_lab.experiments.sweeps import grid

    lists = {k: _unique(values) for k, values in lists.items()}
    size = math.prod(len(v) for v in lists.values())
    if args.dry_run:  # the size only: resolving millions of configurations takes minutes
        try:
            grid(args.task, {k: v[:1] for k, v in lists.items()})  # the first one checks the names
        except (ValueError, TypeError) as err:
            raise UsageError(str(err)) from None
        seeds = lists.get("seeds", [25])[0]
        print(f"{args.task}: {size} configurations x {seeds} seeds -> {args.out}", file=sys.stderr)
        return 0
    from agents.storage import check_memory

    try:
        check_memory(size * TASK_BYTES, f"the grid of {size} configurations", "sweep fewer values")
    except ValueError as err:
        raise UsageError(str(err)) from None
    try:
        tasks = [_canonical_task(t, defaults) for t in grid(args.task, lists)]
    except (ValueError, TypeError) as err:
        print(f"turni sweep: error: {err}", file=sys.stderr)
        return 2
    seeds = tasks[0]["seeds"] if tasks else 0
    from agents.storage import FolderClaim
    from turni_lab.cli.params import config_toml, write_config
    from turni_lab.experiments.runner import check_address, check_results

    top = {"task": args.task, "seeds": seeds, "backend": args.backend, "workers": args.workers,
           "address": args.address}  # fmt: skip
    config = {**top, **_resolved(tasks, lists)}
    try:
        config_toml(config, "sweep")
        if args.address is not None:
            check_address(args.address)
        check_results(args.out)
        claim = FolderClaim(args.out, "sweep", force=args.force)
    except ValueError as err:
        raise UsageError(str(err)) from None
    print(f"{args.task}: {len(tasks)} configurations x {seeds} seeds -> {args.out}", file=sys.stderr)
    write_config(args.out, config, "sweep")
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
            progress=not args.no_progress,
        )
    except ImportError as err:
        print(f"turni sweep: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    claim.release()
    path = write_summary(args.out, tasks, rows)
    from turni_lab.experiments.sweeps import code_warning

    warning = code_warning(rows)
    if warning:
        print(f"turni sweep: warning: {warning}", file=sys.stderr)
    print(f"wrote {len(rows)} rows to {args.out / 'results.jsonl'} and {path}", file=sys.stderr)
    return 0
