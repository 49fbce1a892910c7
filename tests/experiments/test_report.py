"""report.select: float conditions match as np.isclose(rtol=1e-9, atol=0) does."""

from __future__ import annotations

import numpy as np
import pytest

from turni_lab.experiments.report import select

VALUES = [0.0, 1e-300, 0.1, 0.1 + 1e-12, 0.1 + 1e-9, 0.3, -0.3, 1.0, 3, 7, np.inf, -np.inf, np.nan, 1e300]


@pytest.mark.parametrize("want", [v for v in VALUES if isinstance(v, float)])
def test_select_matches_np_isclose(want):
    rows = [{"x": have, "i": i} for i, have in enumerate(VALUES)]
    got = [r["i"] for r in select(rows, x=want)]
    expected = [i for i, have in enumerate(VALUES) if np.isclose(have, want, rtol=1e-9, atol=0)]
    assert got == expected


def test_select_other_types_compare_equal():
    rows = [{"order": "ordered", "n": 4}, {"order": "sampled", "n": 4}, {"order": "ordered"}]
    assert select(rows, order="ordered", n=4) == [rows[0]]
    assert select(rows, n=None) == [rows[2]]
