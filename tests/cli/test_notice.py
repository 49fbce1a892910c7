"""The "compiling (once)" notice: printed when numba really compiles, not when nothing compiles."""

from __future__ import annotations

from turni_lab.cli.notice import MESSAGE, first_compile


class _Bar:
    def __init__(self) -> None:
        self.lines: list[str] = []

    def write(self, text: str) -> None:
        self.lines.append(text)


def test_notice_on_a_real_compile_and_silence_after():
    import numba

    @numba.njit(cache=False)
    def twice(x):  # a fresh function: its first call compiles
        return 2 * x

    bar = _Bar()
    with first_compile(bar):
        assert twice(3) == 6
        assert twice(4) == 8  # the same signature: no second compile, no second message
    assert bar.lines == [MESSAGE]
    again = _Bar()
    with first_compile(again):
        assert twice(5) == 10  # compiled already
    assert again.lines == []
