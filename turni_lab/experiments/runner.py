"""The sweep runner: farm JSON-able tasks out to a local process pool (default) or Ray, resumably.

This is the role SimParEx played for the thesis (Appendix B: a master hands one task after the other to
workers and collects the results), on real engines:

- ``tasks`` is a list of JSON-able parameter dicts; ``fn(task) -> list[dict]`` is a module-level
  (picklable) function returning result rows, e.g. one row per seed of a configuration.
- Each finished task's rows are appended to ``out_dir/results.jsonl`` at once (one ``write`` of whole
  lines, then flush and fsync), each row merged with the task's parameters and ``task_key`` (a stable
  hash of the task), ``row_index`` and ``task_rows`` (how many rows the task produced).
- Running again **resumes**: tasks whose key is complete in the file are not redone. A crash (even
  ``kill -9``) can leave a half-written last line or the first lines of a task whose write was cut;
  both are detected when the file is read again and truncated away, so later appends stay valid JSONL.
- Ctrl-C stops the pool, keeps every finished task and says where they are.

Only the main process writes the file, so lines of different tasks never interleave. Two runs writing
to the same ``out_dir`` at the same time are not supported.
"""

from __future__ import annotations

import concurrent.futures as cf
import hashlib
import json
import multiprocessing
import os
import sys
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

RESULTS = "results.jsonl"
BACKENDS = ("process", "ray", "inline")
_EMPTY = "_empty_task"  # marker row of a task that returned no rows, so it is not redone


def task_key(task: dict[str, Any]) -> str:
    """A stable 16-hex-digit key of a JSON-able task (order of the dict's keys does not matter)."""
    text = json.dumps(task, sort_keys=True, separators=(",", ":"), default=_json_default)
    return hashlib.sha1(text.encode()).hexdigest()[:16]


