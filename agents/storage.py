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
