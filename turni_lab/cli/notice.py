"""Say "compiling (once)" when the numba kernels compile, so a first run does not look stuck.

The kernels are compiled on their first call and cached on disk (``cache=True``); a later run loads
them in well under a second and prints nothing. The message is driven by numba's event API
(``numba:compile`` start events): it appears only when a compile really happens, once per process.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from typing import Any


def __getattr__(name: str) -> Any:
    """``MESSAGE``: the loop's own compile notice (imported on use: agents.fast loads numba)."""
    if name == "MESSAGE":
        from agents.fast import COMPILE_MESSAGE

        return COMPILE_MESSAGE
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


@contextlib.contextmanager
def first_compile(bar: Any = None) -> Iterator[None]:
    """Within the block, print the compile notice at the first numba compile (via ``bar.write`` if
    given); the loop's own notice (:func:`agents.fast.compile_notice`) is the same one, said once per
    process."""
    try:
        from agents.fast import compile_notice
    except ImportError:  # numba absent: nothing compiles
        yield
        return
    with compile_notice(bar.write if bar is not None else None, once=False):
        yield
