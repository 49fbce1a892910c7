"""Build argparse options from parameter dataclasses, so ``--help`` documents every parameter once.

A field is documented by ``field(metadata={"help": "...", "range": "[0, 1]"})``. Flags are the field
names in kebab case (``damping`` -> ``--damping``, ``max_iter`` -> ``--max-iter``); a boolean field is a
switch pair (``gate`` -> ``--gate`` / ``--no-gate``, argparse's ``BooleanOptionalAction``). With
``lists=True`` each option takes a comma-separated list (sweeps, booleans too: ``--gate true,false``); the
result then maps names to lists of values.

Bad input is a :class:`UsageError` (a ValueError) whose message names the parameter, what was expected
and what came; ``turni`` prints it on one line and exits with status 2. Float flags and TOML values
must be finite (every range of the project is finite). :func:`check_output` checks an output path
before any work; :func:`write_config` writes the ``config.toml`` an output folder carries (every
parameter, the package version and the git commit), which ``--config`` reads back.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import sys
import types

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib
import typing
from pathlib import Path
from typing import Any


class UsageError(ValueError):
    """Bad input from the user: ``turni`` prints the message on one line and exits with status 2."""


def flag(name: str) -> str:
    return "--" + name.replace("_", "-")


def finite_float(text: str) -> float:
    """argparse type of float flags: a finite number (``nan``/``inf`` are refused)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def _scalar_type(tp: Any) -> Any:
    """The converter for a field type: int, float, str or bool; Optional[X] -> X."""
    origin = typing.get_origin(tp)
    if origin in (typing.Union, types.UnionType):  # Optional[X] and X | None
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        return _scalar_type(args[0]) if len(args) == 1 else str
    if tp is bool:
        return _parse_bool
    if tp is float:
        return finite_float
    if tp in (int, str):
        return tp
    return str


def _parse_bool(text: str) -> bool:
    lowered = text.strip().lower()
    if lowered in ("1", "true", "yes", "on"):
        return True
    if lowered in ("0", "false", "no", "off"):
        return False
    raise argparse.ArgumentTypeError(f"expected a boolean (true/false), got {text!r}")


def add_dataclass_arguments(
    parser: argparse.ArgumentParser | argparse._ArgumentGroup,
    cls: type,
    *,
    lists: bool = False,
    skip: tuple[str, ...] = (),
    rename: dict[str, str] | None = None,
) -> None:
    """Add one option per field of the dataclass ``cls`` (defaults and ranges in the help text).
    rename: field -> option name where two classes of one command share a field name (``turni train``:
    the world model's ``gamma`` is ``--model-gamma``, ``--gamma`` is SB3's discount)."""
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        if f.name in skip or not f.init:
            continue
        name = (rename or {}).get(f.name, f.name)
        convert = _scalar_type(hints[f.name])
        default = f.default if f.default is not dataclasses.MISSING else None
        help_text = f.metadata.get("help", "")
        if "range" in f.metadata:
            help_text += f" Range {f.metadata['range']}."
        help_text += f" Default: {default}."
        if lists:
            help_text += " Comma-separated list to sweep."

            def convert_list(text: str, _c: Any = convert, _n: str = name) -> list[Any]:
                try:
                    return [_c(part) for part in text.split(",") if part != ""]
                except (ValueError, argparse.ArgumentTypeError) as err:
                    raise argparse.ArgumentTypeError(f"{flag(_n)}: {err}") from err

            parser.add_argument(flag(name), dest=name, type=convert_list, default=None, help=help_text)
        elif convert is _parse_bool:  # a switch: --gate / --no-gate (None: not given, the default holds)
            parser.add_argument(flag(name), dest=name, action=argparse.BooleanOptionalAction,
                                default=None, help=help_text)  # fmt: skip
        else:
            parser.add_argument(flag(name), dest=name, type=convert, default=None, help=help_text)


def dataclass_from_args(
    cls: type,
    args: argparse.Namespace,
    config: dict[str, Any] | None = None,
    rename: dict[str, str] | None = None,
) -> Any:
    """An instance of ``cls``: command-line values override ``config`` (TOML) values override defaults.
    rename: as for :func:`add_dataclass_arguments` (the option and TOML key of a field)."""
    values: dict[str, Any] = {}
    hints = typing.get_type_hints(cls)
    names = {(rename or {}).get(f.name, f.name): f.name for f in dataclasses.fields(cls) if f.init}
    for key, value in (config or {}).items():
        option = key.replace("-", "_")
        if option in names:
            values[names[option]] = check_config_value(key, value, hints[names[option]])
    for option, name in names.items():
        value = getattr(args, option, None)
        if value is not None:
            values[name] = value
    return cls(**values)


