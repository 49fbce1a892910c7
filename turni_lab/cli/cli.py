"""``turni``: the command line of turni-loop.

Each subcommand lives in ``turni_lab/cli/<name>.py`` and exposes ``HELP`` (one line),
``add_arguments(parser)`` and ``main(args) -> int``. Modules are imported
only for the subcommand that runs, so ``turni --help``
stays fast (no numpy, torch or rerun at start-up).
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

# name -> (module, one-line help). The order is the order of `turni --help`.
COMMANDS: dict[str, tuple[str, str]] = {
    "run": ("turni_lab.cli.run", "run one controller/model/strategy configuration, optionally live in Rerun"),
    "compare": ("turni_lab.cli.compare", "compare strategy/learner pairs over many seeds (chapter 6)"),
    "sweep": ("turni_lab.cli.sweep", "sweep a parameter grid of the chapter-4/5 tasks (process pool or Ray)"),
    "figures": ("turni_lab.cli.figures", "reproduce the thesis's figures and write a report"),
    "train": ("turni_lab.cli.train", "train a stable-baselines3 agent on a Turni env"),
    "enjoy": ("turni_lab.cli.enjoy", "run a trained stable-baselines3 policy, optionally live in Rerun"),
    "bench": ("turni_lab.cli.bench", "benchmarks: print figures and write them as JSON"),
}


def _top_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="turni",
        description="Active learning in the sensorimotor loop (G. Martius): envs, world models, experiments.",
    )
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
    parser = argparse.ArgumentParser(
        prog=f"turni {name}",
        description=getattr(module, "__doc__", help_text),
        formatter_class=argparse.RawDescriptionHelpFormatter,  # keeps the docstring's example lines
    )
    module.add_arguments(parser)
    args = parser.parse_args(rest)
    return int(module.main(args) or 0)


if __name__ == "__main__":
    sys.exit(main())
