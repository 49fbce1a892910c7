"""The sweep runner: rows appended per task, resume after a crash, backends agree, bad input named."""

from __future__ import annotations

import json
import re

import pytest

from turni_lab.experiments.runner import RESULTS, example_task, read_results, run_tasks, task_key
from turni_lab.experiments.summary import write_summary

TASKS = [{"x": float(i), "seeds": 3} for i in range(5)]


def _strip(rows):
    return sorted(json.dumps(r, sort_keys=True) for r in rows)


def test_inline_rows_carry_task_params_and_key(tmp_path):
    rows = run_tasks(example_task, TASKS, tmp_path, backend="inline", progress=False)
    assert len(rows) == 15
    for row in rows:
        assert row["task_key"] == task_key({"x": row["x"], "seeds": 3})
        assert row["task_rows"] == 3
    lines = (tmp_path / RESULTS).read_text().splitlines()
    assert len(lines) == 15
    assert [json.loads(line) for line in lines] == rows


def test_task_key_ignores_dict_order():
    assert task_key({"a": 1, "b": [1, 2]}) == task_key({"b": [1, 2], "a": 1})
    assert task_key({"a": 1}) != task_key({"a": 2})


def test_resume_after_crash_mid_line(tmp_path):
    full = run_tasks(example_task, TASKS, tmp_path / "ref", backend="inline", progress=False)
    out = tmp_path / "run"
    run_tasks(example_task, TASKS[:3], out, backend="inline", progress=False)
    path = out / RESULTS
    data = path.read_bytes()
    # a crash while writing task 3: its first row complete, the second cut mid-line
    fourth = run_tasks(example_task, TASKS[3:4], tmp_path / "tmp4", backend="inline", progress=False)
    lines = [json.dumps(r) + "\n" for r in fourth]
    path.write_bytes(data + lines[0].encode() + lines[1][:17].encode())
    assert set(read_results(out, repair=False)) == {task_key(t) for t in TASKS[:3]}
    calls = []
    rows = run_tasks(_counting_task(calls), TASKS, out, backend="inline", progress=False)
    assert sorted(c["x"] for c in calls) == [3.0, 4.0]  # nothing redone, the cut task redone
    assert _strip(rows) == _strip(full)  # nothing lost
    text = path.read_text()
    assert text.endswith("\n")
    assert _strip(json.loads(line) for line in text.splitlines()) == _strip(full)


class _counting_task:  # noqa: N801 - used like a function
    def __init__(self, calls):
        self.calls = calls

    def __call__(self, task):
        self.calls.append(task)
        return example_task(task)


def test_rerun_redoes_nothing(tmp_path):
    run_tasks(example_task, TASKS, tmp_path, backend="inline", progress=False)
    calls = []
    rows = run_tasks(_counting_task(calls), TASKS, tmp_path, backend="inline", progress=False)
    assert calls == []
    assert len(rows) == 15
    assert len((tmp_path / RESULTS).read_text().splitlines()) == 15


def test_process_pool_matches_inline(tmp_path):
    inline = run_tasks(example_task, TASKS, tmp_path / "a", backend="inline", progress=False)
    pool = run_tasks(example_task, TASKS, tmp_path / "b", backend="process", workers=2, progress=False)
    assert pool == inline  # same order too: rows follow the task list


def test_failure_keeps_finished_tasks(tmp_path):
    tasks = [*TASKS[:2], {"x": 9.0, "seeds": 1, "fail": True}]
    with pytest.raises(RuntimeError, match="1 of 3 tasks failed"):
        run_tasks(example_task, tasks, tmp_path, backend="inline", progress=False)
    assert len(read_results(tmp_path)) == 2


def test_bad_backend_and_workers(tmp_path):
    with pytest.raises(ValueError, match=re.escape("did you mean 'process'?")):
        run_tasks(example_task, TASKS, tmp_path, backend="proces")
    with pytest.raises(ValueError, match=re.escape("workers must be >= 1, got 0")):
        run_tasks(example_task, TASKS, tmp_path, workers=0)


