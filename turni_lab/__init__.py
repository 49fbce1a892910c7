"""turni_lab: the ``turni`` command line (:mod:`turni_lab.cli`) and the thesis's experiments
(:mod:`turni_lab.experiments`), in one package with a name no other project installs.

``__version__`` is the installed distribution's (``turni-loop``, declared once in pyproject.toml).
:func:`check_agents_package` finds another distribution's top-level ``agents`` (the OpenAI Agents SDK,
``openai-agents``, installs one) shadowing turni's; the ``turni`` command says so in one line.
"""

from __future__ import annotations

import importlib.metadata
import importlib.util
from pathlib import Path

DISTRIBUTION = "turni-loop"
try:
    __version__ = importlib.metadata.version(DISTRIBUTION)
except importlib.metadata.PackageNotFoundError:  # pragma: no cover - run from a source tree
    __version__ = "0+unknown"

_OURS = ("loop.py", "strategies.py", "rl/__init__.py")  # files only turni's agents package has


def check_agents_package() -> str | None:
    """None if ``import agents`` finds turni's package, else a one-line message naming what it finds
    (nothing is imported: the other package may fail on import, as openai-agents does without openai)."""
    spec = importlib.util.find_spec("agents")
    if spec is None or spec.origin is None:
        return f"the package 'agents' of {DISTRIBUTION} is not installed (pip install -e .)"
    folder = Path(spec.origin).parent
    if all((folder / name).is_file() for name in _OURS):
        return None
    others = [d for d in importlib.metadata.packages_distributions().get("agents", []) if d != DISTRIBUTION]
    by = f" (installed by {', '.join(sorted(set(others)))})" if others else ""
    return (
        f"'import agents' finds {folder}{by}, not turni's agents package: another distribution's top-level "
        f"'agents' shadows it; uninstall that one or use a separate virtual environment"
    )


def main() -> int:
    """The ``turni`` command: the agents check, then :func:`turni_lab.cli.cli.main`."""
    import sys

    problem = check_agents_package()
    if problem is not None:
        print(f"turni: error: {problem}", file=sys.stderr)
        return 2
    from turni_lab.cli.cli import main as cli_main

    return cli_main()
