"""Build argparse options from parameter dataclasses, so ``--help`` documents every parameter once.

A field is documented by ``field(metadata={"help": "...", "range": "[0, 1]"})``. Flags are the field
names in kebab case (``damping`` -> ``--damping``, ``max_iter`` -> ``--max-iter``). With ``lists=True``
each option takes a comma-separated list (sweeps); the result then maps names to lists of values.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib
import typing
from pathlib import Path
from typing import Any


def flag(name: str) -> str:
    return "--" + name.replace("_", "-")


def _scalar_type(tp: Any) -> Any:
    """The converter for a field type: int, float, str or bool; Optional[X] -> X."""
    origin = typing.get_origin(tp)
    if origin is typing.Union or str(origin) == "types.UnionType":
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        return _scalar_type(args[0]) if len(args) == 1 else str
    if tp is bool:
        return _parse_bool
    if tp in (int, float, str):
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
) -> None:
    """Add one option per field of the dataclass ``cls`` (defaults and ranges in the help text)."""
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        if f.name in skip or not f.init:
            continue
        convert = _scalar_type(hints[f.name])
        default = f.default if f.default is not dataclasses.MISSING else None
        help_text = f.metadata.get("help", "")
        if "range" in f.metadata:
            help_text += f" Range {f.metadata['range']}."
        help_text += f" Default: {default}."
        if lists:
            help_text += " Comma-separated list to sweep."

            def convert_list(text: str, _c: Any = convert, _n: str = f.name) -> list[Any]:
                try:
                    return [_c(part) for part in text.split(",") if part != ""]
                except (ValueError, argparse.ArgumentTypeError) as err:
                    raise argparse.ArgumentTypeError(f"{flag(_n)}: {err}") from err

            parser.add_argument(flag(f.name), dest=f.name, type=convert_list, default=None, help=help_text)
        else:
            parser.add_argument(flag(f.name), dest=f.name, type=convert, default=None, help=help_text)


def dataclass_from_args(cls: type, args: argparse.Namespace, config: dict[str, Any] | None = None) -> Any:
    """An instance of ``cls``: command-line values override ``config`` (TOML) values override defaults."""
    values: dict[str, Any] = {}
    names = {f.name for f in dataclasses.fields(cls) if f.init}
    for key, value in (config or {}).items():
        name = key.replace("-", "_")
        if name in names:
            values[name] = value
    for name in names:
        value = getattr(args, name, None)
        if value is not None:
            values[name] = value
    return cls(**values)


def load_config(path: str | Path | None) -> dict[str, Any]:
    """Read a TOML config whose keys are the parameter names; a clear error if it cannot be read."""
    if path is None:
        return {}
    path = Path(path)
    try:
        with path.open("rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError as err:
        raise ValueError(f"config file {str(path)!r} does not exist") from err
    except tomllib.TOMLDecodeError as err:
        raise ValueError(f"config file {str(path)!r} is not valid TOML: {err}") from err
