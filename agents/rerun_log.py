"""All Rerun calls of the project, behind one small layer (rerun-sdk 0.41).

**The schema** (docs/recordings.md is its table, tested against recordings read back with rerun's own
reader): one entity per quantity and per robot part, each a ``Scalars`` series (a batch of n values per
step where the quantity has n components, named in the legend), all on the timeline ``step``
(sequence: the control step) and, on the robots (Turni-v0, TurniIR-v0), ``time`` (duration: step x dt
in seconds)::

    model/det           det W, or det of the model's Jacobian (MLP)
    model/shift         |v|, the backward-modelling shift
    model/error         the model's prediction error E
    strategy/active     1 while the virtual value drives the robot, else 0
    strategy/threshold  the threshold |v| is compared with (far, farlimit, faradapt; NaN otherwise)
    robot/forward       (x1 + x2) / 2
    robot/turn          (x2 - x1) / 2 (positive: turning left, counter-clockwise)
    robot/wheels        the measured wheel speeds x_{t+1} (left, right)
    robot/contact       1 while the robot touches a wall or obstacle (Turni-v0, TurniIR-v0)
    action/y            the motor commands sent, one series per motor (y1 ... yn)
    action/policy       turni train/enjoy: the policy's action (before a strategy mixes it)
    reward              turni train/enjoy: the reward the agent optimised
    reward/task         turni train/enjoy: the env's task reward (without the intrinsic part)
    sensors/measured/<name>, sensors/predicted/<name>
                        each sensor value x_{t+1} and the model's prediction of it (TurniIR-v0, if traced)
    world/arena         the walls and obstacles (static); world/robot the pose (arrow); world/trajectory
                        its path; world/ir TurniIR-v0's eight IR rays, red by reading

A quantity a recording has no value for (det without a world model) is left out, not logged as NaN.
:func:`read_recording` / :func:`read_scalars` read a recording back by entity path.

**The packed layout** (``RerunLog(packed=True)``, ``turni run --rerun-packed``), for long saved runs: the
scalar series above (not the sensors) as the components of one ``Scalars`` batch per step in the one
entity ``packed``, each named in its static legend (``model/det``, ``action/y[y1]``, ...);
:func:`read_scalars` returns them under their own paths as for the default layout. It exists because the
default layout's cost is set inside rerun-sdk: every entity pays a row id (16 bytes) and its time values
per step, and the SDK's writer LZ4-compresses all of it, so the bare SDK (``turni bench``:
``loop/rerun/.../sdk_floor/per_entity``, no loop, no RerunLog) already costs more than the <= 0.2 of the
compiled loop the issue asked for, the packed one less than half of that (``sdk_floor/packed``).

Styles (colours, names) are logged once with ``static=True``. Runs that are not watched live are logged
in bulk with ``send_columns``, one call per entity per chunk of steps, streamed chunk by chunk as the loop
computes them (``turni run`` logs each 20,000-step chunk before computing the next); steps logged one at a
time (:meth:`RerunLog.log_step`, ``turni train/enjoy --rerun spawn``) are buffered and sent the same way
every :data:`LIVE_ROWS` steps. What that costs: ``turni bench --only loop`` (``loop/rerun/...``, 200,000
steps of the compiled one-replica loop, the peer measured in the same run); the SDK's file-writer thread
(LZ4 compression, which rerun-sdk 0.41 does not let a Python caller switch off, and writing) runs in the
background, where it overlaps the loop's next chunk if a second core is free. Columns are built from one
``ScalarBatch`` with the offsets given (:func:`_scalar_column`: the column ``rr.Scalars.columns`` builds,
at about half its Python cost). An explicit :class:`rerun.RecordingStream` is used, never the global one,
so tests can save and read back a recording.

**The writer process** (``RerunLog(process=True)``, ``turni run --rerun-save FILE --rerun-writer
process``): the same recording, written by a child process that owns the stream and the file, so the
SDK's per-row work (row ids, LZ4) leaves the loop's process; the caller only pickles each chunk's
columns. It pays off where a second core is free; without one it costs more CPU in all than the
thread (``turni bench``: ``streamed_process...``, docs/recordings.md), so it is a switch, not the default.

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
# entity path -> (colour, component names: () for one value per step)
SCHEMA: dict[str, tuple[tuple[int, int, int], tuple[str, ...]]] = {
    "model/det": ((0, 0, 0), ()),
    "model/shift": ((30, 150, 60), ()),
    "model/error": ((150, 60, 170), ()),
    "strategy/active": ((230, 130, 0), ()),
    "strategy/threshold": ((0, 190, 190), ()),
    "robot/forward": ((220, 40, 40), ()),
    "robot/turn": ((40, 80, 220), ()),
    "robot/wheels": ((120, 120, 120), ("left", "right")),
    "robot/contact": ((90, 90, 90), ()),
    "action/y": ((200, 100, 0), ("y1", "y2")),
    "action/policy": ((120, 60, 0), ("y1", "y2")),
    "reward": ((0, 120, 0), ()),
    "reward/task": ((0, 60, 160), ()),
}
# the loop's Trace fields with one value per step -> their entity
TRACE_SERIES: dict[str, str] = {
    "det": "model/det", "shift_norm": "model/shift", "error": "model/error", "active": "strategy/active",
    "threshold": "strategy/threshold", "forward": "robot/forward", "turn": "robot/turn",
}  # fmt: skip
PACKED = "packed"  # the one entity of the packed layout (RerunLog(packed=True), turni run --rerun-packed)
LIVE_ROWS = 50  # steps of log_step buffered before they are sent (one send_columns per entity)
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


def component_names(path: str, n: int) -> list[str]:
    """The legend names of an entity's n components (y1 ... yn for n motors)."""
    names = SCHEMA[path][1] if path in SCHEMA else ()
    if n == 1 and not names:
        return [path.rsplit("/", 1)[-1]]
    if len(names) == n:
        return list(names)
    stem = names[0].rstrip("0123456789") if names else "x"
    return [f"{stem}{k + 1}" for k in range(n)]


