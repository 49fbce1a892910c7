"""agents.compare's printed table: every value in its own column, however wide (a HalfCheetah-v5 det of
~1e5 used to run into its neighbours: ``119967.32412403.369``)."""

from __future__ import annotations

from agents.compare import COLUMNS, table


def test_every_cell_stays_a_column_of_its_own_for_wide_values():
    wide = {"label": "far/backmodel", "det_mean": 119967.324, "det_std": 12403.369, "det_good": 2,
            "abs_det_mean": -119967.324, "abs_forward_mean": float("nan"), "abs_turn_mean": 0.5,
            "active_fraction": 1.0, "mean_active_run": 123456789.0, "diverged": 0, "seeds": 2}  # fmt: skip
    narrow = {**wide, "label": "passive/backprop", "det_mean": -0.0001, "det_std": 0.0}
    head, _, *rows = table([wide, narrow]).splitlines()
    for row in rows:
        assert len(row.split()) == 1 + len(COLUMNS) + 1, row
    assert rows[0].split()[1:4] == ["1.2e+05", "1.24e+04", "2/2"]
    assert rows[1].split()[1] == "-0.000"  # values that fit keep .3f, as before
