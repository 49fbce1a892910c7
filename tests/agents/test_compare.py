"""agents.compare's printed table: every value in its own column, however wide (a HalfCheetah-v5 det of
~1e5 used to run into its neighbours: ``119967.32412403.369``)."""

from __future__ import annotations

from agents.compare import COLUMNS, table


def test_every_cell_stays_a_column_of_its_own_for_wide_values():
    wide = {"label": "far/backmodel", "det_mean": 119967.324, "det_std": 12403.369, "det_good": 2,
            "abs_det_mean": -119967.324, "abs_forward_mean": 0.25, "abs_turn_mean": 0.5,
            "active_fraction": 1.0, "mean_active_run": 123456789.0, "diverged": 0, "seeds": 2}  # fmt: skip
    narrow = {**wide, "label": "passive/backprop", "det_mean": -0.0001, "det_std": 0.0}
    head, _, *rows = table([wide, narrow]).splitlines()
    for row in rows:
        assert len(row.split()) == 1 + len(COLUMNS) + 1, row
    assert rows[0].split()[1:4] == ["1.2e+05", "1.24e+04", "2/2"]
    assert rows[1].split()[1] == "-0.000"  # values that fit keep .3f, as before


def test_a_body_without_wheel_speeds_has_no_forward_or_turning_columns():
    """A Gymnasium body's rows have nan |fwd| and |turn| (no wheels): the table leaves those columns out
    rather than printing a column of nan; a robot's rows keep them."""
    body = {"label": "far/backmodel", "det_mean": 0.5, "det_std": 0.1, "det_good": 1, "abs_det_mean": 0.5,
            "abs_forward_mean": float("nan"), "abs_turn_mean": float("nan"), "active_fraction": 0.2,
            "mean_active_run": 3.0, "diverged": 0, "seeds": 2}  # fmt: skip
    head, _, row = table([body]).splitlines()
    assert "|fwd|" not in head and "|turn|" not in head and "nan" not in row
    assert len(row.split()) == 1 + len(COLUMNS) - 2 + 1
    robot = {**body, "abs_forward_mean": 0.3, "abs_turn_mean": 0.1}
    head, _, row = table([robot]).splitlines()
    assert "|fwd|" in head and "|turn|" in head and len(row.split()) == 1 + len(COLUMNS) + 1
