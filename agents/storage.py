"""Writing files safely: atomic writes, strict JSON, compressed arrays, and the resume key of a task.

Every file the project writes goes through :func:`atomic_write` (or a helper built on it): the bytes go
to a temporary file in the same folder, are flushed and fsynced, and the temporary file is renamed over
the target. A crash, kill -9 or Ctrl-C leaves either the old file, the complete new file, or nothing —
never a truncated one (a half-written ``.npz`` is not a zip and loses everything in it).

JSON is strict (:func:`dumps_strict`): NaN and infinities become ``null``, as the JSON parsers of other
languages reject bare ``NaN``. numpy scalars and arrays are written as plain numbers and lists.

This module sits at the bottom of the house (numpy and the standard library only), so envs, agents,
the experiments and the CLI can all use it without an import pointing upward.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

# Task fields that say where a task writes, not what it computes: left out of the resume key, so a
# differently spelled or moved output folder reuses the finished work (turni compare --out).
LOCATION_KEYS = ("traces",)


@contextlib.contextmanager
def atomic_write(path: str | Path, mode: str = "wb") -> Iterator[IO[Any]]:
    """Open a temporary file beside ``path``; on success flush, fsync and rename it to ``path``.

    On any exception (including KeyboardInterrupt) the temporary file is removed and ``path`` is left
    as it was. The parent folder must exist. mode: ``"wb"`` or ``"w"`` (UTF-8 text).
    """
    if mode not in ("wb", "w"):
        raise ValueError(f"atomic_write mode must be 'wb' or 'w', got {mode!r}")
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, mode, encoding=None if mode == "wb" else "utf-8") as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` to ``path`` atomically; returns the path."""
    with atomic_write(path, "w") as fh:
        fh.write(text)
    return Path(path)


