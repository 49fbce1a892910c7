"""The Rerun layer: a saved .rrd read back with the SDK's reader holds the run's values."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest

from agents.controllers import turni
from agents.loop import build_loop
from agents.rerun_log import TRACE_SERIES, RerunLog, read_recording, read_scalars


@pytest.fixture(scope="module")
def run():
    loop = build_loop("TurniLinear-v0", turni(), ["farlimit"], ["backmodel"], [0])
    return loop.run(3000)


def test_saved_recording_holds_det_and_speeds(tmp_path, run):
    path = tmp_path / "run.rrd"
    log = RerunLog("save", path)
    log.log_trace(run, start=0)
    log.close()
    data = read_scalars(path)
    for entity, field in (("model/det", "det"), ("robot/forward", "forward"), ("robot/turn", "turn"),
                          ("model/shift", "shift_norm"), ("strategy/threshold", "threshold"),
                          ("model/error", "error")):  # fmt: skip
        steps, values = data[entity]
        np.testing.assert_array_equal(steps, np.arange(3000))
        np.testing.assert_array_equal(values.astype(np.float32), getattr(run, field)[:, 0], err_msg=entity)
    np.testing.assert_array_equal(data["strategy/active"][1], run.active[:, 0].astype(float))
    steps, y = data["action/y"]  # the commands: one series per motor
    np.testing.assert_array_equal(y.astype(np.float32), run.y[:, 0])
    _, wheels = data["robot/wheels"]  # x1 = forward - turn, x2 = forward + turn
    f, t = run.forward[:, 0], run.turn[:, 0]
    np.testing.assert_allclose(wheels, np.stack([f - t, f + t], axis=1), atol=1e-6)
    assert read_recording(path)["model/det"]["timelines"] == {"step"}  # no time line without a robot


def test_chunked_logging_equals_one_bulk_call(tmp_path, run):
    path = tmp_path / "chunks.rrd"
    log = RerunLog("save", path)
    for start in range(0, 3000, 700):
        log.log_trace(run, steps=slice(start, min(start + 700, 3000)))
    log.close()
    steps, values = read_scalars(path)["model/det"]
    np.testing.assert_array_equal(steps, np.arange(3000))
    np.testing.assert_array_equal(values.astype(np.float32), run.det[:, 0])


@pytest.mark.parametrize("background", [False, True])
@pytest.mark.parametrize("chunk", [1000, 1700])
def test_streamed_recording_holds_every_value_of_every_series(tmp_path, run, chunk, background):
    """Logged chunk by chunk while the loop runs (as turni run --rerun-save does), the columns built in
    the caller or in the worker thread while the loop writes the next rows: every step of every series
    reads back equal to the trace's value (float32 -> float64 is exact), and the streamed trace is the
    one-call run's (same seed)."""
    loop = build_loop("TurniLinear-v0", turni(), ["farlimit"], ["backmodel"], [0])
    steps = 3000
    trace = loop.empty_trace(steps)
    log = RerunLog("save", tmp_path / "streamed.rrd", background=background)
    for done in range(0, steps, chunk):
        n = min(chunk, steps - done)
        loop.run(n, trace=trace, offset=done)
        log.log_trace(trace, steps=slice(done, done + n))
    log.close()
    data = read_scalars(tmp_path / "streamed.rrd")
    assert set(TRACE_SERIES.values()) <= set(data)
    for field, entity in TRACE_SERIES.items():
        steps_read, values = data[entity]
        np.testing.assert_array_equal(steps_read, np.arange(steps), err_msg=entity)
        expected = getattr(trace, field)[:, 0].astype(np.float64)
        np.testing.assert_array_equal(values, expected, err_msg=entity)
        np.testing.assert_array_equal(expected, getattr(run, field)[:, 0].astype(np.float64), err_msg=entity)


def test_a_background_chunk_that_fails_raises_at_close(tmp_path, run):
    log = RerunLog("save", tmp_path / "bad.rrd", background=True)
    log.log_trace(run, replica=5, steps=slice(0, 10))  # the trace holds one replica
    with pytest.raises(IndexError):
        log.close()
    assert (tmp_path / "bad.rrd").exists()  # the recording is ended all the same


