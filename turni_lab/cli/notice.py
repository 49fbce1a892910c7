"""Say "compiling (once)" when the numba kernels compile, so a first run does not look stuck.

The kernels are compiled on their first call and cached on disk (``cache=True``); a later run loads
them in well under a second and prints nothing. The message is driven by numba's event API
(``numba:compile`` start events): it appears only when a compile really happens, once per process.
"""

from __future__ import annotations

import contextlib
import sys
from collections.abc import Iterator
from typing import Any

MESSAGE = "compiling the numba kernels (once: they are cached for later runs, ~20 s)..."


@contextlib.contextmanager
def first_compile(bar: Any = None) -> Iterator[None]:
    """Within the block, print :data:`MESSAGE` at the first numba compile (via ``bar.write`` if given)."""
    try:
        from numba.core import event
    except ImportError:  # numba absent: nothing compiles
        yield
        return
    said: list[bool] = []

    class _Notice(event.Listener):
        def on_start(self, ev: Any) -> None:
            if not said:
                said.append(True)
                (bar.write if bar is not None else lambda m: print(m, file=sys.stderr))(MESSAGE)

        def on_end(self, ev: Any) -> None:
            pass

    with event.install_listener("numba:compile", _Notice()):
        yield