def _view(paths: list[str], title: str) -> Any:
    import rerun.blueprint as rrb

    return rrb.TimeSeriesView(origin="/", contents=[f"/{p}" for p in paths], name=title)


def blueprint(world: bool = False, sensors: bool = False, rl: bool = False, packed: bool = False) -> Any:
    """The default layout: det, the speeds, wheel speeds and commands, shift with threshold, the active
    flag, the error (and the rewards and policy actions for ``rl``); the arena with the robot's trajectory
    and heading for the robots. ``packed``: one view of the entity :data:`PACKED` in place of the
    per-quantity views."""
    import rerun.blueprint as rrb

    views = (
        [_view([PACKED], "all series (packed: one entity, named in the legend)")]
        if packed
        else [
            _view(["model/det"], "model: det W"),
            _view(["robot/forward", "robot/turn"], "forward and turning speed"),
            _view(["robot/wheels", "action/y"], "wheel speeds x and commands y"),
            _view(["model/shift", "strategy/threshold"], "shift |v| and threshold"),
            _view(["strategy/active"], "active learning"),
            _view(["model/error"], "prediction error E"),
            *(
                [_view(["reward", "reward/task"], "reward"), _view(["action/policy"], "policy's action")]
                if rl
                else []
            ),
        ]
    )
    if sensors:
        views.append(rrb.TimeSeriesView(origin="/sensors", name="sensors: measured and predicted"))
    plots = rrb.Vertical(*views)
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


ROBOTS = ("Turni-v0", "TurniIR-v0")  # the envs with a pose, an arena and a control period dt


def robot_setting(env_id: str, env_kwargs: dict[str, Any]) -> tuple[bool, float, float | None]:
    """(world, arena_size, dt) of a recording of ``env_id`` made with ``env_kwargs``: the robots' arena
    and control period from their parameter dataclasses (the kwargs over the defaults); (False, 1, None)
    for other envs."""
    if env_id not in ROBOTS:
        return False, 1.0, None
    from turni_env import TurniIRParams, TurniParams

    cls = TurniIRParams if env_id == "TurniIR-v0" else TurniParams
    defaults = cls()
    arena = float(env_kwargs.get("arena_size", defaults.arena_size))
    return True, arena, float(env_kwargs.get("dt", defaults.dt))


