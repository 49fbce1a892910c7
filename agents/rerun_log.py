"""All Rerun calls of the project, behind one small layer (rerun-sdk 0.41).

Entity paths (one replica per recording). The loop's seven series are one entity, ``trace``: one
``Scalars`` batch of seven values per step (Rerun's idiom for several series; they share the row ids
and the time column, which costs half the CPU and makes the file 2.6x smaller than seven entities),
named in the legend as listed; each plot shows its series through a ``SeriesLines(visible_series=...)``
blueprint override (the others stay in its legend, hidden). :func:`read_scalars` returns them by name::

    trace              the series, in this order:
      model/det          det W, or det of the model's Jacobian (MLP)
      speed/forward      (x1 + x2) / 2
      speed/turn         (x2 - x1) / 2 (positive: turning left, counter-clockwise, as the env's turning_speed)
      shift/norm         |v|
      shift/threshold    the strategy's current threshold (far, farlimit, faradapt)
      strategy/active    1 while the virtual value drives the robot, else 0
      model/error        the model's prediction error E
    world/arena        the walls (Turni-v0, static)
    world/robot        the robot's position and heading (Turni-v0); world/trajectory its path
    world/ir           TurniIR-v0's eight IR rays, full range, red by reading (if sensors are traced)
    sensors/measured/<name>, sensors/predicted/<name>
                       each sensor value x_{t+1} and the model's prediction of it (if traced)

Styles (colours, names) are logged once with ``static=True``; the time line is ``step``
(``rr.set_time("step", sequence=t)`` for single steps). Runs that are not watched live are logged in
bulk with ``send_columns``, one call per entity per chunk of steps, streamed chunk by chunk as the loop
computes them (``turni run`` logs each 20,000-step chunk before computing the next). What that costs
(``turni bench --only loop``, ``loop/rerun/...``; 200,000 steps): the calling thread pays ~0.1-0.3 µs
per step (the column, Rerun's row ids: ~20-60 ms, ~0.1-0.25 of the compiled one-replica loop); the SDK's
file-writer thread about as much again (LZ4 compression, which rerun-sdk 0.41 does not let a Python
caller switch off, and writing) in the background, where it overlaps the loop's next chunk if a
second core is free, so ``close`` then waits only for the last chunk. Without a free core the user
pays both: ~0.06-0.09 s CPU per 200,000 steps, ~0.25-0.4 of the loop (seven entities: ~2x that,
and 2.6x the file). Columns are built from
one ``ScalarBatch`` with the offsets given (:func:`_scalar_column`: the column ``rr.Scalars.columns``
builds, at about half its Python cost).
An explicit :class:`rerun.RecordingStream` is used,
never the global one, so tests can save and read back a recording.

Modes: ``spawn`` (open a viewer), ``save`` (write an ``.rrd`` file, no viewer), ``connect`` (stream to
a running viewer at a gRPC URL, checked by :func:`check_url` before any work).

``spawn`` starts the viewer itself, bound to the loopback address (``rerun --bind 127.0.0.1``; ``rr.spawn``
would listen on all interfaces), from the venv's ``bin/`` even when the venv is not activated, and
waits at most :data:`SPAWN_TIMEOUT` s for it. It falls back to saving the recording to a file, with a
message saying why, when there is no display, when the display does not answer (an X server that is
set but unreachable made ``rr.spawn`` wait ~17 s and drop the data), when the viewer binary is not
found or when it does not come up in time. A viewer already listening on the port is reused.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Any

import numpy as np

from agents.types import Trace

MODES = ("spawn", "save", "connect")
TRACE_ENTITY = "trace"  # the entity holding the SERIES, one value of each per step, in this order
SERIES: dict[str, tuple[str, tuple[int, int, int]]] = {  # series name -> (trace field, colour)
    "model/det": ("det", (0, 0, 0)),
    "speed/forward": ("forward", (220, 40, 40)),
    "speed/turn": ("turn", (40, 80, 220)),
    "shift/norm": ("shift_norm", (30, 150, 60)),
    "shift/threshold": ("threshold", (0, 190, 190)),
    "strategy/active": ("active", (230, 130, 0)),
    "model/error": ("error", (150, 60, 170)),
}
FALLBACK_FILE = "turni-run.rrd"
FLUSH_TIMEOUT = 5.0  # s to wait for a viewer in connect mode
SPAWN_TIMEOUT = 5.0  # s to wait for a spawned viewer's port
VIEWER_PORT = 9876
URL_SCHEMES = ("rerun", "rerun+http", "rerun+https")


def has_display() -> bool:
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def display_problem(timeout: float = 1.0) -> str | None:
    """Why no viewer window can open here (None: a display answers). Probes the Wayland socket or the
    X server of ``DISPLAY`` (its unix socket ``/tmp/.X11-unix/X<n>``, or TCP port 6000 + n)."""
    import socket

    wayland = os.environ.get("WAYLAND_DISPLAY")
    if wayland:
        path = (
            Path(wayland)
            if wayland.startswith("/")
            else Path(os.environ.get("XDG_RUNTIME_DIR", "/")) / wayland
        )
        target: Any = str(path)
        family = socket.AF_UNIX
    else:
        display = os.environ.get("DISPLAY")
        if not display:
            return "no display (DISPLAY/WAYLAND_DISPLAY unset)"
        host, _, rest = display.rpartition(":")
        number = rest.split(".")[0]
        if not number.isdigit():
            return f"DISPLAY={display!r} is not of the form [host]:n"
        if host in ("", "unix") or host.startswith("/"):
            target, family = f"/tmp/.X11-unix/X{number}", socket.AF_UNIX
        else:
            target, family = (host, 6000 + int(number)), socket.AF_INET
    try:
        with socket.socket(family, socket.SOCK_STREAM) as sock:
            sock.settimeout(timeout)
            sock.connect(target)
    except OSError as err:
        name = f"WAYLAND_DISPLAY={wayland!r}" if wayland else f"DISPLAY={os.environ.get('DISPLAY')!r}"
        return f"the display {name} does not answer ({err.strerror or err})"
    return None


def viewer_executable() -> str | None:
    """The ``rerun`` viewer binary: beside this Python (a venv's bin/, activated or not), else on PATH."""
    import shutil

    beside = Path(sys.executable).parent / "rerun"
    if beside.is_file() and os.access(beside, os.X_OK):
        return str(beside)
    return shutil.which("rerun")


def check_url(url: str) -> str:
    """A viewer's gRPC URL, e.g. ``rerun+http://127.0.0.1:9876/proxy``; ValueError naming the flag."""
    from urllib.parse import urlsplit

    try:
        parts = urlsplit(url)
        parts.port  # noqa: B018 - raises ValueError on a bad port
    except ValueError as err:
        raise ValueError(f"--rerun-connect: {err}, got {url!r}") from None
    if parts.scheme not in URL_SCHEMES or not parts.hostname:
        raise ValueError(
            f"--rerun-connect: expected a URL like rerun+http://127.0.0.1:9876/proxy "
            f"(scheme {', '.join(URL_SCHEMES)}), got {url!r}"
        )
    return url


def check_reachable(url: str, timeout: float = 1.0) -> str:
    """ValueError unless something accepts TCP connections at the URL's host and port (a viewer), so a
    run does not stream for hours into nothing (the SDK drops the data after ~15 s at the end)."""
    import socket
    from urllib.parse import urlsplit

    parts = urlsplit(url)
    host, port = parts.hostname or "127.0.0.1", parts.port or VIEWER_PORT
    try:
        with socket.create_connection((host, port), timeout=timeout):
            return url
    except OSError as err:
        raise ValueError(
            f"--rerun-connect: no viewer answers at {host}:{port} ({err.strerror or err}); start one with "
            f"`rerun`, or record with --rerun-save FILE.rrd"
        ) from None


def _port_open(port: int, timeout: float = 0.2) -> bool:
    import socket

    try:
        with socket.create_connection(("127.0.0.1", port), timeout=timeout):
            return True
    except OSError:
        return False


def spawn_viewer(port: int = VIEWER_PORT, timeout: float = SPAWN_TIMEOUT) -> str:
    """Start a viewer on 127.0.0.1:``port`` (or reuse one listening there); returns its gRPC URL.
    RuntimeError with the reason if there is no display, no viewer binary or it does not come up."""
    import subprocess
    import time

    url = f"rerun+http://127.0.0.1:{port}/proxy"
    if _port_open(port):
        return url
    problem = display_problem()
    if problem:
        raise RuntimeError(problem)
    exe = viewer_executable()
    if exe is None:
        raise RuntimeError(
            "the rerun viewer binary is not found (pip install rerun-sdk puts it in the venv's bin/)"
        )
    process = subprocess.Popen(
        [exe, "--bind", "127.0.0.1", "--port", str(port), "--memory-limit", "75%"],
        stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
        start_new_session=True,
    )  # fmt: skip
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if _port_open(port):
            return url
        if process.poll() is not None:
            raise RuntimeError(f"the viewer exited at start (status {process.returncode})")
        time.sleep(0.1)
    import signal

    os.killpg(process.pid, signal.SIGTERM)  # the venv's `rerun` is a wrapper: end its whole session
    raise RuntimeError(f"the viewer did not open port {port} within {timeout:.0f} s")


SENSOR_NAMES = ("wheel_left", "wheel_right") + tuple(f"ir{k}" for k in range(8))


def _series_view(names: list[str], title: str) -> Any:
    """A time-series view of the ``trace`` entity showing the SERIES ``names`` only."""
    import rerun as rr
    import rerun.blueprint as rrb

    visible = [name in names for name in SERIES]
    path = f"/{TRACE_ENTITY}"
    return rrb.TimeSeriesView(origin=path, contents=[path], name=title,
                              overrides={path: rr.SeriesLines(visible_series=visible)})  # fmt: skip


def blueprint(world: bool = False, sensors: bool = False) -> Any:
    """The default layout: det, the two speeds, shift norm with threshold, the active flag; the arena
    with the robot's trajectory and heading for Turni-v0."""
    import rerun.blueprint as rrb

    plots = rrb.Vertical(
        _series_view(["model/det"], "model: det W"),
        _series_view(["speed/forward", "speed/turn"], "forward and turning speed"),
        _series_view(["shift/norm", "shift/threshold"], "shift norm and threshold"),
        _series_view(["strategy/active"], "active learning"),
        _series_view(["model/error"], "prediction error E"),
        *([rrb.TimeSeriesView(origin="/sensors", name="sensors: measured and predicted")] if sensors else []),
    )
    if not world:
        return rrb.Blueprint(plots, collapse_panels=True)
    history = rrb.VisibleTimeRange("step", start=rrb.TimeRangeBoundary.infinite(),
                                   end=rrb.TimeRangeBoundary.cursor_relative())  # fmt: skip
    arena = rrb.Spatial2DView(
        origin="/world", contents=["/world/arena", "/world/robot", "/world/ir"], name="arena"
    )
    trajectory = rrb.Spatial2DView(origin="/world", contents=["/world/arena", "/world/trajectory"],
                                   name="trajectory", time_ranges=history)  # fmt: skip
    return rrb.Blueprint(rrb.Horizontal(plots, rrb.Vertical(arena, trajectory)), collapse_panels=True)


class RerunLog:
    """One recording of one replica of a loop run.

    mode: ``spawn``, ``save`` (``target`` = .rrd path) or ``connect`` (``target`` = gRPC URL or None for
    the default). world: log the Turni-v0 arena (``arena_size`` in m) and robot.
    background: :meth:`log_trace` hands its rows to one worker thread and returns at once, so building
    the columns overlaps the caller's next chunk where that releases the GIL (the compiled fast path's
    kernel does); the caller must not write those rows again before :meth:`close` (a loop writing
    its next rows is fine). Chunks are sent in call order; a worker's error is raised by the next
    call or by ``close``.
    """

    def __init__(
        self,
        mode: str,
        target: str | Path | None = None,
        world: bool = False,
        arena_size: float = 1.0,
        app_id: str = "turni",
        recording_id: str | None = None,
        sensors: bool = False,
        geometry: Any = None,
        background: bool = False,
    ) -> None:
        import rerun as rr

        if mode not in MODES:
            raise ValueError(f"rerun mode must be one of {', '.join(MODES)}, got {mode!r}")
        self.rr = rr
        self.rec = rr.RecordingStream(app_id, recording_id=recording_id)
        self.world = world
        self.path: Path | None = None
        bp = blueprint(world, sensors)
        if mode == "spawn":
            try:
                self.rec.connect_grpc(spawn_viewer(), default_blueprint=bp)
            except RuntimeError as why:
                self.path = Path(target or FALLBACK_FILE)
                print(
                    f"rerun: no viewer ({why}); saving the recording to {self.path} instead "
                    f"(open it with: rerun {self.path})",
                    file=sys.stderr,
                )
                mode = "save"
        if mode == "save":
            self.path = Path(target or FALLBACK_FILE)
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self.rec.save(self.path, default_blueprint=bp)
        elif mode == "spawn":
            pass  # connected above
        else:
            self.rec.connect_grpc(None if target is None else str(target), default_blueprint=bp)
        self.mode = mode
        self._styles(arena_size, geometry)
        self._worker: Any = None
        self._pending: list[Any] = []
        if background:
            from concurrent.futures import ThreadPoolExecutor

            self._worker = ThreadPoolExecutor(1, thread_name_prefix="rerun-log")

    def _styles(self, arena_size: float, geometry: Any = None) -> None:
        rr = self.rr
        styles = rr.SeriesLines(colors=[c for _, c in SERIES.values()], names=list(SERIES),
                                widths=[1.5] * len(SERIES))  # fmt: skip
        self.rec.log(TRACE_ENTITY, styles, static=True)
        if self.world:
            h = arena_size / 2
            square = [[-h, -h], [h, -h], [h, h], [-h, h], [-h, -h]]
            strips = [square]
            if geometry is not None:  # turni_env.arenas.ArenaGeometry: pillars and blocks
                a = np.linspace(0.0, 2 * np.pi, 33)
                strips += [np.stack([x + r * np.cos(a), y + r * np.sin(a)], axis=1).tolist()
                           for x, y, r in geometry.circles]  # fmt: skip
                strips += [
                    [[x0, y0], [x1, y0], [x1, y1], [x0, y1], [x0, y0]] for x0, y0, x1, y1 in geometry.boxes
                ]
            self.rec.log("world/arena", rr.LineStrips2D(strips, colors=[(70, 70, 70)]), static=True)

    def log_trace(self, trace: Trace, replica: int = 0, start: int = 0, steps: slice | None = None) -> None:
        """Bulk-log ``trace`` rows (all, or ``steps``) of ``replica``; row i is step ``start + i``.

        Streaming: call it after each chunk of a run (``steps=slice(done, done + n)``); the SDK encodes and
        writes a chunk in its own thread while the caller computes the next one (with ``background``,
        the columns are built in a worker thread too).
        """
        if self._worker is None:
            self._log_rows(trace, replica, start, steps)
            return
        self._raise_done()
        self._pending.append(self._worker.submit(self._log_rows, trace, replica, start, steps))

    def _raise_done(self) -> None:
        """Re-raise the error of a finished background chunk (in call order); drop the finished ones."""
        while self._pending and self._pending[0].done():
            self._pending.pop(0).result()

    def _log_rows(self, trace: Trace, replica: int, start: int, steps: slice | None) -> None:
        rr = self.rr
        rows = steps or slice(0, trace.steps)
        n = len(range(*rows.indices(trace.steps)))
        if n == 0:
            return
        first = start + (rows.start or 0)
        times = [rr.TimeColumn("step", sequence=np.arange(first, first + n))]
        values = np.empty((n, len(SERIES)))  # step-major: row t holds the seven values of step t
        for k, (field, _) in enumerate(SERIES.values()):
            series = getattr(trace, field)  # None: a measure this body does not have (a gap)
            values[:, k] = np.nan if series is None else series[rows, replica]
        self.rec.send_columns(TRACE_ENTITY, indexes=times, columns=_scalar_column(rr, values))
        if self.world and trace.pose is not None:
            pose = np.asarray(trace.pose[rows, replica], dtype=np.float64)
            xy = pose[:, :2]
            heading = 0.05 * np.stack([np.cos(pose[:, 2]), np.sin(pose[:, 2])], axis=1)
            self.rec.send_columns("world/robot", indexes=times,
                                  columns=rr.Arrows2D.columns(origins=xy, vectors=heading))  # fmt: skip
            dots = rr.Points2D.columns(positions=xy, radii=np.full(n, 0.003))
            self.rec.send_columns("world/trajectory", indexes=times, columns=dots)
        if trace.sensors is not None:
            self._log_sensors(trace, replica, rows, times, first)

    def _log_sensors(self, trace: Trace, replica: int, rows: slice, times: list, first: int) -> None:
        """Measured and predicted sensor series; TurniIR-v0's IR rays in the arena (one column of eight
        strips per step)."""
        rr = self.rr
        assert trace.sensors is not None and trace.predicted is not None, (
            "a trace records sensors and predicted together (Trace.empty)"
        )
        measured = np.asarray(trace.sensors[rows, replica], dtype=np.float64)
        predicted = np.asarray(trace.predicted[rows, replica], dtype=np.float64)
        for k in range(measured.shape[1]):
            name = SENSOR_NAMES[k] if k < len(SENSOR_NAMES) else f"x{k}"
            for kind, values in (("measured", measured[:, k]), ("predicted", predicted[:, k])):
                self.rec.send_columns(f"sensors/{kind}/{name}", indexes=times,
                                      columns=_scalar_column(rr, values))  # fmt: skip
        if not (self.world and trace.pose is not None and measured.shape[1] == 10):
            return
        from turni_env.ir import IRArray
        from turni_env.turni import BODY_RADIUS

        ir = IRArray(BODY_RADIUS, 0.05, 0.01)
        pose = np.asarray(trace.pose[rows, replica], dtype=np.float64)
        rays = ir.rays_at(pose)  # (n, 8, 2, 2)
        n, k = rays.shape[:2]
        red = (80 + 175 * np.clip(measured[:, 2:], 0.0, 1.0)).astype(np.uint8).reshape(-1)
        colours = np.stack([red, np.full_like(red, 60), np.full_like(red, 60)], axis=1)
        strips = rr.LineStrips2D.columns(strips=rays.reshape(n * k, 2, 2), colors=colours)
        self.rec.send_columns("world/ir", indexes=times, columns=strips.partition(np.full(n, k)))

    def log_step(
        self, t: int, values: dict[str, float], pose: tuple[float, float, float] | None = None
    ) -> None:
        """Log one step with ``rr.log`` (for callers that step by hand; the loop logs in bulk).

        values: trace field name -> value (e.g. ``{"det": 0.9, "forward": 0.1}``); a series not given
        is NaN at this step (a gap in its plot).
        """
        rr = self.rr
        self.rec.set_time("step", sequence=int(t))
        row = [float(values[field]) if field in values else np.nan for field, _ in SERIES.values()]
        self.rec.log(TRACE_ENTITY, rr.Scalars(row))
        if self.world and pose is not None:
            x, y, theta = pose
            self.rec.log(
                "world/robot",
                rr.Arrows2D(origins=[[x, y]], vectors=[[0.05 * np.cos(theta), 0.05 * np.sin(theta)]]),
            )
            self.rec.log("world/trajectory", rr.Points2D([[x, y]], radii=[0.003]))

    def close(self) -> None:
        """Flush and end the recording (the .rrd file is complete afterwards). A viewer that cannot be
        reached (connect mode) gets ``FLUSH_TIMEOUT`` seconds, then the data is dropped with a message.
        With ``background``, first waits for the chunks still being built (their error is raised)."""
        if self._worker is not None:
            self._worker.shutdown(wait=True)
            self._worker = None
            pending, self._pending = self._pending, []
            try:
                for future in pending:
                    future.result()
            except BaseException:
                self.rr.disconnect(recording=self.rec)
                raise
        if self.mode in ("connect", "spawn"):
            try:
                self.rec.flush(timeout_sec=FLUSH_TIMEOUT)
            except RuntimeError as err:  # no viewer at the URL
                print(f"rerun: could not stream to the viewer ({err}); is it running? "
                      "--rerun-save FILE.rrd records without one.", file=sys.stderr)  # fmt: skip
        self.rr.disconnect(recording=self.rec)


def _scalar_column(rr: Any, values: np.ndarray) -> list[Any]:
    """A ``Scalars`` column for ``send_columns``: ``values`` (n,) one scalar per step, or (n, k) a batch
    of k per step. The column (schema, metadata, values) that ``rr.Scalars.columns(scalars=values)``
    builds, from one ``ScalarBatch`` (float64; a float32 trace converts exactly) with the offsets given,
    not derived from the input's shape (about half the Python cost)."""
    values = np.asarray(values, dtype=np.float64)
    n = len(values)
    k = 1 if values.ndim == 1 else values.shape[1]
    batch = rr.components.ScalarBatch(values.reshape(-1))
    offsets = np.arange(0, n * k + 1, k, dtype=np.int32)
    return [rr.ComponentColumn(rr.Scalars.descriptor_scalars(), batch, offsets=offsets)]


def read_scalars(path: str | Path) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Read a saved recording back with the SDK's reader: series -> (steps, values), sorted by step.

    A series is an entity path with one scalar per step, or one of the SERIES of the ``trace`` entity
    (its k-th value per step; NaN where a step did not log it)."""
    import pyarrow.compute as pc
    from rerun.chunk import RrdReader

    parts: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {}
    for chunk in RrdReader(str(path)).stream().to_chunks():
        batch = chunk.to_record_batch()
        names = batch.schema.names
        if "Scalars:scalars" not in names or "step" not in names:
            continue
        steps = np.asarray(batch.column("step").to_numpy(zero_copy_only=False), dtype=np.int64)
        column = batch.column("Scalars:scalars")
        entity = str(chunk.entity_path).lstrip("/")
        series = list(SERIES) if entity == TRACE_ENTITY else [entity]
        for k, name in enumerate(series):
            values = pc.list_element(column, k).to_numpy(zero_copy_only=False)  # null -> NaN
            parts.setdefault(name, []).append((steps, np.asarray(values, dtype=np.float64)))
    out = {}
    for entity, chunks in parts.items():
        steps = np.concatenate([c[0] for c in chunks])
        values = np.concatenate([c[1] for c in chunks])
        order = np.argsort(steps, kind="stable")
        out[entity] = (steps[order], values[order])
    return out


# -- the learnt controller (issue 11): C and W as matrix views, the gains as series --------------------------
CONTROLLER_SERIES: dict[str, tuple[str, tuple[int, int, int]]] = {  # entity path -> (record field, colour)
    "controller/loop_gain": ("loop_gain", (0, 0, 0)),
    "controller/c_gain": ("c_gain", (220, 40, 40)),
    "controller/error": ("error", (150, 60, 170)),
}


def controller_blueprint(world: bool = False) -> Any:
    """The default layout plus the learnt controller's views: C and the model's W as small tensor views
    (LpzRobots' matrix viewers) beside the loop gain |L| and |C| and the controller's error E."""
    import rerun.blueprint as rrb

    base = blueprint(world)
    matrices = rrb.Vertical(
        rrb.TensorView(origin="/controller/C", name="controller matrix C (motor x sensor)"),
        rrb.TensorView(origin="/model/W", name="model W (sensor x motor)"),
        rrb.TimeSeriesView(
            origin="/controller",
            contents=["/controller/loop_gain", "/controller/c_gain"],
            name="gains |L|, |C|",
        ),  # fmt: skip
        rrb.TimeSeriesView(origin="/controller", contents=["/controller/error"], name="controller error E"),
    )
    return rrb.Blueprint(rrb.Horizontal(base.root_container, matrices), collapse_panels=True)


def log_controller(log: RerunLog, record: Any, replica: int = 0, since: int = 0) -> int:
    """Log a learnt controller's record (agents.learning.ControllerRecord) of ``replica``: C and W as
    tensors at each recorded step >= ``since``, the gains and E as series; the controller blueprint is
    sent the first time (``since == 0``). Returns the next ``since`` (for chunked live logging)."""
    rr = log.rr
    sel = np.flatnonzero(np.asarray(record.steps) >= since)
    if since == 0:
        log.rec.send_blueprint(controller_blueprint(log.world))
        for path, (name, colour) in CONTROLLER_SERIES.items():
            log.rec.log(path, rr.SeriesLines(colors=[colour], names=[name], widths=[1.5]), static=True)
    if sel.size == 0:
        return since
    steps = np.asarray(record.steps)[sel]
    for k, t in zip(sel, steps, strict=True):
        log.rec.set_time("step", sequence=int(t))
        log.rec.log("controller/C", rr.Tensor(record.C[k, replica], dim_names=["motor", "sensor"]))
        log.rec.log("model/W", rr.Tensor(record.W[k, replica], dim_names=["sensor", "motor"]))
    times = [rr.TimeColumn("step", sequence=steps)]
    for path, (name, _) in CONTROLLER_SERIES.items():
        values = np.asarray(getattr(record, name)[sel, replica], dtype=np.float64)
        log.rec.send_columns(path, indexes=times, columns=_scalar_column(rr, values))
    return int(steps[-1]) + 1
