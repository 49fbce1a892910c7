"""The Rerun layer: a saved .rrd read back with the SDK's reader holds the run's values."""

from __future__ import annotations

import time

import numpy as np
import pytest

from agents.controllers import turni
from agents.loop import build_loop
from agents.rerun_log import SERIES, RerunLog, read_scalars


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
    for entity, field in (("model/det", "det"), ("speed/forward", "forward"), ("speed/turn", "turn"),
                          ("shift/norm", "shift_norm"), ("shift/threshold", "threshold"),
                          ("model/error", "error")):  # fmt: skip
        steps, values = data[entity]
        np.testing.assert_array_equal(steps, np.arange(3000))
        np.testing.assert_array_equal(values.astype(np.float32), getattr(run, field)[:, 0], err_msg=entity)
    np.testing.assert_array_equal(data["strategy/active"][1], run.active[:, 0].astype(float))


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
    assert set(SERIES) <= set(data)
    for entity, (field, _) in SERIES.items():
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
    log.log_step(7, {"det": 0.5, "forward": 0.25})
    log.close()
    assert time.perf_counter() - start < 5  # no 17 s hang of a viewer that cannot start
    assert "no display" in capsys.readouterr().err
    data = read_scalars(tmp_path / "fallback.rrd")
    assert data["model/det"][0].tolist() == [7] and data["speed/forward"][1].tolist() == [0.25]
    assert np.isnan(data["speed/turn"][1]).all()  # a series log_step was not given: a gap at step 7


def test_the_seven_series_are_one_entity_and_each_view_shows_its_own(tmp_path, run):
    """The trace's series share one entity (one Scalars batch per step, in SERIES order); every view
    of the default blueprint makes visible exactly the series it names."""
    from rerun.chunk import RrdReader

    from agents.rerun_log import TRACE_ENTITY, blueprint

    log = RerunLog("save", tmp_path / "one.rrd")
    log.log_trace(run, steps=slice(0, 100))
    log.close()
    scalar_entities = {str(c.entity_path) for c in RrdReader(str(tmp_path / "one.rrd")).stream().to_chunks()
                       if "Scalars:scalars" in c.to_record_batch().schema.names}  # fmt: skip
    assert scalar_entities == {f"/{TRACE_ENTITY}"}
    views = blueprint().root_container.contents
    shown = {}
    for view in views:
        (override,) = view.visualizer_overrides.values()
        mask = override.visible_series.as_arrow_array().to_pylist()
        shown[view.name] = [name for name, on in zip(SERIES, mask, strict=True) if on]
    assert shown == {
        "model: det W": ["model/det"],
        "forward and turning speed": ["speed/forward", "speed/turn"],
        "shift norm and threshold": ["shift/norm", "shift/threshold"],
        "active learning": ["strategy/active"],
        "prediction error E": ["model/error"],
    }


def test_turni_v0_logs_the_robot(tmp_path):
    from rerun.chunk import RrdReader

    loop = build_loop("Turni-v0", turni(), ["middle"], ["backmodel"], [0])
    trace = loop.run(50)
    log = RerunLog("save", tmp_path / "world.rrd", world=True, arena_size=loop.world.arena_size)
    log.log_trace(trace)
    log.close()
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