def trace_columns(trace: Trace, replica: int, rows: slice) -> dict[str, np.ndarray]:
    """The schema's series of a loop trace's ``rows`` of ``replica``: entity path -> (n,) or (n, k)."""
    cols: dict[str, np.ndarray] = {  # a measure this body does not have (None) has no entity
        path: getattr(trace, field)[rows, replica]
        for field, path in TRACE_SERIES.items()
        if getattr(trace, field) is not None
    }
    cols["action/y"] = trace.y[rows, replica]
    wheels = "robot/forward" in cols and "robot/turn" in cols  # only our robots have wheel speeds
    if trace.sensors is not None and wheels:  # the robots' first two sensors are the wheels
        cols["robot/wheels"] = trace.sensors[rows, replica, :2]
    elif trace.y.shape[-1] == 2 and wheels:
        # the two wheel speeds from forward = (x1 + x2)/2, turn = (x2 - x1)/2
        f = cols["robot/forward"].astype(np.float64)
        t = cols["robot/turn"].astype(np.float64)
        cols["robot/wheels"] = np.stack([f - t, f + t], axis=1)
    if trace.contact is not None:
        cols["robot/contact"] = trace.contact[rows, replica]
    return cols


def trace_rows(trace: Trace, replica: int, start: int, steps: slice | None) -> dict[str, Any] | None:
    """What :meth:`RerunLog.log_trace` logs of a trace's ``steps`` (all: None) of ``replica``, row i being
    step ``start + i``: ``first`` step, the schema's ``columns``, ``pose``, ``sensors`` and ``predicted``
    (None where the trace has none); None for no rows."""
    rows = steps or slice(0, trace.steps)
    if len(range(*rows.indices(trace.steps))) == 0:
        return None
    sensors = predicted = None
    if trace.sensors is not None:
        assert trace.predicted is not None, "a trace records sensors and predicted together (Trace.empty)"
        sensors, predicted = trace.sensors[rows, replica], trace.predicted[rows, replica]
    return {
        "first": start + (rows.start or 0), "columns": trace_columns(trace, replica, rows),
        "pose": trace.pose[rows, replica] if trace.pose is not None else None,
        "sensors": sensors, "predicted": predicted,
    }  # fmt: skip