def load_config(path: str | Path | None) -> dict[str, Any]:
    """Read a TOML config whose keys are the parameter names; a clear error if it cannot be read."""
    if path is None:
        return {}
    path = Path(path)
    if path.is_dir():
        raise UsageError(f"--config: expected a TOML file, got the folder {str(path)!r}")
    try:
        with path.open("rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError as err:
        raise UsageError(f"config file {str(path)!r} does not exist") from err
    except OSError as err:
        raise UsageError(f"config file {str(path)!r} cannot be read: {err.strerror or err}") from err
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as err:
        raise UsageError(f"config file {str(path)!r} is not valid TOML: {err}") from err
    except RecursionError:
        raise UsageError(f"config file {str(path)!r} is nested too deeply to be a parameter file") from None


_KINDS = {int: "an integer", float: "a finite number", str: "a string", bool: "true or false"}


def check_config_value(key: str, value: Any, tp: Any) -> Any:
    """A TOML value checked against a field type (int, float, str, bool, Optional of one of them).

    Returns the value (an int where a float is expected becomes a float); a :class:`UsageError` naming
    the key otherwise, e.g. ``config key 'learning_rate': expected a finite number, got 'fast'``.
    """
    origin = typing.get_origin(tp)
    if origin in (typing.Union, types.UnionType):  # Optional[X] and X | None
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        tp = args[0] if len(args) == 1 else Any
    if tp not in _KINDS:
        return value
    if tp is str and isinstance(value, (int, float)) and not isinstance(value, bool):
        return str(value)  # string fields of numbers ("0.1", "1,1"): 0.1 is written as the flag would be
    ok = (
        isinstance(value, bool)
        if tp is bool
        else isinstance(value, str)
        if tp is str
        else isinstance(value, int) and not isinstance(value, bool)
        if tp is int
        else isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    )
    if not ok:
        raise UsageError(f"config key {key!r}: expected {_KINDS[tp]}, got {value!r}")
    return float(value) if tp is float else value


def check_output(path: str | Path | None, name: str, kind: str = "dir") -> Path | None:
    """Check before any work that ``path`` can be written: ``kind="dir"`` (a folder, made later if
    missing) or ``"file"``. Nothing is created. UsageError naming ``name`` (e.g. ``--out``) otherwise."""
    if path is None:
        return None
    if not isinstance(path, (str, os.PathLike)) or str(path) == "":
        raise UsageError(f"{name}: expected a path, got {path!r}")
    path = Path(path)
    if kind == "dir" and path.exists() and not path.is_dir():
        raise UsageError(f"{name}: expected a folder, got the existing file {str(path)!r}")
    if kind == "file" and path.is_dir():
        raise UsageError(f"{name}: expected a file name, got the existing folder {str(path)!r}")
    if path.exists() and not os.access(path, os.W_OK):
        raise UsageError(f"{name}: {str(path)!r} is not writable")
    parent = (path if kind == "dir" else path.parent).absolute()
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise UsageError(f"{name}: cannot create {str(path)!r}: {str(parent)!r} is a file, not a folder")
    try:  # a probe file (removed at once): os.access says yes to root even on read-only file systems
        import tempfile

        with tempfile.TemporaryFile(dir=parent, prefix=".turni-probe-"):
            pass
    except OSError as err:
        raise UsageError(
            f"{name}: cannot write {str(path)!r}: the folder {str(parent)!r} is not writable "
            f"({err.strerror or err})"
        ) from None
    return path


CONFIG_FILE = "config.toml"


def provenance() -> dict[str, str]:
    """``{"version": ..., "commit": ...}``: the installed turni-loop version and, when the code runs
    from a git checkout, its commit (``+dirty`` with uncommitted changes; ``"none"`` outside git)."""
    import subprocess
    from importlib import metadata

    try:
        version = metadata.version("turni-loop")
    except metadata.PackageNotFoundError:
        version = "unknown"
    commit = "none"
    here = Path(__file__).resolve().parent
    try:

        def git(*argv: str) -> str:
            done = subprocess.run(["git", "-C", str(here), *argv], capture_output=True, text=True, timeout=5)
            if done.returncode:
                raise subprocess.SubprocessError(done.stderr)
            return done.stdout.strip()

        head = git("rev-parse", "HEAD")
        dirty = git("status", "--porcelain", "--untracked-files=no")
        commit = head + ("+dirty" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        pass
    return {"version": version, "commit": commit}


def _toml_ready(value: Any, name: str) -> Any:
    """``value`` as TOML can hold it: numpy values as Python ones, tuples as lists, None (the default)
    left out of tables; a UsageError naming ``name`` for what TOML cannot hold (None in a list, text
    that is not UTF-8, other types)."""
    from agents.storage import _plain

    value = _plain(value)
    if isinstance(value, dict):
        return {str(k): _toml_ready(v, f"{name}.{k}") for k, v in value.items() if v is not None}
    if isinstance(value, (list, tuple)):
        if any(v is None for v in value):
            raise UsageError(f"{name}: TOML cannot hold a list with none in it, got {value!r}")
        return [_toml_ready(v, f"{name}[{i}]") for i, v in enumerate(value)]
    if isinstance(value, str):
        try:
            value.encode("utf-8")
        except UnicodeEncodeError:
            raise UsageError(f"{name}: expected text that is valid UTF-8, got {value!r}") from None
        return value
    if isinstance(value, (bool, int, float)):
        return value
    raise UsageError(f"{name}: TOML cannot hold a value of type {type(value).__name__}, got {value!r}")


def _comment(text: str) -> str:
    """``text`` safe inside a TOML comment: control characters (a newline would end the comment and
    start keys) escaped as ``\\n``, ``\\x7f`` ..."""
    return "".join(c if c == "\t" or (c >= " " and c != "\x7f") else repr(c)[1:-1] for c in text)


def config_toml(values: dict[str, Any], command: str) -> str:
    """A flat TOML document of ``values`` written by tomli-w (None values are left out: they mean "the
    default"), headed by comments with the command, the package version and the git commit.
    UsageError naming the key of a value TOML cannot hold."""
    import shlex

    import tomli_w

    info = provenance()
    argv = [a.encode("utf-8", "backslashreplace").decode("utf-8") for a in sys.argv]
    lines = [
        f"# turni {command}: every parameter of this run; `turni {command} --config THIS_FILE` repeats it",
        f"# turni-loop {info['version']}, git commit {info['commit']}",
        "# command line: " + _comment(shlex.join(argv)) if argv and argv[0] else "# (called from Python)",
    ]
    lines += [_comment(f"# {key}: none (the default)") for key, value in values.items() if value is None]
    table = {str(k): _toml_ready(v, str(k)) for k, v in values.items() if v is not None}
    return "\n".join(lines) + "\n" + tomli_w.dumps(table)


def write_config(folder: str | Path, values: dict[str, Any], command: str) -> Path:
    """Write ``folder/config.toml`` (atomically, making the folder) and return its path."""
    from agents.storage import write_text

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    return write_text(folder / CONFIG_FILE, config_toml(values, command))


def apply_config(
    args: argparse.Namespace, options: dict[str, tuple[type, Any]], config: dict[str, Any] | None = None
) -> None:
    """Fill the options a command line left unset (None) from its ``--config`` TOML, else the default.

    options: name -> (type, default); TOML values are type-checked (:func:`check_config_value`) and
    an unknown key is a UsageError with a did-you-mean. A default of ``...`` marks a required option.
    config: the TOML already read (its other keys checked by the caller); None reads ``args.config``.
    """
    import difflib

    if config is None:
        config = load_config(getattr(args, "config", None))
    for key in config:
        if key.replace("-", "_") not in options:
            close = difflib.get_close_matches(key, sorted(options), n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise UsageError(f"config file {args.config!r}: unknown key {key!r}{hint}")
    values = {k.replace("-", "_"): v for k, v in config.items()}
    for name, (tp, default) in options.items():
        if getattr(args, name, None) is not None:
            continue
        if name in values:
            value = check_config_value(name, values[name], tp)
        elif default is ...:
            raise UsageError(f"{flag(name)} is required (on the command line or in --config)")
        else:
            value = default
        setattr(args, name, value)