def test_spawn_without_display_falls_back_to_saving(tmp_path, monkeypatch, capsys, run):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    start = time.perf_counter()
    log = RerunLog("spawn", tmp_path / "fallback.rrd")
    log.log_step(7, {"model/det": 0.5, "robot/forward": 0.25})
    log.log_step(8, {"model/det": 0.75, "robot/turn": 0.5, "action/y": [0.1, -0.1]})
    log.close()
    assert time.perf_counter() - start < 5  # no 17 s hang of a viewer that cannot start
    assert "no display" in capsys.readouterr().err
    data = read_scalars(tmp_path / "fallback.rrd")
    assert data["model/det"][0].tolist() == [7, 8] and data["model/det"][1].tolist() == [0.5, 0.75]
    assert data["robot/forward"][1][0] == 0.25 and np.isnan(data["robot/forward"][1][1])  # a gap at step 8
    assert np.isnan(data["robot/turn"][1][0]) and data["robot/turn"][1][1] == 0.5
    assert data["action/y"][1].shape == (2, 2) and data["action/y"][1][1].tolist() == [0.1, -0.1]


def test_one_entity_per_quantity_and_each_view_shows_its_own(tmp_path, run):
    """Every quantity is its own entity (no series told apart by position); every time-series view of
    the default blueprint shows entities of the schema."""
    from agents.rerun_log import SCHEMA, blueprint

    log = RerunLog("save", tmp_path / "one.rrd")
    log.log_trace(run, steps=slice(0, 100))
    log.close()
    data = read_recording(tmp_path / "one.rrd")
    scalar_entities = {e for e, d in data.items() if "values" in d}
    assert scalar_entities == {*TRACE_SERIES.values(), "action/y", "robot/wheels"}
    assert data["action/y"]["values"].shape == (100, 2)
    for view in blueprint(rl=True).root_container.contents:
        paths = [str(p).lstrip("/") for p in view.contents]
        assert paths and set(paths) <= set(SCHEMA), view.name


@pytest.mark.parametrize("background", [False, True])
def test_packed_layout_reads_back_as_the_per_entity_one(tmp_path, run, background):
    """The packed layout (turni run --rerun-packed), streamed in chunks: one scalar entity /packed in the
    file, named series in its legend, and read_scalars gives every series at every step equal to the
    per-entity recording of the same trace."""
    from rerun.chunk import RrdReader

    from agents.rerun_log import PACKED

    for packed in (False, True):
        log = RerunLog("save", tmp_path / f"{packed}.rrd", packed=packed, background=background)
        for start in range(0, 3000, 700):
            log.log_trace(run, steps=slice(start, min(start + 700, 3000)))
        log.close()
    entities = {str(c.entity_path) for c in RrdReader(str(tmp_path / "True.rrd")).stream().to_chunks()}
    assert entities == {"/__properties", f"/{PACKED}"}
    per_entity, packed = read_scalars(tmp_path / "False.rrd"), read_scalars(tmp_path / "True.rrd")
    assert set(packed) == set(per_entity) == {*TRACE_SERIES.values(), "action/y", "robot/wheels"}
    for path, (steps, values) in per_entity.items():
        np.testing.assert_array_equal(packed[path][0], steps, err_msg=path)
        np.testing.assert_array_equal(packed[path][1], values, err_msg=path)
    names = read_recording(tmp_path / "True.rrd")[PACKED]["names"]
    assert names[:2] == ["model/det", "model/shift"]
    assert "action/y[y1]" in names and "robot/wheels[right]" in names