class RerunLog:
    """One recording of one replica of a loop run (or of one env of an RL run).

    mode: ``spawn``, ``save`` (``target`` = .rrd path) or ``connect`` (``target`` = gRPC URL or None for
    the default). world: log the arena (``arena_size`` in m, ``geometry`` its obstacles) and the robot.
    dt: the control period in s of a robot (the ``time`` timeline beside ``step``); None: ``step`` only.
    rl: the reward and policy views in the blueprint (``turni train/enjoy``).
    packed: the layout for long saved runs (docs/recordings.md, "Packed layout"): the scalar series of
    :meth:`log_columns` as the components of one ``Scalars`` batch per step in the one entity
    :data:`PACKED`, named ``path`` (``path[name]`` for each of a quantity's k components) in its static
    ``SeriesLines:names``, in the order of the first call, which fixes them; :func:`read_recording` gives
    them back under their own paths. One row id and time value per step instead of one per step and
    quantity (``turni bench``: ``sdk_floor/packed`` against ``sdk_floor/per_entity``). The sensor series,
    the pose and the rays keep their entities.
    background: :meth:`log_trace` hands its rows to one worker thread and returns at once, so building
    the columns overlaps the caller's next chunk where that releases the GIL (the compiled fast path's
    kernel does); the caller must not write those rows again before :meth:`close` (a loop writing
    its next rows is fine). Chunks are sent in call order; a worker's error is raised by the next
    call or by ``close``.
    process: (``save`` mode only) the recording stream and its file belong to one writer process
    (:class:`_WriterProcess`, started with ``spawn``); each call hands its columns over (pickled, a
    few MB per 20,000-step chunk) and returns, so the SDK's row ids and LZ4 compression leave the
    caller's process. The same recording as without it, entity for entity; an error in the writer is
    raised by the next call or by ``close`` (a RuntimeError naming it, with the writer's traceback);
    ``close`` waits until the writer has ended the file and exited. The writer ignores SIGINT (Ctrl-C
    is the caller's to handle: it ends the run and calls ``close``), and ends the file and exits by
    itself when the caller's process is gone.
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
        dt: float | None = None,
        rl: bool = False,
        packed: bool = False,
        process: bool = False,
    ) -> None:
        if mode not in MODES:
            raise ValueError(f"rerun mode must be one of {', '.join(MODES)}, got {mode!r}")
        if dt is not None and not (np.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be a finite number > 0 (seconds per step), got {dt!r}")
        self._writer: _WriterProcess | None = None
        self.path: Path | None = None
        self._worker: Any = None
        self._pending: list[Any] = []
        self._live: list[tuple[int, dict[str, Any], Any]] = []
        if process:
            if mode != "save" or background:
                raise ValueError(
                    f"process=True writes a saved recording in its own process: expected mode 'save' without "
                    f"background, got mode {mode!r}, background={background!r}"
                )
            self.world, self.dt, self.packed, self.mode = world, dt, packed, mode
            self.path = Path(target or FALLBACK_FILE)
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._writer = _WriterProcess(dict(
                mode=mode, target=str(self.path), world=world, arena_size=arena_size, app_id=app_id,
                recording_id=recording_id, sensors=sensors, geometry=geometry, dt=dt, rl=rl, packed=packed,
            ))  # fmt: skip
            return
        import rerun as rr

        self.rr = rr
        self.rec = rr.RecordingStream(app_id, recording_id=recording_id)
        self.world = world
        self.dt = dt
        self.packed = packed
        self._layout: list[tuple[str, int]] | None = None  # packed: (path, k) of each series, in order
        bp = blueprint(world, sensors, rl, packed)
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
        self._styled: set[str] = set()
        self._arena(arena_size, geometry)
        if background:
            from concurrent.futures import ThreadPoolExecutor

            self._worker = ThreadPoolExecutor(1, thread_name_prefix="rerun-log")

    def _arena(self, arena_size: float, geometry: Any = None) -> None:
        if not self.world:
            return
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
        self.rec.log("world/arena", self.rr.LineStrips2D(strips, colors=[(70, 70, 70)]), static=True)

    def _style(self, path: str, k: int) -> None:
        """The legend (names, colour) of an entity, logged once (static) before its first values."""
        if path in self._styled:
            return
        self._styled.add(path)
        colour = SCHEMA[path][0] if path in SCHEMA else (100, 100, 100)
        shades = [tuple(int(c + (255 - c) * 0.45 * j / max(k - 1, 1)) for c in colour) for j in range(k)]
        style = self.rr.SeriesLines(colors=shades, names=component_names(path, k), widths=[1.5] * k)
        self.rec.log(path, style, static=True)

    def _times(self, first: int, n: int) -> list[Any]:
        steps = np.arange(first, first + n)
        times = [self.rr.TimeColumn("step", sequence=steps)]
        if self.dt is not None:
            times.append(self.rr.TimeColumn("time", duration=steps * self.dt))
        return times

    def log_columns(self, first: int, columns: dict[str, np.ndarray], pose: np.ndarray | None = None) -> None:
        """Log n consecutive steps from ``first``: ``columns`` maps an entity path to (n,) or (n, k)
        values (a series with no finite value is left out); ``pose`` (n, 3) x, y, theta of the robot."""
        if self._writer is not None:
            self._writer.send("log_columns", first, columns, pose)
            return
        rr = self.rr
        n = next(iter(columns.values())).shape[0] if columns else (0 if pose is None else len(pose))
        if n == 0:
            return
        times = self._times(first, n)
        arrays = {path: np.asarray(values, dtype=np.float64) for path, values in columns.items()}
        for path, values in arrays.items():
            if values.shape[0] != n:
                raise ValueError(f"series {path!r} has {values.shape[0]} rows, expected {n}")
        if self.packed:
            self._send_packed(times, arrays, n)
            arrays = {}
        for path, values in arrays.items():
            if not np.isfinite(values).any() and path not in self._styled:
                continue  # e.g. det of a stack without a world model: not in the recording at all
            self._style(path, 1 if values.ndim == 1 else values.shape[1])
            self.rec.send_columns(path, indexes=times, columns=_scalar_column(rr, values))
        if self.world and pose is not None:
            pose = np.asarray(pose, dtype=np.float64)
            xy = pose[:, :2]
            heading = 0.05 * np.stack([np.cos(pose[:, 2]), np.sin(pose[:, 2])], axis=1)
            self.rec.send_columns("world/robot", indexes=times,
                                  columns=rr.Arrows2D.columns(origins=xy, vectors=heading))  # fmt: skip
            dots = rr.Points2D.columns(positions=xy, radii=np.full(n, 0.003))
            self.rec.send_columns("world/trajectory", indexes=times, columns=dots)

    def _send_packed(self, times: list[Any], arrays: dict[str, np.ndarray], n: int) -> None:
        """The packed layout: all series of one :meth:`log_columns` call in one ``send_columns`` of the
        entity :data:`PACKED`. The first call fixes the series (those with a finite value) and logs their
        names and colours (a call with no finite value is not logged and fixes nothing); later a missing
        series is NaN, and a new one with a value is an error."""
        blocks = {path: values.reshape(n, -1) for path, values in arrays.items()}
        if self._layout is None:
            self._layout = [(p, b.shape[1]) for p, b in blocks.items() if np.isfinite(b).any()]
            if not self._layout:  # nothing with a value yet: the first chunk that has one fixes the series
                self._layout = None
                return
            names, colours = [], []
            for path, k in self._layout:
                colour = SCHEMA[path][0] if path in SCHEMA else (100, 100, 100)
                names += [path] if k == 1 else [f"{path}[{c}]" for c in component_names(path, k)]
                colours += [colour] * k
            style = self.rr.SeriesLines(colors=colours, names=names, widths=[1.5] * len(names))
            self.rec.log(PACKED, style, static=True)
        layout = dict(self._layout)
        for path, block in blocks.items():
            if path not in layout and np.isfinite(block).any():
                raise ValueError(
                    f"packed recording: series {path!r} has values but was not in the first chunk, which "
                    f"fixes the series ({', '.join(layout)}); record without packed"
                )
            if path in layout and block.shape[1] != layout[path]:
                raise ValueError(f"packed recording: series {path!r} has {block.shape[1]} components, "
                                 f"expected {layout[path]} as in the first chunk")  # fmt: skip
        values = np.full((n, sum(layout.values())), np.nan)
        column = 0
        for path, k in self._layout:
            if path in blocks:
                values[:, column : column + k] = blocks[path]
            column += k
        self.rec.send_columns(PACKED, indexes=times, columns=_scalar_column(self.rr, values))

    def log_trace(self, trace: Trace, replica: int = 0, start: int = 0, steps: slice | None = None) -> None:
        """Bulk-log ``trace`` rows (all, or ``steps``) of ``replica``; row i is step ``start + i``.

        Streaming: call it after each chunk of a run (``steps=slice(done, done + n)``); the SDK encodes and
        writes a chunk in its own thread while the caller computes the next one (with ``background``,
        the columns are built in a worker thread too).
        """
        if self._writer is not None:
            rows = trace_rows(trace, replica, start, steps)
            if rows is not None:
                self._writer.send("log_rows", rows)
            return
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
        rows = trace_rows(trace, replica, start, steps)
        if rows is not None:
            self.log_rows(rows)

    def log_rows(self, rows: dict[str, Any]) -> None:
        """Log what :func:`trace_rows` took from a trace (the writer process gets these)."""
        first, columns, pose = rows["first"], rows["columns"], rows["pose"]
        self.log_columns(first, columns, pose)
        if rows["sensors"] is not None:
            n = rows["sensors"].shape[0]
            self._log_sensors(rows["sensors"], rows["predicted"], pose, self._times(first, n))

    def _log_sensors(self, measured: np.ndarray, predicted: np.ndarray, pose: np.ndarray | None,
                     times: list) -> None:  # fmt: skip
        """Measured and predicted sensor series; TurniIR-v0's IR rays in the arena (one column of eight
        strips per step)."""
        rr = self.rr
        measured = np.asarray(measured, dtype=np.float64)
        predicted = np.asarray(predicted, dtype=np.float64)
        for k in range(measured.shape[1]):
            name = SENSOR_NAMES[k] if k < len(SENSOR_NAMES) and self.world else f"x{k}"  # our robots' names
            for kind, values in (("measured", measured[:, k]), ("predicted", predicted[:, k])):
                self.rec.send_columns(f"sensors/{kind}/{name}", indexes=times,
                                      columns=_scalar_column(rr, values))  # fmt: skip
        if not (self.world and pose is not None and measured.shape[1] == 10):
            return
        from turni_env.ir import IRArray
        from turni_env.turni import BODY_RADIUS

        ir = IRArray(BODY_RADIUS, 0.05, 0.01)
        pose = np.asarray(pose, dtype=np.float64)
        rays = ir.rays_at(pose)  # (n, 8, 2, 2)
        n, k = rays.shape[:2]
        red = (80 + 175 * np.clip(measured[:, 2:], 0.0, 1.0)).astype(np.uint8).reshape(-1)
        colours = np.stack([red, np.full_like(red, 60), np.full_like(red, 60)], axis=1)
        strips = rr.LineStrips2D.columns(strips=rays.reshape(n * k, 2, 2), colors=colours)
        self.rec.send_columns("world/ir", indexes=times, columns=strips.partition(np.full(n, k)))

    def log_step(
        self, t: int, values: dict[str, Any], pose: tuple[float, float, float] | None = None
    ) -> None:
        """One step (for callers that step by hand: ``turni train/enjoy --rerun spawn``), buffered and sent
        every :data:`LIVE_ROWS` steps and at :meth:`close` through :meth:`log_columns`.

        values: entity path -> value (a number, or k numbers: ``{"model/det": 0.9, "action/y": [0.1, 0.2]}``);
        a series not given at a step it is given at others is NaN there (a gap in its plot).
        """
        self._live.append((int(t), values, pose))
        if len(self._live) >= LIVE_ROWS:
            self._flush_live()

    def _flush_live(self) -> None:
        rows, self._live = self._live, []
        while rows:  # runs of consecutive steps
            n = next((i for i in range(1, len(rows)) if rows[i][0] != rows[i - 1][0] + 1), len(rows))
            run, rows = rows[:n], rows[n:]
            paths = list(dict.fromkeys(p for _, values, _ in run for p in values))
            columns = {}
            for path in paths:
                width = next(np.size(v[path]) for _, v, _ in run if path in v)
                col = np.full((n, width), np.nan)
                for i, (_, v, _) in enumerate(run):
                    if path in v:
                        col[i] = np.asarray(v[path], dtype=np.float64).reshape(-1)
                columns[path] = col[:, 0] if width == 1 else col
            poses = [p for _, _, p in run]
            pose = np.array(poses, dtype=np.float64) if all(p is not None for p in poses) else None
            self.log_columns(run[0][0], columns, pose)

    def close(self) -> None:
        """Flush and end the recording (the .rrd file is complete afterwards). A viewer that cannot be
        reached (connect mode) gets ``FLUSH_TIMEOUT`` seconds, then the data is dropped with a message.
        With ``background``, first waits for the chunks still being built (their error is raised)."""
        if self._live:
            self._flush_live()
        if self._writer is not None:
            self._writer.close()
            return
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


WRITER_POLL = 0.5  # s between the writer process's checks that its caller's process is still there


class _WriterProcess:
    """The process that owns a saved recording (``RerunLog(process=True)``): a :class:`RerunLog` in save
    mode in a child started with ``spawn`` (a fork would copy the SDK's threads mid-work), fed through
    a ``multiprocessing`` queue. :meth:`send` pickles a call in the caller's thread (a copy: the caller
    may change its arrays afterwards) and returns, the queue's feeder thread writes it to the pipe; the
    child runs the calls in order. Its first error is sent back and raised here by the next
    :meth:`send` or by :meth:`close`; the calls after it are dropped. The child ignores SIGINT, ends
    the recording when :meth:`close` asks or when the caller's process is gone (checked every
    :data:`WRITER_POLL` s), and exits; :meth:`close` waits for that (a finalizer does it for a
    caller that never closes, at the latest when the interpreter exits)."""

    def __init__(self, kwargs: dict[str, Any]) -> None:
        import atexit
        import multiprocessing
        import multiprocessing.util  # its exit hook (ending daemon children) registered before ours
        import weakref

        context = multiprocessing.get_context("spawn")
        self._queue: Any = context.Queue()
        self._replies, child_end = context.Pipe(duplex=False)
        self.process = context.Process(target=_writer_main, args=(self._queue, child_end, kwargs),
                                       name="rerun-writer", daemon=True)  # fmt: skip
        import signal
        import threading

        main = threading.current_thread() is threading.main_thread()
        previous = signal.signal(signal.SIGINT, signal.SIG_IGN) if main else None
        # spawn runs the caller's main script again in the child unless it was run with -m; the child
        # needs nothing of it (its function and data are this module's), so a script without an
        # `if __name__ == "__main__"` guard must not start a second run: its path is hidden meanwhile
        script = sys.modules.get("__main__")
        hidden = script.__dict__.pop("__file__", None) if script is not None and not script.__spec__ else None
        try:  # the child starts with SIGINT ignored (Python then installs no handler of its own)
            self.process.start()
        finally:
            if main:
                signal.signal(signal.SIGINT, previous)
            if hidden is not None:
                script.__file__ = hidden  # type: ignore[union-attr]
        child_end.close()
        self._ready = False
        self._failure: tuple[str, str] | None = None
        self._raised = False
        self.cpu_seconds: tuple[float, float] | None = None  # the child's CPU s: once open, at its end
        self._finalizer = weakref.finalize(self, _stop_writer, self._queue, self.process)
        atexit.register(self._finalizer)  # at exit: runs before multiprocessing's hook would end the child

    def _poll(self, block: bool = False) -> None:
        """Read the child's replies (``ready``, its first error, its CPU seconds at the end)."""
        while not self._replies.closed:
            if not (block or self._replies.poll()):
                return
            try:
                reply = self._replies.recv()
            except EOFError:  # the child is gone
                self._replies.close()
                return
            block = False
            if reply[0] == "ready":
                self._ready = True
            elif reply[0] == "closed":
                self.cpu_seconds = reply[1], reply[2]
            elif self._failure is None:
                self._failure = reply[1], reply[2]

    def wait_ready(self) -> None:
        """Block until the child holds an open recording (or has failed to open it)."""
        self._poll(block=not self._ready)
        self._raise()

    def _raise(self) -> None:
        if self._failure is not None and not self._raised:
            self._raised = True
            summary, trace = self._failure
            raise RuntimeError(f"the rerun writer process failed: {summary}; the calls after it were not "
                               f"logged (the writer's traceback:\n{trace})")  # fmt: skip

    def send(self, name: str, *args: Any) -> None:
        """Hand ``RerunLog.<name>(*args)`` to the child (an error of an earlier call is raised first)."""
        from multiprocessing.reduction import ForkingPickler

        self._poll()
        self._raise()
        self._queue.put(bytes(ForkingPickler.dumps((name, args))))

    def close(self) -> None:
        """Ask the child to end the recording, wait until it has exited, raise its error if not yet."""
        if not self._finalizer.alive:
            return
        self._finalizer.detach()
        import atexit

        atexit.unregister(self._finalizer)
        try:
            _stop_writer(self._queue, self.process)
        except BaseException:  # interrupted while waiting: end the child, keep what it wrote
            self.process.terminate()
            self.process.join()
            raise
        self._poll()
        self._raise()
        if self.process.exitcode != 0:
            raise RuntimeError(f"the rerun writer process exited with status {self.process.exitcode} "
                               "before ending the recording")  # fmt: skip