def _json_default(obj: Any) -> Any:
    """numpy scalars and arrays as plain JSON (numpy is imported only if such a value appears)."""
    import numpy as np

    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.floating):
        return float(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    raise TypeError(f"row value of type {type(obj).__name__} is not JSON-serialisable")


def read_results(out_dir: str | Path, repair: bool = True) -> dict[str, list[dict[str, Any]]]:
    """Rows of every complete task in ``out_dir/results.jsonl``, by task key, in row order.

    A half-written last line and the trailing lines of a task whose write was cut are dropped; with
    ``repair`` the file is truncated to the end of the last complete task so appends stay valid.
    """
    path = Path(out_dir) / RESULTS
    if not path.exists():
        return {}
    data = path.read_bytes()
    complete: dict[str, list[dict[str, Any]]] = {}
    pending: list[dict[str, Any]] = []  # rows of the task being read, not yet complete
    good_end = 0  # byte offset after the last line that completed a task
    offset = 0
    for raw in data.splitlines(keepends=True):
        offset += len(raw)
        if not raw.endswith(b"\n"):
            break  # half-written last line
        try:
            row = json.loads(raw)
            key, index, n_rows = row["task_key"], row["row_index"], row["task_rows"]
        except (ValueError, KeyError, TypeError):
            pending = []  # a corrupt line (a cut write): skipped; truncated away if at the tail
            continue
        if pending and (pending[0]["task_key"] != key or index != len(pending)):
            pending = []  # a cut task followed by a rerun of it: drop the fragment
        if index != len(pending):
            pending = []
            continue
        pending.append(row)
        if len(pending) >= max(n_rows, 1):
            complete[key] = [r for r in pending if not r.get(_EMPTY)]
            pending = []
            good_end = offset
    if repair and good_end < len(data):
        with path.open("r+b") as fh:
            fh.truncate(good_end)
            fh.flush()
            os.fsync(fh.fileno())
        dropped = len(data) - good_end
        print(f"{path}: dropped {dropped} bytes of an interrupted write at the end", file=sys.stderr)
    return complete


def _append(path: Path, key: str, task: dict[str, Any], rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Append one task's rows as whole lines in one write, then flush and fsync. Returns the merged rows."""
    merged = []
    body = rows if rows else [{_EMPTY: True}]
    for index, row in enumerate(body):
        merged.append({**task, **row, "task_key": key, "row_index": index, "task_rows": len(body)})
    text = "".join(json.dumps(r, default=_json_default, allow_nan=True) + "\n" for r in merged)
    with path.open("a", encoding="utf-8") as fh:
        fh.write(text)
        fh.flush()
        os.fsync(fh.fileno())
    return [r for r in merged if not r.get(_EMPTY)]


def _call(fn: Callable[[dict[str, Any]], list[dict[str, Any]]], task: dict[str, Any]) -> list[dict[str, Any]]:
    rows = fn(task)
    if not isinstance(rows, list) or not all(isinstance(r, dict) for r in rows):
        raise TypeError(f"task function must return a list of dicts, got {type(rows).__name__}")
    return rows


def run_tasks(
    fn: Callable[[dict[str, Any]], list[dict[str, Any]]],
    tasks: Iterable[dict[str, Any]],
    out_dir: str | Path,
    backend: str = "process",
    workers: int | None = None,
    address: str | None = None,
    desc: str = "",
    progress: bool = True,
) -> list[dict[str, Any]]:
    """Run ``fn`` on every task not yet finished in ``out_dir``; return the rows of all given tasks.

    backend: ``"process"`` (a local spawn-context process pool, ``workers`` defaults to
    ``os.cpu_count()``), ``"ray"`` (``address`` of a running cluster, or a local instance with
    ``num_cpus=workers``), or ``"inline"`` (in this process, for debugging and tests).
    Rows are in the order of ``tasks`` (each task's rows in the order ``fn`` returned them).
    """
    if backend not in BACKENDS:
        import difflib

        close = difflib.get_close_matches(str(backend), BACKENDS, n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise ValueError(f"backend must be one of {', '.join(BACKENDS)}, got {backend!r}{hint}")
    if workers is not None and workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    tasks = [dict(t) for t in tasks]
    keys = [task_key(t) for t in tasks]
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    path = out / RESULTS
    done = read_results(out)
    todo: dict[str, dict[str, Any]] = {}
    for key, task in zip(keys, tasks, strict=True):
        if key not in done and key not in todo:
            todo[key] = task

    from tqdm.auto import tqdm

    n_unique = len(set(keys))
    bar = tqdm(
        total=n_unique,
        initial=n_unique - len(todo),
        desc=desc or "tasks",
        unit="task",
        disable=not progress,
        dynamic_ncols=True,
    )
    failures: list[tuple[str, BaseException]] = []

    def finish(key: str, rows: list[dict[str, Any]]) -> None:
        done[key] = _append(path, key, todo[key], rows)
        bar.update(1)

    try:
        if todo:
            if backend == "inline":
                for key, task in todo.items():
                    try:
                        finish(key, _call(fn, task))
                    except Exception as err:  # keep going: the others may still succeed
                        failures.append((key, err))
            elif backend == "process":
                _run_pool(fn, todo, workers, finish, failures)
            else:
                _run_ray(fn, todo, workers, address, finish, failures)
    except KeyboardInterrupt:
        bar.close()
        print(
            f"\ninterrupted: {len(done)} of {n_unique} tasks are finished and kept in {path}; "
            "run the same command again to resume.",
            file=sys.stderr,
        )
        raise
    bar.close()
    if failures:
        key, err = failures[0]
        raise RuntimeError(
            f"{len(failures)} of {len(todo)} tasks failed (finished ones are kept in {path}); "
            f"first failure, task {todo[key]}: {type(err).__name__}: {err}"
        ) from err
    return [row for key in dict.fromkeys(keys) for row in done[key]]


def _run_pool(fn, todo, workers, finish, failures) -> None:  # noqa: ANN001 - private helper
    """A process pool with a spawn context: workers import fn's module fresh (no forked numba state)."""
    n = min(workers or os.cpu_count() or 1, len(todo))
    ctx = multiprocessing.get_context("spawn")
    pool = cf.ProcessPoolExecutor(max_workers=n, mp_context=ctx)
    try:
        futures = {pool.submit(_call, fn, task): key for key, task in todo.items()}
        for future in cf.as_completed(futures):
            key = futures[future]
            err = future.exception()
            if err is None:
                finish(key, future.result())
            elif isinstance(err, cf.process.BrokenProcessPool):
                raise RuntimeError(
                    "the process pool broke (a worker died or could not start). A script that calls "
                    "run_tasks with the process backend must guard its top level with "
                    "`if __name__ == '__main__':` (workers are spawned and re-import the main module); "
                    "a worker killed for lack of memory gives the same error"
                ) from err
            else:
                failures.append((key, err))
    except BaseException:
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    pool.shutdown(wait=True)


def _run_ray(fn, todo, workers, address, finish, failures) -> None:  # noqa: ANN001 - private helper
    """Ray tasks; uses a running ``ray.init`` if there is one, else starts (and later stops) its own."""
    try:
        import ray
    except ImportError as err:
        raise ImportError("the ray backend needs Ray: pip install 'turni-loop[ray]'") from err
    started = False
    if not ray.is_initialized():
        if address:
            ray.init(address=address)
        else:
            ray.init(num_cpus=workers or os.cpu_count() or 1, include_dashboard=False)
        started = True
    try:
        remote = ray.remote(_call)
        fn_ref = ray.put(fn)
        refs = {remote.remote(fn_ref, task): key for key, task in todo.items()}
        waiting = list(refs)
        while waiting:
            ready, waiting = ray.wait(waiting, num_returns=1)
            for ref in ready:
                try:
                    rows = ray.get(ref)
                except Exception as err:
                    failures.append((refs[ref], err))
                    continue
                finish(refs[ref], rows)
    except BaseException:
        for ref in waiting if "waiting" in locals() else []:
            ray.cancel(ref, force=True)
        raise
    finally:
        if started:
            ray.shutdown()


def example_task(task: dict[str, Any]) -> list[dict[str, Any]]:
    """A tiny deterministic task for tests and smoke runs: one row per seed with a seeded random draw.

    task: ``{"x": float, "seeds": int}``, optionally ``"fail"``, ``"interrupt"`` (bool), ``"sleep"`` (s).
    """
    import time

    import numpy as np

    if task.get("fail"):
        raise ValueError(f"task asked to fail: {task}")
    if task.get("interrupt"):  # stands in for Ctrl-C arriving while this task runs
        raise KeyboardInterrupt
    time.sleep(float(task.get("sleep", 0.0)))
    rows = []
    for seed in range(int(task["seeds"])):
        rng = np.random.default_rng(seed)
        rows.append({"seed": seed, "value": float(task["x"]) * float(rng.random())})
    return rows