def test_packed_layout_is_fixed_by_its_first_chunk(tmp_path):
    """A series missing from a later chunk reads back NaN there; one with values that the first chunk did
    not have is refused, naming it (its names are static)."""
    log = RerunLog("save", tmp_path / "p.rrd", packed=True)
    log.log_columns(0, {"model/det": np.array([np.nan, np.nan])})  # no value yet: fixes nothing
    log.log_columns(0, {"model/det": np.array([1.0, 2.0]), "action/y": np.ones((2, 2))})
    log.log_columns(2, {"action/y": np.zeros((1, 2)), "reward": np.array([np.nan])})  # all-NaN: left out
    with pytest.raises(ValueError, match="series 'reward' has values but was not in the first chunk"):
        log.log_columns(3, {"model/det": np.array([3.0]), "reward": np.array([1.0])})
    with pytest.raises(ValueError, match="series 'action/y' has 3 components, expected 2"):
        log.log_columns(3, {"action/y": np.ones((1, 3))})
    log.close()
    data = read_scalars(tmp_path / "p.rrd")
    assert set(data) == {"model/det", "action/y"}
    np.testing.assert_array_equal(data["model/det"][1], [1.0, 2.0, np.nan])
    np.testing.assert_array_equal(data["action/y"][1], [[1.0, 1.0], [1.0, 1.0], [0.0, 0.0]])


def test_turni_v0_logs_the_robot(tmp_path):
    from rerun.chunk import RrdReader

    loop = build_loop("Turni-v0", turni(), ["middle"], ["backmodel"], [0])
    trace = loop.run(50)
    log = RerunLog("save", tmp_path / "world.rrd", world=True, arena_size=loop.world.arena_size, dt=0.1)
    log.log_trace(trace)
    log.close()
    data = read_recording(tmp_path / "world.rrd")
    assert data["robot/contact"]["values"].tolist() == trace.contact[:, 0].astype(float).tolist()
    np.testing.assert_allclose(data["model/det"]["time"], 0.1 * np.arange(50))  # seconds beside step
    assert data["world/robot"]["timelines"] == {"step", "time"}
    columns = {}
    for chunk in RrdReader(str(tmp_path / "world.rrd")).stream().to_chunks():
        columns.setdefault(str(chunk.entity_path), set()).update(chunk.to_record_batch().schema.names)
    assert "Arrows2D:origins" in columns["/world/robot"] and "Arrows2D:vectors" in columns["/world/robot"]
    assert "Points2D:positions" in columns["/world/trajectory"]
    assert "LineStrips2D:strips" in columns["/world/arena"]


def test_turni_ir_rays_are_logged_at_every_step_as_the_sensor_model_draws_them(tmp_path):
    """TurniIR-v0's eight rays go to Rerun as one column: every step holds the eight (start, end)
    segments of IRArray.rays at the traced pose (the vectorised IRArray.rays_at equals it), coloured by
    the reading."""
    from rerun.chunk import RrdReader

    from turni_env.ir import IRArray
    from turni_env.turni import BODY_RADIUS

    loop = build_loop("TurniIR-v0", turni(), ["farlimit"], ["backmodel"], [0])
    loop.record_sensors = True
    trace = loop.run(40)
    pose = trace.pose[:, 0].astype(np.float64)
    ir = IRArray(BODY_RADIUS, 0.05, 0.01)
    reference = np.array([ir.rays(x, y, np.cos(th), np.sin(th)) for x, y, th in pose])
    np.testing.assert_array_equal(ir.rays_at(pose), reference)
    log = RerunLog("save", tmp_path / "ir.rrd", world=True, arena_size=loop.world.arena_size, sensors=True)
    log.log_trace(trace)
    log.close()
    rows = {}
    for chunk in RrdReader(str(tmp_path / "ir.rrd")).stream().to_chunks():
        if str(chunk.entity_path) == "/world/ir":
            batch = chunk.to_record_batch()
            columns = [
                batch.column(name).to_pylist()
                for name in ("step", "LineStrips2D:strips", "LineStrips2D:colors")
            ]
            for t, strips, colours in zip(*columns, strict=True):
                rows[t] = (np.array(strips), colours)
    assert sorted(rows) == list(range(40))
    for t, (strips, colours) in rows.items():
        np.testing.assert_array_equal(strips, reference[t].astype(np.float32), err_msg=f"step {t}")
        reading = trace.sensors[t, 0, 2:].astype(np.float64)
        red = (80 + 175 * np.clip(reading, 0.0, 1.0)).astype(np.uint8)
        assert colours == [(int(r) << 24) | (60 << 16) | (60 << 8) | 255 for r in red], f"step {t}"


