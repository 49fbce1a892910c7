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


def test_the_cli_notice_around_the_loops_says_it_once(monkeypatch):
    """``turni run`` holds its notice (via the progress bar) around the loop's own (agents.fast); one
    compile printed it twice, once through the bar and once on stderr."""
    import numba

    from agents import fast

    @numba.njit(cache=False)
    def thrice(x):  # a fresh function: its first call compiles
        return 3 * x

    monkeypatch.setattr(fast, "_said", [])
    bar, loop = _Bar(), _Bar()
    with first_compile(bar), fast.compile_notice(loop.write):
        assert thrice(3) == 9
    assert bar.lines + loop.lines == [MESSAGE]