def _stop_writer(queue: Any, process: Any) -> None:
    queue.put(None)
    queue.close()
    queue.join_thread()  # everything sent is in the pipe
    process.join()


def _writer_main(queue: Any, replies: Any, kwargs: dict[str, Any]) -> None:
    """The writer process: a save-mode RerunLog running the calls read from ``queue`` until ``None``
    or until its parent is gone; replies ``("ready",)`` once the recording is open,
    ``("error", summary, traceback)`` for each error and ``("closed", cpu_open, cpu_end)`` (its
    ``process_time`` once the recording was open, and at the end) last."""
    import multiprocessing
    import pickle
    import queue as queues
    import signal
    import time
    import traceback

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the caller's: it stops the run and closes
    started = time.process_time()
    parent = multiprocessing.parent_process()
    log: RerunLog | None = None

    def fail(err: BaseException) -> None:
        replies.send(("error", f"{type(err).__name__}: {err}", traceback.format_exc()))

    try:
        log = RerunLog(**kwargs)
        replies.send(("ready",))
        started = time.process_time()
    except Exception as err:
        fail(err)
    failed = log is None
    while True:
        try:
            item = queue.get(timeout=WRITER_POLL)
        except queues.Empty:
            if parent is not None and not parent.is_alive():
                break  # the caller is gone without closing: end the file with what came
            continue
        if item is None:
            break
        if failed:
            continue
        try:
            name, args = pickle.loads(item)
            if name == "log_controller":
                log_controller(log, *args)  # type: ignore[arg-type]
            else:
                getattr(log, name)(*args)
        except Exception as err:
            failed = True
            fail(err)
    if log is not None:
        try:
            log.close()
        except Exception as err:
            if not failed:
                fail(err)
    replies.send(("closed", started, time.process_time()))
    replies.close()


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