def test_invalid_mode():
    with pytest.raises(ValueError, match="rerun mode must be one of spawn, save, connect, got 'live'"):
        RerunLog("live")


def _same_recording(a, b):
    """Two recordings read back hold the same entities, components, timelines, steps, times and values."""
    first, second = read_recording(a), read_recording(b)
    assert set(first) == set(second)
    for entity, info in first.items():
        other = second[entity]
        for key in ("components", "timelines", "static"):
            assert info[key] == other[key], (entity, key)
        for key in ("step", "time", "values"):
            if info.get(key) is None:
                assert other.get(key) is None, (entity, key)
            else:
                np.testing.assert_array_equal(info[key], other[key], err_msg=f"{entity} {key}")
    return first


@pytest.mark.parametrize("packed", [False, True])
def test_writer_process_makes_the_recording_the_inline_writer_makes(tmp_path, packed):
    """Turni-v0 streamed chunk by chunk (pose, contact, the time line), once inline and once through the
    writer process: entity for entity the same recording, and its series are the trace's."""
    loop = build_loop("Turni-v0", turni(), ["farlimit"], ["backmodel"], [0])
    trace = loop.empty_trace(900)
    for done in range(0, 900, 400):
        loop.run(min(400, 900 - done), trace=trace, offset=done)
    for name, process in (("inline.rrd", False), ("process.rrd", True)):
        log = RerunLog("save", tmp_path / name, world=True, arena_size=loop.world.arena_size, dt=0.1,
                       packed=packed, process=process)  # fmt: skip
        for done in range(0, 900, 400):
            log.log_trace(trace, steps=slice(done, min(done + 400, 900)))
        log.log_step(900, {"model/det": 0.5, "robot/forward": 0.25})
        log.close()
        if process:
            assert not log._writer.process.is_alive() and log._writer.process.exitcode == 0
    data = _same_recording(tmp_path / "inline.rrd", tmp_path / "process.rrd")
    np.testing.assert_array_equal(data["model/det"]["values"][:900], trace.det[:, 0].astype(np.float64))
    assert data["model/det"]["step"].tolist() == list(range(901))


def test_writer_process_error_is_raised_by_the_next_call_and_the_process_ends(tmp_path):
    log = RerunLog("save", tmp_path / "bad.rrd", process=True)
    log.log_columns(0, {"model/det": np.arange(5.0)})
    log.log_columns(5, {"model/det": np.zeros(5), "robot/turn": np.zeros(4)})  # fails in the writer
    message = r"rerun writer process failed: ValueError: series 'robot/turn' has 4 rows, expected 5"
    with pytest.raises(RuntimeError, match=message):
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            log.log_columns(10, {"model/det": np.ones(1)})  # dropped: after the error
            time.sleep(0.02)
    log.close()  # raised once; close ends the file
    assert not log._writer.process.is_alive() and log._writer.process.exitcode == 0
    assert read_scalars(tmp_path / "bad.rrd")["model/det"][0].tolist() == [0, 1, 2, 3, 4]


def test_writer_process_error_is_raised_by_close(tmp_path):
    log = RerunLog("save", tmp_path / "bad.rrd", process=True)
    log.log_columns(0, {"model/det": np.zeros(5), "robot/turn": np.zeros(4)})
    with pytest.raises(RuntimeError, match="series 'robot/turn' has 4 rows, expected 5"):
        log.close()
    assert not log._writer.process.is_alive()


def test_writer_process_ends_after_an_exception_in_the_caller(tmp_path, run):
    import gc

    with pytest.raises(KeyError):
        log = RerunLog("save", tmp_path / "a.rrd", process=True)
        try:
            log.log_trace(run, steps=slice(0, 100))
            raise KeyError("the caller fails")
        finally:
            log.close()
    assert not log._writer.process.is_alive()
    np.testing.assert_array_equal(read_scalars(tmp_path / "a.rrd")["model/det"][0], np.arange(100))
    unclosed = RerunLog("save", tmp_path / "b.rrd", process=True)  # never closed: its finalizer ends it
    unclosed.log_trace(run, steps=slice(0, 100))
    process = unclosed._writer.process
    del unclosed
    gc.collect()
    assert not process.is_alive() and process.exitcode == 0
    np.testing.assert_array_equal(read_scalars(tmp_path / "b.rrd")["model/det"][0], np.arange(100))


