"""``turni``: the command line of turni-loop.

Each subcommand lives in ``turni_lab/cli/<name>.py`` and exposes ``HELP`` (one line),
``add_arguments(parser)`` and ``main(args) -> int``. Modules are imported
only for the subcommand that runs, so ``turni --help``
stays fast (no numpy, torch or rerun at start-up).

What every subcommand gets from here, whatever flags it declares:

- no prefix matching (``--ste`` is not ``--steps``) and a did-you-mean for a mistyped flag;
- rl-zoo3's spellings as aliases: ``-n/--n-timesteps`` for ``--steps``, ``-f/--folder`` for ``--out``,
  and ``--progress`` beside ``--no-progress``;
- every output flag (:data:`OUTPUT_DIRS`, :data:`OUTPUT_FILES`) checked for writability before any work;
- a :class:`~turni_lab.cli.params.UsageError` printed on one line with exit status 2;
- SIGTERM handled like Ctrl-C (KeyboardInterrupt: finished work is kept and said where);
- output folders that a failed command created and left empty are removed.
"""

from __future__ import annotations

import argparse
import contextlib
import difflib
import importlib
import os
import signal
import sys
import typing
from collections.abc import Sequence
from pathlib import Path

from turni_lab.cli.params import UsageError, check_output

# name -> (module, one-line help). The order is the order of `turni --help`.
COMMANDS: dict[str, tuple[str, str]] = {
    "run": ("turni_lab.cli.run", "run one controller/model/strategy configuration, optionally live in Rerun"),
    "compare": ("turni_lab.cli.compare", "compare strategy/learner pairs over many seeds (chapter 6)"),
    "sweep": ("turni_lab.cli.sweep", "sweep a parameter grid of the chapter-4/5 tasks (process pool or Ray)"),
    "figures": ("turni_lab.cli.figures", "reproduce the thesis's figures and write a report"),
    "train": ("turni_lab.cli.train", "train a stable-baselines3 agent on any Gymnasium Box env"),
    "enjoy": ("turni_lab.cli.enjoy", "run a trained stable-baselines3 policy, optionally live in Rerun"),
    "bench": ("turni_lab.cli.bench", "benchmarks: print figures and write them as JSON"),
}


# flag -> aliases (rl-zoo3's spellings), added where a subcommand has the flag
ALIASES: dict[str, tuple[str, ...]] = {"--steps": ("-n", "--n-timesteps"), "--out": ("-f", "--folder"),
                                       "--tensorboard-log": ("-tb",), "--trained-agent": ("-i",)}  # fmt: skip
OUTPUT_DIRS = ("out",)  # argument dests that name an output folder
OUTPUT_FILES = ("checkpoint", "rerun_save", "json")  # ... and an output file


class Parser(argparse.ArgumentParser):
    """An ArgumentParser without prefix matching whose unknown-flag error has a did-you-mean."""

    def __init__(self, *args: object, **kwargs: object) -> None:
        kwargs.setdefault("allow_abbrev", False)
        super().__init__(*args, **kwargs)  # type: ignore[arg-type]

    def parse_args(self, args=None, namespace=None):  # noqa: ANN001, ANN201 - argparse's signature
        parsed, extras = self.parse_known_args(args, namespace)
        if extras:
            tokens = list(sys.argv[1:] if args is None else args)
            switch = _switch_with_value(self, tokens, extras[0])
            if switch:
                self.error(switch)
            first = next((e for e in extras if e.startswith("-")), extras[0])
            options = sorted(o for o in self._option_string_actions if o.startswith("--"))
            close = difflib.get_close_matches(first.split("=")[0], options, n=1, cutoff=0.6)
            hint = f" (did you mean {close[0]}?)" if close else ""
            self.error(f"unrecognized argument {first!r}{hint}")
        return parsed

    def error(self, message: str) -> typing.NoReturn:
        """One line (no usage block): ``turni run: error: ... (see turni run --help)``."""
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _switch_with_value(parser: argparse.ArgumentParser, tokens: list[str], extra: str) -> str | None:
    """The message for ``--gate true`` (a switch given a value), else None."""
    if extra.lower() not in ("true", "false", "yes", "no", "on", "off", "1", "0") or extra not in tokens:
        return None
    i = tokens.index(extra)
    action = parser._option_string_actions.get(tokens[i - 1]) if i > 0 else None
    if not isinstance(action, argparse.BooleanOptionalAction):
        return None
    on = action.option_strings[0]
    off = next((o for o in action.option_strings if o.startswith("--no-")), "--no-" + on[2:])
    return f"{tokens[i - 1]} is a switch: write {on} or {off}, got {tokens[i - 1]} {extra}"


def add_conventions(parser: argparse.ArgumentParser) -> None:
    """Aliases for ``--steps``/``--out`` and ``--progress`` beside ``--no-progress`` (where present)."""
    table = parser._option_string_actions  # argparse keeps no public map of option strings
    for name, aliases in ALIASES.items():
        action = table.get(name)
        for alias in aliases:
            if action is not None and alias not in table:
                action.option_strings = [*action.option_strings, alias]  # typed Sequence[str] in typeshed
                table[alias] = action
    if "--no-progress" in table and "--progress" not in table:
        parser.add_argument("--progress", dest=table["--no-progress"].dest, action="store_false",
                            help="show progress bars (the default)")  # fmt: skip
    elif "--progress" in table and "--no-progress" not in table and table["--progress"].nargs is None:
        action = table["--progress"]  # a dataclass bool field (--progress BOOL): also --progress alone
        action.nargs, action.const = "?", True
        parser.add_argument("--no-progress", dest=action.dest, action="store_const", const=False,
                            help="no progress bars (= --progress false)")  # fmt: skip


