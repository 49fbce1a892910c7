"""agents.storage: atomic writes, strict JSON that round-trips non-finite values, the resume key."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from agents.storage import atomic_write, decode_row, dumps_strict, encode_row, savez, task_key, write_json


def _strict(text: str):  # a parser that refuses NaN/Infinity, as other languages' parsers do
    def refuse(token: str):
        raise ValueError(f"non-standard JSON token {token}")

    return json.loads(text, parse_constant=refuse)


def test_atomic_write_leaves_the_old_file_on_an_error(tmp_path):
    path = tmp_path / "a.txt"
    path.write_text("old")
    with pytest.raises(RuntimeError, match="cut"), atomic_write(path, "w") as fh:
        fh.write("new, half written")
        raise RuntimeError("cut")
    assert path.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["a.txt"]  # no temporary file left


def test_savez_is_complete_and_loads_without_pickle(tmp_path):
    a = np.arange(12, dtype=np.float32).reshape(3, 4)
    for compress in (True, False):
        path = savez(tmp_path / f"x{compress}.npz", compress=compress, a=a, key=np.array("k"))
        with np.load(path, allow_pickle=False) as data:
            np.testing.assert_array_equal(data["a"], a)
            assert str(data["key"]) == "k"


def test_strict_json_writes_null_for_nan_and_inf(tmp_path):
    doc = {"det_mean": float("nan"), "x": [1.0, float("inf")], "n": np.float32(0.5), "i": np.int64(3)}
    parsed = _strict(dumps_strict(doc))
    assert parsed == {"det_mean": None, "x": [1.0, None], "n": 0.5, "i": 3}
    assert _strict(write_json(tmp_path / "s.json", {"v": np.float64("nan")}).read_text()) == {"v": None}


def test_rows_round_trip_non_finite_values_exactly():
    row = {"det_mean": float("nan"), "W": [[1.0, float("-inf")], [float("inf"), 2.0]], "seed": 3, "s": "a"}
    line = json.dumps(encode_row(row), allow_nan=False)
    back = decode_row(_strict(line))
    assert math.isnan(back["det_mean"]) and back["W"] == [[1.0, float("-inf")], [float("inf"), 2.0]]
    assert back["seed"] == 3 and back["s"] == "a" and "_nonfinite" not in back


def test_task_key_is_what_is_computed_not_where_it_is_written():
    task = {"steps": 1000, "seeds": 2, "traces": "relcmp/traces"}
    assert task_key(task) == task_key({**task, "traces": "/abs/elsewhere/traces"})
    assert task_key(task) != task_key({**task, "steps": 2000})
    assert task_key({"a": 1, "b": 2}) == task_key({"b": 2, "a": 1})