def test_ctrl_c_keeps_what_the_writer_process_was_given(tmp_path):
    """Ctrl-C goes to the whole process group: the writer ignores it, the caller's close ends the file."""
    import os
    import signal
    import subprocess
    import sys

    script = (
        "import sys, time, numpy as np\n"
        "from agents.rerun_log import RerunLog\n"
        "log = RerunLog('save', sys.argv[1], process=True)\n"
        "try:\n"
        "    log.log_columns(0, {'model/det': np.arange(100.0)})\n"
        "    log._writer.wait_ready()\n"
        "    print(log._writer.process.pid, flush=True)\n"
        "    time.sleep(60)\n"
        "finally:\n"
        "    log.close()\n"
    )
    path = tmp_path / "interrupted.rrd"
    proc = subprocess.Popen([sys.executable, "-c", script, str(path)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True,
                            # a pytest started in the background ignores SIGINT, and children inherit that
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))  # fmt: skip
    child = int(proc.stdout.readline())
    time.sleep(0.3)
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert "KeyboardInterrupt" in err and "rerun writer" not in err
    assert not Path(f"/proc/{child}").exists()
    np.testing.assert_array_equal(read_scalars(path)["model/det"][1], np.arange(100.0))


def test_writer_process_is_for_saved_recordings(tmp_path):
    with pytest.raises(ValueError, match="expected mode 'save' without background, got mode 'connect'"):
        RerunLog("connect", "rerun+http://127.0.0.1:9876/proxy", process=True)


def test_turni_run_writer_process_records_what_the_thread_records(tmp_path, capsys):
    """turni run --rerun-save with a learnt controller (C, W tensors and gains beside the series), 2,500
    steps, in this process: --rerun-writer process and thread write the same recording; --rerun-writer
    without --rerun-save is refused before any work."""
    from turni_lab.cli.cli import main

    command = ["run", "--env", "TurniLinear-v0", "--controller", "homeokinesis", "--steps", "2500",
               "--seed", "2", "--no-progress"]  # fmt: skip
    for writer in ("thread", "process"):
        rrd = str(tmp_path / f"{writer}.rrd")
        assert main([*command, "--rerun-save", rrd, "--rerun-writer", writer]) == 0
    data = _same_recording(tmp_path / "thread.rrd", tmp_path / "process.rrd")
    assert {"controller/C", "model/W", "controller/loop_gain", "model/det"} <= set(data)
    capsys.readouterr()
    assert main([*command, "--rerun-writer", "process"]) == 2
    assert "--rerun-writer: who writes a saved recording" in capsys.readouterr().err


def test_a_script_without_main_guard_that_never_closes_keeps_its_recording(tmp_path):
    """A plain script (no ``if __name__ == "__main__"``) is not run again by the spawned writer, and a log
    it never closes is ended at the interpreter's exit, its child gone."""
    import subprocess
    import sys

    script = tmp_path / "plain.py"
    script.write_text(
        "import sys\nimport numpy as np\nfrom agents.rerun_log import RerunLog\n"
        "log = RerunLog('save', sys.argv[1], process=True)\n"
        "log.log_columns(0, {'model/det': np.arange(50.0)})\n"
        "print(log._writer.process.pid, flush=True)\n"
    )
    path = tmp_path / "plain.rrd"
    res = subprocess.run([sys.executable, script, path], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0 and res.stderr == "", res.stderr
    assert len(res.stdout.split()) == 1  # the script ran once
    assert not Path(f"/proc/{int(res.stdout)}").exists()
    np.testing.assert_array_equal(read_scalars(path)["model/det"][1], np.arange(50.0))
