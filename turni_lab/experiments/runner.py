"""The sweep runner: farm JSON-able tasks out to a local process pool (default) or Ray, resumably.

This is the role SimParEx played for the thesis (Appendix B: a master hands one task after the other to
workers and collects the results), on real engines:

- ``tasks`` is a list of JSON-able parameter dicts; ``fn(task) -> list[dict]`` is a module-level
  (picklable) function returning result rows, e.g. one row per seed of a configuration.
- Each finished task's rows are appended to ``out_dir/results.jsonl`` at once (one ``write`` of whole
  lines, then flush and fsync), each row merged with the task's parameters and ``task_key`` (a stable
  hash of what the task computes, :func:`agents.storage.task_key`: where it writes, e.g. a traces
  folder, is left out, so a moved or differently spelled output folder resumes), ``row_index`` and
  ``task_rows`` (how many rows the task produced). The file is strict JSON (NaN is null; the row's
  ``_nonfinite`` field says where, and :func:`read_results` restores them).
- Running again **resumes**: tasks whose key is complete in the file are not redone. A crash (even
  ``kill -9``) can leave a half-written last line or the first lines of a task whose write was cut;
  both are detected when the file is read again and truncated away, so later appends stay valid JSONL.
- Ctrl-C (and SIGTERM, which the ``turni`` command turns into the same KeyboardInterrupt) stops the
  pool, ends its workers, keeps every finished task and says where they are. Pool workers also end
  with their parent if it is killed (kill -9): each sets Linux's ``PR_SET_PDEATHSIG`` at start.
- The Ray backend starts a local instance without the dashboard; ``address=`` joins a running
  cluster instead (whatever that cluster exposes). Measured with Ray 2.60.1: even so, the local
  instance's GCS, raylet and worker gRPC servers listen on all interfaces (``[::]``), its dashboard
  agent and runtime-env agent on the node's address; ``ray.init(_node_ip_address="127.0.0.1")`` does
  not help (Ray maps a loopback node address to the node's network address). Ray offers no
  loopback-only mode here, so on an untrusted network use the process backend (no sockets).

Only the main process writes the file, so lines of different tasks never interleave. Two runs writing
to the same ``out_dir`` at the same time are not supported: the ``turni`` commands refuse the second
(:class:`agents.storage.FolderClaim`). A local Ray started here is reaped when the sweep ends in any
way (``_REAPER``); ``address`` is checked first (:func:`check_address`). Failed tasks and dead workers
are a :class:`WorkFailedError`: one line that says what was kept.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import json
import multiprocessing
import os
import signal
import sys
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

from agents.storage import decode_row, encode_row, task_key

__all__ = [
    "BACKENDS",
    "RESULTS",
    "WorkFailedError",
    "check_results",
    "example_task",
    "read_results",
    "run_tasks",
    "task_key",
]

RESULTS = "results.jsonl"
BACKENDS = ("process", "ray", "inline")
_EMPTY = "_empty_task"  # marker row of a task that returned no rows, so it is not redone


class WorkFailedError(RuntimeError):
    """Tasks failed or the workers died (a pool worker killed, a Ray node lost); the message is one
    line that says what was kept. ``turni`` prints it without a traceback (exit status 1)."""

    one_line = True


def check_results(out_dir: str | Path) -> None:
    """ValueError before any work unless ``out_dir/results.jsonl`` is absent or a readable file."""
    path = Path(out_dir) / RESULTS
    if path.exists() and not path.is_file():
        raise ValueError(f"{path} is not a file (a folder is in the place of the results file)")
    if path.exists() and not os.access(path, os.R_OK | os.W_OK):
        raise ValueError(f"{path} cannot be read and written")


def _row(raw: bytes) -> dict[str, Any]:
    """One line of the file as a row; ValueError unless it is one (a dict with its task fields)."""
    row = json.loads(raw)
    if not isinstance(row, dict):
        raise ValueError(f"not a row: {raw[:40]!r}")
    try:
        row = decode_row(row)
    except (KeyError, IndexError, TypeError, AttributeError) as err:
        raise ValueError(f"a bad _nonfinite path: {err}") from None
    key, index, n_rows = row.get("task_key"), row.get("row_index"), row.get("task_rows")
    if not isinstance(key, str) or not all(
        isinstance(v, int) and not isinstance(v, bool) and v >= 0 for v in (index, n_rows)
    ):
        raise ValueError(f"not a row: {raw[:40]!r}")
    return row


def read_results(out_dir: str | Path, repair: bool = True) -> dict[str, list[dict[str, Any]]]:
    """Rows of every complete task in ``out_dir/results.jsonl``, by task key, in row order.

    A half-written last line and the trailing lines of a task whose write was cut are dropped; with
    ``repair`` the file is truncated to the end of the last complete task so appends stay valid.
    """
    path = Path(out_dir) / RESULTS
    if not path.exists():
        return {}
    check_results(out_dir)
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
            row = _row(raw)
            key, index, n_rows = row["task_key"], row["row_index"], row["task_rows"]
        except (ValueError, RecursionError):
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
    # strict JSON: non-finite floats are null, their places under "_nonfinite" (read back exactly)
    text = "".join(json.dumps(encode_row(r), allow_nan=False) + "\n" for r in merged)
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
    reuse: Callable[[dict[str, Any]], bool] | None = None,
) -> list[dict[str, Any]]:
    """Run ``fn`` on every task not yet finished in ``out_dir``; return the rows of all given tasks.

    backend: ``"process"`` (a local spawn-context process pool, ``workers`` defaults to
    ``os.cpu_count()``), ``"ray"`` (``address`` of a running cluster, or a local instance with
    ``num_cpus=workers``), or ``"inline"`` (in this process, for debugging and tests).
    Rows are in the order of ``tasks`` (each task's rows in the order ``fn`` returned them).
    reuse: ``reuse(task) -> bool`` for a finished task; False redoes it (e.g. its output file is missing
    or was overwritten by another configuration). A message names the reused tasks (their ``label``).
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
    reused: dict[str, dict[str, Any]] = {}
    for key, task in zip(keys, tasks, strict=True):
        if key in done and key not in todo and (reuse is None or reuse(task)):
            reused[key] = task
        elif key not in todo and key not in reused:
            todo[key] = task
    if reused:
        names = [str(t.get("label", "")) for t in reused.values()]
        listed = f": {', '.join(names)}" if all(names) else ""
        n_all = len(set(keys))
        print(f"reusing {len(reused)} of {n_all} finished tasks from {path}{listed}", file=sys.stderr)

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
    except WorkFailedError as err:
        bar.close()
        kept = _kept(done, keys, path)
        raise WorkFailedError(f"{err} {kept}; run the same command again to resume.") from err
    except KeyboardInterrupt:
        bar.close()
        finished = sum(key in done for key in set(keys))
        print(
            f"\ninterrupted: {finished} of {n_unique} tasks are finished and kept in {path}; "
            "run the same command again to resume.",
            file=sys.stderr,
        )
        raise
    bar.close()
    if failures:
        key, first = failures[0]
        raise WorkFailedError(
            f"{len(failures)} of {len(todo)} tasks failed ({_kept(done, keys, path)}); "
            f"first failure, task {todo[key]}: {type(first).__name__}: {first}"
        ) from first
    return [row for key in dict.fromkeys(keys) for row in done[key]]


def _run_pool(fn, todo, workers, finish, failures) -> None:  # noqa: ANN001 - private helper
    """A process pool with a spawn context: workers import fn's module fresh (no forked numba state)."""
    n = min(workers or os.cpu_count() or 1, len(todo))
    ctx = multiprocessing.get_context("spawn")
    pool = cf.ProcessPoolExecutor(max_workers=n, mp_context=ctx, initializer=die_with_parent,
                                  initargs=(os.getpid(),))  # fmt: skip
    try:
        futures = {pool.submit(_call, fn, task): key for key, task in todo.items()}
        for future in cf.as_completed(futures):
            key = futures[future]
            err = future.exception()
            if err is None:
                finish(key, future.result())
            elif isinstance(err, cf.process.BrokenProcessPool):
                raise WorkFailedError(_broken_pool()) from err
            else:
                failures.append((key, err))
    except BaseException:
        _stop_pool(pool)
        raise
    pool.shutdown(wait=True)


def _broken_pool() -> str:
    """Why a pool broke: a worker killed (most often for lack of memory), or a script without a main guard."""
    main = sys.modules.get("__main__")
    guarded = getattr(main, "__spec__", None) is not None  # `python -m ...` and console scripts
    hint = "" if guarded else (" If this is a script: guard its top level with `if __name__ == '__main__':` "
                               "(spawned workers re-import the main module).")  # fmt: skip
    return ("a worker process of the pool died (killed by a signal: most often for lack of memory, see "
            "`dmesg`) and the pool stopped." + hint)  # fmt: skip


def _kept(done: dict[str, Any], keys: list[str], path: Path) -> str:
    n = sum(key in done for key in set(keys))
    return f"{n} finished tasks are kept in {path}" if n else "no task finished, nothing was kept"


def die_with_parent(parent_pid: int) -> None:
    """Pool worker initialiser: the worker gets SIGKILL when its parent ends (Linux PR_SET_PDEATHSIG),
    so a kill -9 of ``turni sweep`` leaves no orphan blocked on the pool's pipe; the worker ignores
    SIGINT (the parent handles Ctrl-C and ends the pool). Elsewhere only the SIGINT part applies."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if sys.platform.startswith("linux"):
        import ctypes

        PR_SET_PDEATHSIG = 1
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
        if os.getppid() != parent_pid:  # the parent died before the signal was armed
            os._exit(1)


def _stop_pool(pool: cf.ProcessPoolExecutor) -> None:
    """Cancel the queued tasks and end the running workers now (an interrupt must not wait for them)."""
    processes = list((getattr(pool, "_processes", None) or {}).values())  # no public API before 3.14
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        if process.is_alive():
            process.terminate()
    for process in processes:
        process.join(timeout=5)


def check_address(address: str, timeout: float = 3.0) -> str:
    """ValueError before any work unless the Ray cluster's ``host:port`` answers a TCP connect within
    ``timeout`` s (``ray.init(address=...)`` itself retries for minutes). ``auto`` is passed through."""
    import socket

    if address == "auto":
        return address
    hostport = address.split("://", 1)[-1].rstrip("/")
    host, sep, port = hostport.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ValueError(
            f"--address: expected HOST:PORT of a running Ray cluster (e.g. 10.0.0.5:6379), got {address!r}"
        )
    try:
        with socket.create_connection((host.strip("[]"), int(port)), timeout=timeout):
            pass
    except OSError as err:
        raise ValueError(
            f"--address {address}: no Ray cluster answers there within {timeout:.0f} s "
            f"({err.strerror or err})"
        ) from None
    return address


# The reaper: a small process in its own session that watches the sweep's process tree while Ray runs
# (Ray renames its agents and workers, ``ray::DashboardAgent``, so they are known by ancestry, each by
# pid and start time) and, once the sweep ends in any way (its stdin closes: kill -9 included), gives
# ``ray.shutdown`` a moment, then ends every one of them still running (SIGTERM, then SIGKILL): no
# raylet, GCS, dashboard or runtime-env agent or worker is left behind.
_REAPER = """
import os, select, signal, sys, time
driver, me = int(sys.argv[1]), os.getpid()
def table():
    out = {}
    for name in os.listdir("/proc"):
        if name.isdigit():
            try:
                with open(f"/proc/{name}/stat", "rb") as fh:
                    fields = fh.read().rsplit(b")", 1)[1].split()
                out[int(name)] = (int(fields[1]), int(fields[19]), fields[0])
            except (OSError, IndexError, ValueError):
                pass
    return out
known = {}
def watch(roots):
    t = table()
    frontier = set(roots)
    while frontier:
        found = {p for p, (pp, start, state) in t.items() if pp in frontier and p != me and p not in known}
        known.update({p: t[p][1] for p in found})
        frontier = found
    return t
while True:
    ready = select.select([0], [], [], 0.5)[0]
    watch({driver} | set(known))
    if ready and not os.read(0, 4096):
        break
for attempt in range(40):
    t = watch(set(known))
    alive = [p for p, start in known.items() if p in t and t[p][1] == start and t[p][2] != b"Z"]
    if not alive:
        break
    for p in alive:
        try:
            os.kill(p, signal.SIGTERM if attempt < 8 else signal.SIGKILL)
        except OSError:
            pass
    time.sleep(1.0 if attempt == 0 else 0.25)
"""


def _start_reaper() -> Any:
    import subprocess

    return subprocess.Popen([sys.executable, "-c", _REAPER, str(os.getpid())], stdin=subprocess.PIPE,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)  # fmt: skip


def _run_ray(fn, todo, workers, address, finish, failures) -> None:  # noqa: ANN001 - private helper
    """Ray tasks; uses a running ``ray.init`` if there is one, else starts (and later stops) its own.

    ``ray.init`` replaces the SIGTERM handler with ``sys.exit``; ours (SIGTERM as Ctrl-C: finished
    tasks kept, the line that says so) is put back. A local instance started here is reaped (see
    ``_REAPER``) when the sweep ends in any way."""
    try:
        import ray
    except ImportError as err:
        raise ImportError("the ray backend needs Ray: pip install 'turni-loop[ray]'") from err
    started = False
    reaper = None
    if not ray.is_initialized():
        previous = signal.getsignal(signal.SIGTERM)
        if not address and sys.platform.startswith("linux"):
            reaper = _start_reaper()  # before ray.init: it sees every process Ray starts
        try:
            if address:
                ray.init(address=check_address(address))
            else:
                # a local instance without the dashboard (its services still listen on all interfaces)
                ray.init(num_cpus=workers or os.cpu_count() or 1, include_dashboard=False)
        except BaseException:
            if reaper is not None:
                reaper.stdin.close()
            raise
        finally:
            if previous is not None:
                signal.signal(signal.SIGTERM, previous)
        started = True
    waiting: list[Any] = []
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
        for ref in waiting:
            with contextlib.suppress(Exception):
                ray.cancel(ref, force=True)
        raise
    finally:
        if started:
            with contextlib.suppress(Exception):
                ray.shutdown()
        if reaper is not None:
            reaper.stdin.close()  # the reaper ends what shutdown left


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