def read_recording(path: str | Path) -> dict[str, dict[str, Any]]:
    """Read a saved recording back with the SDK's reader (``rerun.chunk.RrdReader``): entity path (no
    leading ``/``) -> ``{"components": set of column names, "timelines": set, "static": bool}``, and for
    scalar series also ``"step"`` (S,) sorted, ``"time"`` (S,) seconds or None, ``"values"`` (S,) or (S, k)
    (NaN where a step holds fewer than k values). A packed recording's series (the entity :data:`PACKED`)
    are also given under their own paths, as the per-quantity layout has them (with ``"packed": True``);
    the ``PACKED`` entry keeps all columns and its ``"names"``."""
    import pyarrow.compute as pc
    from rerun.chunk import RrdReader

    out: dict[str, dict[str, Any]] = {}
    parts: dict[str, list[tuple[np.ndarray, np.ndarray | None, np.ndarray]]] = {}
    packed_names: list[str] = []
    for chunk in RrdReader(str(path)).stream().to_chunks():
        batch = chunk.to_record_batch()
        names = set(batch.schema.names)
        entity = str(chunk.entity_path).lstrip("/")
        if entity == PACKED and "SeriesLines:names" in names:
            packed_names = list(batch.column("SeriesLines:names").to_pylist()[-1])
        info = out.setdefault(entity, {"components": set(), "timelines": set(), "static": True})
        info["components"] |= {n for n in names if ":" in n}
        info["timelines"] |= names & {"step", "time"}
        info["static"] = info["static"] and "step" not in names
        if "Scalars:scalars" not in names or "step" not in names:
            continue
        steps = np.asarray(batch.column("step").to_numpy(zero_copy_only=False), dtype=np.int64)
        time = None
        if "time" in names:  # a duration column: nanoseconds
            nanos = pc.cast(batch.column("time"), "int64").to_numpy(zero_copy_only=False)
            time = np.asarray(nanos, dtype=np.float64) * 1e-9
        column = batch.column("Scalars:scalars")  # a list array: the k values of each step
        offsets = np.asarray(column.offsets.to_numpy(zero_copy_only=False), dtype=np.int64)
        flat = np.asarray(column.values.to_numpy(zero_copy_only=False), dtype=np.float64)
        lengths = np.diff(offsets)
        k = max(int(lengths.max()) if lengths.size else 1, 1)
        values = np.full((len(steps), k), np.nan)
        for j in range(k):
            has = lengths > j
            values[has, j] = flat[offsets[:-1][has] + j]
        parts.setdefault(entity, []).append((steps, time, values))
    for entity, chunks in parts.items():
        k = max(c[2].shape[1] for c in chunks)
        steps = np.concatenate([c[0] for c in chunks])
        values = np.concatenate([np.pad(c[2], ((0, 0), (0, k - c[2].shape[1])), constant_values=np.nan)
                                 for c in chunks])  # fmt: skip
        times = None if any(c[1] is None for c in chunks) else np.concatenate([c[1] for c in chunks])
        order = np.argsort(steps, kind="stable")
        out[entity].update(step=steps[order], time=None if times is None else times[order],
                           values=values[order, 0] if k == 1 else values[order])  # fmt: skip
    if PACKED in parts and packed_names:
        _unpack(out, packed_names)
    return out