def test_summary_counts_unsolved_at_cap(tmp_path):
    tasks = [{"cap": 100, "seeds": 4}]
    key = task_key(tasks[0])
    runs = [(10, True, 1.0), (20, True, 2.0), (50, False, 3.0), (30, True, 4.0)]
    rows = [
        {"task_key": key, "seed": s, "presentations": p, "solved": ok, "error": e}
        for s, (p, ok, e) in enumerate(runs)
    ]
    doc = json.loads(write_summary(tmp_path, tasks, rows).read_text())
    (config,) = doc["configs"]
    assert config["seeds"] == 4 and config["cap"] == 100
    assert config["success_rate"] == 0.75
    assert config["median_presentations"] == 25.0  # 10, 20, 30, 100
    assert config["mean_presentations"] == 40.0
    assert config["mean_presentations_solved_only"] == 20.0
    assert config["means"] == {"error": 2.5}
    assert "cap" in doc["counting"]


def test_summary_is_strict_json_null_without_a_value(tmp_path):
    tasks = [{"cap": 50, "seeds": 2}]
    key = task_key(tasks[0])
    rows = [{"task_key": key, "seed": s, "presentations": 50, "solved": False} for s in range(2)]
    text = write_summary(tmp_path, tasks, rows).read_text()

    def refuse(name):
        raise ValueError(f"not strict JSON: {name}")

    (config,) = json.loads(text, parse_constant=refuse)["configs"]
    assert config["success_rate"] == 0.0 and config["median_presentations"] == 50.0
    assert config["mean_presentations_solved_only"] is None


def test_sweep_rows_same_inline_pool_and_eta_batched(tmp_path):
    from turni_lab.experiments.sweeps import CODE, grid, run_config

    tasks = grid(
        "parity", {"n": [2], "learner": ["backmodel"], "eta": [0.2, 0.4], "seeds": [3], "cap": [800]}
    )
    inline = run_tasks(run_config, tasks, tmp_path / "a", backend="inline", progress=False)
    pool = run_tasks(run_config, tasks, tmp_path / "b", backend="process", workers=2, progress=False)
    # spawned workers import the sources as they are on disk when they start: an edit of worldmodels
    # between the two runs (another engineer in the same checkout) gives other numbers, and says so here
    codes = {r["code"] for r in inline} | {r["code"] for r in pool}
    assert codes == {CODE}, f"worldmodels sources changed during the test: rows by code {codes}, now {CODE}"
    assert json.dumps(pool) == json.dumps(inline)  # (NaN errors of sets that parity does not have)
    batched = run_config(
        grid("parity", {"n": [2], "learner": ["backmodel"], "eta": [[0.2, 0.4]], "seeds": [3], "cap": [800]})[
            0
        ]
    )
    measures = ("seed", "eta", "presentations", "solved", "train_error", "mean_shift")
    assert [tuple(r[k] for k in measures) for r in batched] == [tuple(r[k] for k in measures) for r in inline]


def test_ctrl_c_keeps_finished_tasks_and_says_where(tmp_path, capsys):
    tasks = [*TASKS[:2], {"x": 7.0, "seeds": 1, "interrupt": True}, TASKS[2]]
    with pytest.raises(KeyboardInterrupt):
        run_tasks(example_task, tasks, tmp_path, backend="inline", progress=False)
    err = capsys.readouterr().err
    assert "2 of 4 tasks are finished" in err and str(tmp_path / RESULTS) in err and "resume" in err
    assert set(read_results(tmp_path)) == {task_key(t) for t in TASKS[:2]}


def test_code_warning_names_rows_of_other_code():
    from turni_lab.experiments.sweeps import CODE, code_warning

    assert code_warning([{"code": CODE}, {"code": CODE}]) is None
    text = code_warning([{"code": CODE}, {"code": "0123456789ab"}, {}])
    assert "1 rows by 0123456789ab" in text and "1 rows by an unrecorded version" in text and CODE in text


def _nan_task(task):
    return [{"seed": 0, "value": float("nan"), "W": [float("inf"), 1.0]}]


def test_results_file_is_strict_json_and_reads_back_nan(tmp_path):
    """Bare NaN in results.jsonl is refused by other languages' parsers: rows carry null instead."""
    import json
    import math

    rows = run_tasks(_nan_task, [{"x": 1}], tmp_path, backend="inline", progress=False)
    assert math.isnan(rows[0]["value"])

    def refuse(token):
        raise ValueError(token)

    for line in (tmp_path / RESULTS).read_text().splitlines():
        parsed = json.loads(line, parse_constant=refuse)
        assert parsed["value"] is None and parsed["W"] == [None, 1.0]
    (back,) = read_results(tmp_path).values()
    assert math.isnan(back[0]["value"]) and back[0]["W"] == [float("inf"), 1.0]
