"""Reading sweep rows back and writing ``report.md``: each thesis claim beside what was measured.

Rows are those of :func:`turni_lab.experiments.runner.run_tasks` (one per seed and configuration).
Presentations of unsolved runs are counted at the cap, as in the thesis's
plots (§4.6.3: "flat regions at this level
which do not reflect the true behaviour").
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from math import isfinite
from pathlib import Path
from typing import Any

import numpy as np


def select(rows: Iterable[dict[str, Any]], **conditions: Any) -> list[dict[str, Any]]:
    """Rows whose fields equal every given condition (floats compared with a relative 1e-9)."""

    def ok(row: dict[str, Any]) -> bool:
        for k, v in conditions.items():
            have = row.get(k)
            if isinstance(v, float) and isinstance(have, (int, float)):
                # np.isclose(have, v, rtol=1e-9, atol=0) for two scalars, without its array machinery
                # (millions of calls in a chapter-4 report): infinities only equal to themselves, NaN never
                if not (have == v or (isfinite(have) and isfinite(v) and abs(have - v) <= 1e-9 * abs(v))):
                    return False
            elif have != v:
                return False
        return True

    return [r for r in rows if ok(r)]


def counted(row: dict[str, Any], value: str = "presentations") -> float:
    """The measure of one run, unsolved runs counted at the cap."""
    return float(row[value]) if row.get("solved", True) else float(row["cap"])


def runs_matrix(
    rows: list[dict[str, Any]],
    key: str,
    values: Sequence[Any],
    value: str = "presentations",
    **conditions: Any,
) -> np.ndarray:
    """(n_seeds, len(values)) of the measure per seed along one parameter (NaN where a run is missing).

    value 'presentations' counts unsolved runs at the cap; other values are taken as they are."""
    columns = []
    for v in values:
        sel = sorted(select(rows, **{key: v}, **conditions), key=lambda r: r["seed"])
        columns.append([counted(r) if value == "presentations" else float(r[value]) for r in sel])
    n = max((len(c) for c in columns), default=0)
    out = np.full((n, len(values)), np.nan)
    for j, c in enumerate(columns):
        out[: len(c), j] = c
    return out


def mean_of(rows: list[dict[str, Any]], value: str = "presentations", **conditions: Any) -> float:
    """Mean measure over the selected runs (presentations counted at the cap); NaN if none."""
    sel = select(rows, **conditions)
    if not sel:
        return float("nan")
    return float(np.mean([counted(r) if value == "presentations" else float(r[value]) for r in sel]))


def success(rows: list[dict[str, Any]], **conditions: Any) -> float:
    """Fraction of the selected runs that solved the task; NaN if none."""
    sel = select(rows, **conditions)
    return float(np.mean([bool(r["solved"]) for r in sel])) if sel else float("nan")


@dataclass
class Claim:
    """One line of the report: a claim of the thesis, what was measured, and the verdict."""

    section: str
    claim: str
    measured: str
    reproduced: bool | None  # None: inconclusive / not measurable here
    note: str = ""

    def __post_init__(self) -> None:
        if self.reproduced is not None:  # numpy booleans from the verdict rules
            self.reproduced = bool(self.reproduced)


def write_report(
    path: str | Path, title: str, intro: str, claims: list[Claim], figures: list[tuple[str, str]]
) -> Path:
    """Write the markdown report: intro, a table of claims (verdicts), notes, and the figure list."""
    verdict = {True: "yes", False: "**no**", None: "inconclusive"}
    lines = [f"# {title}", "", intro, "", "| § | thesis claim | measured | reproduces |", "|---|---|---|---|"]
    for c in claims:
        cell = c.measured.replace("|", "/").replace("\n", " ")
        lines.append(f"| {c.section} | {c.claim} | {cell} | {verdict[c.reproduced]} |")
    notes = [c for c in claims if c.note]
    if notes:
        lines += ["", "## Notes", ""]
        lines += [f"- **{c.section}, {c.claim[:60]}...**: {c.note}" for c in notes]
    lines += ["", "## Figures", ""]
    lines += [f"- `{name}`: {caption}" for name, caption in figures]
    n_yes = sum(c.reproduced is True for c in claims)
    n_no = sum(c.reproduced is False for c in claims)
    lines += [
        "",
        f"{n_yes} of {len(claims)} claims reproduced, {n_no} did not, "
        f"{len(claims) - n_yes - n_no} inconclusive.",
        "",
    ]
    path = Path(path)
    from agents.storage import write_text

    write_text(path, "\n".join(lines))  # atomically
    return path