def _unpack(out: dict[str, dict[str, Any]], names: list[str]) -> None:
    """The packed entity's columns under their own paths: ``path`` or ``path[name]`` (consecutive)."""
    packed = out[PACKED]
    packed["names"] = names
    values = packed["values"].reshape(len(packed["step"]), -1)
    paths = [name.split("[", 1)[0] for name in names]
    for path in dict.fromkeys(paths):
        cols = [j for j, p in enumerate(paths) if p == path]
        series = values[:, cols[0]] if len(cols) == 1 and path == names[cols[0]] else values[:, cols]
        out[path] = {
            "components": {"Scalars:scalars"}, "timelines": set(packed["timelines"]), "static": False,
            "step": packed["step"], "time": packed["time"], "values": series, "packed": True,
        }  # fmt: skip


def read_scalars(path: str | Path) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Read a saved recording back: entity path -> (steps, values), sorted by step; values (S,) for a
    quantity with one value per step, (S, k) for one of k components (``action/y``: one per motor)."""
    return {e: (d["step"], d["values"]) for e, d in read_recording(path).items()
            if "values" in d and e != PACKED}  # fmt: skip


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
    sent the first time (``since == 0``). Returns the next ``since`` (for chunked live logging).
    A writer process (``RerunLog(process=True)``) gets the record's new rows."""
    sel = np.flatnonzero(np.asarray(record.steps) >= since)
    if log._writer is not None:
        if since == 0 or sel.size:
            rows = type(record)(*(np.asarray(field)[sel] for field in record))
            log._writer.send("log_controller", rows, replica, since)
        return int(np.asarray(record.steps)[sel[-1]]) + 1 if sel.size else since
    rr = log.rr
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