def finite_or_none(value: Any) -> Any:
    """NaN and infinities as None (strict JSON), recursively through dicts, lists and tuples."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: finite_or_none(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [finite_or_none(v) for v in value]
    return value


def json_default(obj: Any) -> Any:
    """numpy scalars and arrays as plain JSON values (numpy is imported only when one appears)."""
    import numpy as np

    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.floating):
        return float(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"value of type {type(obj).__name__} is not JSON-serialisable")


def _plain(value: Any) -> Any:
    """numpy values as Python ones, recursively (so non-finite numpy floats become None too)."""
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if type(value).__module__ == "numpy":
        value = json_default(value)
        return _plain(value) if isinstance(value, list) else value
    return value


def dumps_strict(obj: Any, **kwargs: Any) -> str:
    """``json.dumps`` that never writes NaN/Infinity (they become null) and accepts numpy values."""
    return json.dumps(finite_or_none(_plain(obj)), allow_nan=False, default=json_default, **kwargs)


def write_json(path: str | Path, obj: Any, indent: int | None = 1) -> Path:
    """Write ``obj`` as strict JSON (plus a newline) to ``path`` atomically; returns the path."""
    return write_text(path, dumps_strict(obj, indent=indent) + "\n")


def savez(path: str | Path, compress: bool = True, **arrays: Any) -> Path:
    """``np.savez_compressed`` (or ``np.savez``) to ``path`` atomically; loads with ``allow_pickle=False``."""
    import numpy as np

    with atomic_write(path, "wb") as fh:
        (np.savez_compressed if compress else np.savez)(fh, **arrays)
    return Path(path)


def task_key(task: dict[str, Any]) -> str:
    """A stable 16-hex-digit key of a JSON-able task: what it computes, not where it writes.

    The order of the dict's keys does not matter; the fields of :data:`LOCATION_KEYS` are left out.
    """
    what = {k: v for k, v in task.items() if k not in LOCATION_KEYS}
    text = json.dumps(what, sort_keys=True, separators=(",", ":"), default=json_default)
    return hashlib.sha1(text.encode()).hexdigest()[:16]


NONFINITE = "_nonfinite"  # row field listing where non-finite floats were (their JSON value is null)


def _walk(value: Any, path: str, found: dict[str, str]) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        found[path] = "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf")
        return None
    if isinstance(value, dict):
        return {k: _walk(v, f"{path}/{k}" if path else str(k), found) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_walk(v, f"{path}/{i}" if path else str(i), found) for i, v in enumerate(value)]
    return value


def encode_row(row: dict[str, Any]) -> dict[str, Any]:
    """A row for a JSONL file: non-finite floats as null, their places under ``_nonfinite``
    (``{"det_mean": "nan", "W/0/1": "inf"}``), so :func:`decode_row` restores the row exactly."""
    found: dict[str, str] = {}
    clean = _walk(_plain(row), "", found)
    if found:
        clean[NONFINITE] = found
    return clean


def decode_row(row: dict[str, Any]) -> dict[str, Any]:
    """The inverse of :func:`encode_row` (a row without ``_nonfinite`` is returned as it is)."""
    found = row.pop(NONFINITE, None)
    for path, text in (found or {}).items():
        *parents, leaf = path.split("/")
        node: Any = row
        for p in parents:
            node = node[int(p)] if isinstance(node, list) else node[p]
        if isinstance(node, list):
            node[int(leaf)] = float(text)
        else:
            node[leaf] = float(text)
    return row


# --- one folder, one command: the owner marker and the writer's lock --------------------------------

OWNER_FILE = ".turni-owner.json"  # {"command": "compare"}: the command whose results the folder holds
LOCK_FILE = ".turni.lock"  # flock-ed by the one process writing the folder (released when it ends)
# files by which a folder written before the marker existed shows its command
_LEGACY = {"trace.npz": "run", "traces": "compare", "report.md": "figures"}


def folder_owner(folder: str | Path) -> str | None:
    """The command that owns ``folder``: its marker, else its ``config.toml``'s first line
    (``# turni compare: ...``), else a telltale file; None for a folder no command has written."""
    folder = Path(folder)
    try:
        owner = json.loads((folder / OWNER_FILE).read_text(encoding="utf-8")).get("command")
        if isinstance(owner, str):
            return owner
    except (OSError, ValueError, AttributeError):
        pass
    try:
        with (folder / "config.toml").open(encoding="utf-8", errors="replace") as fh:
            first = fh.readline()
        if first.startswith("# turni ") and ":" in first:
            return first[len("# turni ") :].split(":")[0].strip()
    except OSError:
        pass
    for name, command in _LEGACY.items():
        if (folder / name).exists():
            return command
    return None


def busy(folder: str | Path, holder: str) -> str:
    """The refusal of a folder another process writes (FolderClaim, :func:`folder_writer`)."""
    return (
        f"--out {str(folder)!r} is being written by {holder}: wait until it ends "
        "(two writers would do the same work twice and mix their rows)"
    )


def folder_writer(folder: str | Path) -> str | None:
    """Who holds ``folder``'s :class:`FolderClaim` now (``"turni train (pid 123)"``), None when no process
    does: a shared ``flock`` tried and released at once, so a check can name a live writer before the
    command takes the claim (a refusal of a folder that holds a run then says it is still being written)."""
    import fcntl

    try:
        fh = (Path(folder) / LOCK_FILE).open("r")
    except OSError:
        return None
    with fh:
        try:
            fcntl.flock(fh.fileno(), fcntl.LOCK_SH | fcntl.LOCK_NB)
        except OSError:
            return fh.read().strip() or "another process"
    return None


class FolderClaim:
    """The right to write one output folder: an exclusive ``flock`` on ``folder/.turni.lock`` for this
    process's lifetime (a second writer is refused at once; the kernel releases the lock when the process
    ends, even by kill -9) and the marker naming the command. ValueError, before any work, when another
    process holds the lock or ``folder`` belongs to another command (unless ``force``)."""

    def __init__(self, folder: str | Path, command: str, force: bool = False) -> None:
        import fcntl

        self.folder = Path(folder)
        owner = folder_owner(self.folder)
        if owner is not None and owner != command and not force:
            raise ValueError(
                f"--out {str(self.folder)!r} holds the results of `turni {owner}`, not of `turni {command}`: "
                "choose another folder (or --force to write into it anyway)"
            )
        self.folder.mkdir(parents=True, exist_ok=True)
        self._fh = (self.folder / LOCK_FILE).open("a+")
        try:
            fcntl.flock(self._fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            self._fh.seek(0)
            holder = self._fh.read().strip() or "another process"
            self._fh.close()
            raise ValueError(busy(self.folder, holder)) from None
        self._fh.seek(0)
        self._fh.truncate()
        self._fh.write(f"turni {command} (pid {os.getpid()})\n")
        self._fh.flush()
        if owner != command:
            write_json(self.folder / OWNER_FILE, {"command": command})
        remove_stale_temporaries(self.folder)

    def release(self) -> None:
        if not self._fh.closed:
            self._fh.close()


def remove_stale_temporaries(folder: str | Path) -> list[Path]:
    """Remove the ``.NAME.*.tmp`` files :func:`atomic_write` leaves when a process is killed mid-write
    (only call it while holding the folder's :class:`FolderClaim`: then no writer is using them)."""
    removed = []
    for root in (Path(folder), *(p for p in Path(folder).iterdir() if p.is_dir())):
        for tmp in root.glob(".*.tmp"):
            with contextlib.suppress(OSError):
                tmp.unlink()
                removed.append(tmp)
    return removed


def check_space(folder: str | Path, need: int, what: str) -> None:
    """ValueError before any work when ``folder``'s file system has less than ``need`` bytes free."""
    probe = Path(folder).absolute()
    while not probe.exists():
        probe = probe.parent
    free = os.statvfs(probe).f_bavail * os.statvfs(probe).f_frsize
    if need > free:
        raise ValueError(
            f"{what} needs about {_size(need)} of disk space, but {str(probe)!r} has {_size(free)} free"
        )


def check_memory(
    need: int, what: str, hint: str = "fewer --steps, or a run in parts with --checkpoint/--resume"
) -> None:
    """ValueError before any work when ``need`` bytes exceed the memory this machine has available."""
    available = _available_memory()
    if available is not None and need > available:
        raise ValueError(
            f"{what} needs about {_size(need)} of memory, but {_size(available)} is available ({hint})"
        )


def _available_memory() -> int | None:
    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError):
        return None


def _size(n: float) -> str:
    for unit in ("B", "KB", "MB", "GB", "TB"):
        if n < 1024 or unit == "TB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024
    return f"{n:.1f} PB"