def _outputs(parser: argparse.ArgumentParser, args: argparse.Namespace) -> list[Path]:
    """Check every output path given on the command line; return the folders to make (for cleanup)."""
    paths = []
    for action in parser._actions:
        value: typing.Any = getattr(args, action.dest, None)
        if value is None or action.dest not in OUTPUT_DIRS + OUTPUT_FILES:
            continue
        kind = "dir" if action.dest in OUTPUT_DIRS else "file"
        flag = action.option_strings[0] if action.option_strings else action.dest
        if isinstance(value, (str, os.PathLike)) and str(value):
            _check_name(Path(value), flag)
        path = check_output(value, flag, kind)
        assert path is not None, "check_output returns the path it was given"
        paths.append(path if kind == "dir" else path.parent)
    return paths


def _check_name(path: Path, flag: str) -> None:
    """UsageError unless every part of ``path`` is a name the file system and UTF-8 can hold."""
    try:
        encoded = [part.encode("utf-8") for part in path.parts]
    except UnicodeEncodeError:
        raise UsageError(f"{flag}: expected a path of valid UTF-8 text, got {str(path)!r}") from None
    parent = path.absolute().parent
    while not parent.exists():
        parent = parent.parent
    try:
        longest = os.pathconf(parent, "PC_NAME_MAX")
    except (OSError, ValueError):
        longest = 255
    for part in encoded:
        if len(part) > longest:
            raise UsageError(
                f"{flag}: expected names of at most {longest} bytes, got one of {len(part)} in {str(path)!r}"
            )


def _missing_top(path: Path) -> Path | None:
    """The highest folder of ``path``'s chain that does not exist yet (None if ``path`` exists)."""
    path = path.absolute()
    if path.exists():
        return None
    while not path.parent.exists():
        path = path.parent
    return path


def _remove_empty(top: Path) -> None:
    """Remove ``top`` and the folders under it if they hold no file (never removes a file)."""
    if not top.is_dir():
        return
    for root, _dirs, _files in os.walk(top, topdown=False):
        with contextlib.suppress(OSError):
            os.rmdir(root)


def _sigterm(signum: int, frame: object) -> None:
    raise KeyboardInterrupt(f"signal {signum}")


def _top_parser() -> argparse.ArgumentParser:
    parser = Parser(
        prog="turni",
        description="Active learning in the sensorimotor loop (G. Martius): envs, world models, experiments.",
    )
    from turni_lab import __version__

    parser.add_argument("-V", "--version", action="version", version=f"turni {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (_, help_text) in COMMANDS.items():
        sub.add_parser(name, help=help_text, add_help=False)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] not in COMMANDS:
        parser = _top_parser()
        if argv and not argv[0].startswith("-"):
            import difflib

            close = difflib.get_close_matches(argv[0], list(COMMANDS), n=1)
            hint = f" Did you mean {close[0]!r}?" if close else ""
            parser.error(f"unknown command {argv[0]!r}.{hint}")
        parser.parse_args(argv)  # prints help for -h / --help
        parser.print_help()
        return 0 if argv else 2
    name, rest = argv[0], argv[1:]
    module_name, help_text = COMMANDS[name]
    module = importlib.import_module(module_name)
    parser = Parser(
        prog=f"turni {name}",
        description=getattr(module, "__doc__", help_text),
        formatter_class=argparse.RawDescriptionHelpFormatter,  # keeps the docstring's example lines
    )
    module.add_arguments(parser)
    add_conventions(parser)
    args = parser.parse_args(rest)
    try:
        tops = [t for t in (_missing_top(p) for p in _outputs(parser, args)) if t is not None]
    except UsageError as err:
        parser.exit(2, f"turni {name}: error: {err}\n")
    if signal.getsignal(signal.SIGTERM) is signal.SIG_DFL:
        signal.signal(signal.SIGTERM, _sigterm)  # SIGTERM ends the work like Ctrl-C: finished work kept
    code = 1
    try:
        code = int(module.main(args) or 0)
    except UsageError as err:
        print(f"turni {name}: error: {err}", file=sys.stderr)
        code = 2
    except KeyboardInterrupt:
        print(f"\nturni {name}: interrupted", file=sys.stderr)
        code = 130
    except BrokenPipeError:  # `turni run | head`: the reader left; no traceback
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        code = 141
    except OSError as err:  # the disk (full, gone read-only) or the OS: one line, what failed
        where = f"{err.filename}: " if err.filename else ""
        print(f"turni {name}: error: {where}{err.strerror or err} (finished work written before it is "
              "kept; the file being written was left as it was)", file=sys.stderr)  # fmt: skip
        code = 1
    except RecursionError:
        print(f"turni {name}: error: an input is nested too deeply to be read", file=sys.stderr)
        code = 2
    except Exception as err:  # noqa: BLE001 - only the failures that say what was kept, e.g. a worker died
        if not getattr(err, "one_line", False):
            raise
        print(f"turni {name}: error: {err}", file=sys.stderr)
        code = 1
    finally:
        if code != 0:
            for top in tops:
                _remove_empty(top)
    return code


if __name__ == "__main__":
    sys.exit(main())
