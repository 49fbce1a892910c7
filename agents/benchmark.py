"""``turni bench`` section "loop": agent-steps per second of the full sensorimotor loop.

The thesis-scale comparison: TurniLinear-v0, the Turni controller, 125 replicas (5 strategy/learner
pairs x 25 seeds: passive/backprop, passive/backmodel, middle/backmodel, farlimit/backmodel,
faradapt/backmodel) in one batch, 20,000 steps each = 2.5 M agent-steps (env step + shift + learning +
strategy + traces). Measured: the compiled fast path (agents/fast.py) and, as the peer in the same run,
the reference loop (one batched numpy step per time step, the same numba learner), whose traces are
bit-identical; the fast path with its replicas cut into 2 parts run in 2 threads (``threads=2``,
the same trace: a user's single-process run on 2 cores; pooled sweeps use the cores with processes);
the fast path with the shift option ``shift_method="linesearch"`` (not bit-identical:
docs/interpretation/worldmodels.md), with the mean shift iterations of both. ``quick`` runs 1,000 steps.

Also: agent-steps/s of the fast path against R = 1 .. 10,000 replicas (farlimit/backmodel, ~2 M
agent-steps per point, fewer for small R), and the cost of Rerun logging (agents/rerun_log.py: a
200,000-step single-replica run streamed into a recording chunk by chunk as ``turni run --rerun-save``
does, end to end with open and close) against the same run's compiled loop alone, in one process;
and a 2,000-step TurniIR-v0 run (per-step loop) with the arena, robot, sensors and IR rays recorded.

Any body (issue 18): the loop's overhead over the env alone, ``loop seconds / env-alone seconds`` for the
same steps at R = 25 (goal <= 1.5: the world model costs at most half of what the physics costs), on
TurniIR-v0 (pymunk) and Reacher-v5 (MuJoCo, the mujoco extra) with the ``(y, x) -> x`` MLP (10 hidden
units), FARLIMIT/BACKMODEL, the Turni controller; the env alone is the same :mod:`agents.world` world
stepped with the same controller's commands. And agent-steps/s against R of a 6-motor, 6-sensor linear
world (:class:`SixMotorWorld`, one numpy step for all replicas) with the linear model. Each with the
compiled per-step path (``fast``, agents.fast_step.StepAgent, the default) and the reference loop
(``reference``, ``fast=False``, the same trace bit for bit) as its peer in the same run.

Physical limit of one agent-step (2x2 linear model, the BACKMODEL rule with ~1-2 shift iterations,
eq. 6.1 world, strategy mix): ~150 flops of scalar code (forward, backward, update and each shift
iteration are 8-16 flops; the strategy and world ~30) -> ~50 ns at ~3 Gflop/s of scalar numba code;
memory ~100 bytes per agent-step (trace rows written, noise read) -> ~20 ns at ~5 GB/s. So ~0.1-0.2 s
for 2.5 M agent-steps is the floor; everything above it is per-call and per-iteration overhead. The
bench reports the memory term with the bandwidth measured in the same run and the compute term at an
assumed 3 Gflop/s (``AGENT_STEP_FLOPS``, ``AGENT_STEP_BYTES``, ``SCALAR_FLOPS_PER_S``).
"""

from __future__ import annotations

import dataclasses
import tempfile
import time
from pathlib import Path

import numpy as np

SECTION = "loop"
PAIRS = (
    ("passive", "backprop"), ("passive", "backmodel"), ("middle", "backmodel"), ("farlimit", "backmodel"),
    ("faradapt", "backmodel"),
)  # fmt: skip
SCALING_R = (1, 10, 100, 1000, 10000)
# The physical limit of one agent-step (module docstring): its arithmetic and memory traffic, estimated
# by counting the operations of agents/fast.py's kernel and worldmodels' BACKMODEL step on the 2x2 model.
AGENT_STEP_FLOPS = 150.0
AGENT_STEP_BYTES = 100.0
SCALAR_FLOPS_PER_S = 3e9  # an assumption for scalar (not vectorised) compiled code on one core


def _bandwidth() -> float:
    """Bytes/s of a large numpy copy on this machine, now (read + write counted)."""
    a = np.ones(2**24)
    b = np.empty_like(a)
    best = np.inf
    for _ in range(3):
        start = time.perf_counter()
        np.copyto(b, a)
        best = min(best, time.perf_counter() - start)
    return 2 * a.nbytes / best


def _loop(seeds: int, pairs=PAIRS):  # noqa: ANN001, ANN202
    from agents.controllers import turni
    from agents.loop import build_loop

    strategies = [s for s, _ in pairs for _ in range(seeds)]
    learners = [lr for _, lr in pairs for _ in range(seeds)]
    return build_loop("TurniLinear-v0", turni(), strategies, learners, list(range(seeds)) * len(pairs))


def _with_shift_method(loop, method: str):  # noqa: ANN001, ANN202
    """The same loop with every learner's shift_method replaced (fresh learners on the same networks)."""
    from worldmodels import make_learner

    model = loop.model
    for k, (rule, idx, net, learner) in enumerate(model.groups):
        params = dataclasses.replace(learner.params, shift_method=method)
        model.groups[k] = (rule, idx, net, make_learner(rule, net, params))
    return loop


def _timed(seeds: int, steps: int, fast: bool, method: str = "loop", threads: int = 1) -> float:
    loop = _with_shift_method(_loop(seeds), method)
    start = time.perf_counter()
    loop.run(steps, fast=fast, threads=threads)
    return time.perf_counter() - start


def _iterations(seeds: int, steps: int, method: str, last: int = 50) -> float:
    """Mean shift iterations of the passive/backmodel replicas' final models on the loop's own last
    ``last`` patterns (y_{t-1}, x_t): the iteration count the loop pays at the end of the run."""
    from worldmodels import shift

    loop = _with_shift_method(_loop(seeds, PAIRS[1:2]), method)
    trace = loop.run(steps, fast=True)
    learner = loop.model.groups[0][3]
    x = np.stack([trace.forward + trace.turn, trace.forward - trace.turn], axis=-1)  # the sensors
    iters = [
        shift(learner.net, trace.y[t - 1], x[t], learner.params).iterations.mean()
        for t in range(steps - last, steps)
    ]
    return float(np.mean(iters))


def _scaling(quick: bool) -> dict[str, float]:
    out: dict[str, float] = {}
    budget = 2e5 if quick else 2e6
    for R in SCALING_R:
        steps = int(min(20000, max(100, budget // R)))
        loop = _loop(R, PAIRS[3:4])
        start = time.perf_counter()
        loop.run(steps, fast=True)
        rate = R * steps / (time.perf_counter() - start)
        out[f"loop/scaling/TurniLinear/farlimit-backmodel/R{R}/agent_steps_per_s"] = round(rate, 1)
    return out


RERUN_CHUNK = 20_000  # steps per loop.run call between two log_trace calls, as turni run's RUN_CHUNK


def _second_core_speedup(megabytes: int = 4, rounds: int = 20) -> float:
    """Speed-up of two threads hashing (hashlib releases the GIL) over one doing the same work: ~2 when
    a second core is free now, ~1 when other processes use it (the writer thread cannot overlap)."""
    import hashlib
    import threading

    data = b"\0" * (megabytes << 20)

    def work() -> None:
        for _ in range(rounds):
            hashlib.sha256(data).digest()

    start = time.perf_counter()
    work()
    one = time.perf_counter() - start
    threads = [threading.Thread(target=work) for _ in range(2)]
    start = time.perf_counter()
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    return 2 * one / (time.perf_counter() - start)


def _rerun_cost(steps: int, repeats: int = 7) -> dict[str, float]:
    """One replica, ``steps`` steps: the wall time a user pays for saving a Rerun recording.

    Alternated ``repeats`` times, best of each (a fresh loop every time, the same seed):
    the compiled loop alone in one call (the peer); the loop alone in ``RERUN_CHUNK``-step calls;
    the loop streamed into a recording as ``turni run --rerun-save`` does it (open, then per chunk
    ``loop.run`` + ``log_trace``, then close), end to end, with the columns built in the calling thread
    (``streamed``) and in RerunLog's worker thread (``streamed_background``, overlapping the nogil
    kernel's next chunk); the same in the packed layout (``streamed_packed``: ``turni run --rerun-save
    --rerun-packed``, one entity for all series, with the worker thread as turni run has it); and the
    whole trace logged after the run (``bulk``).
    ``sdk_floor``: what rerun-sdk itself costs for these series, no loop and no RerunLog: the trace's
    columns prepared beforehand (float64), then open, one bare ``send_columns`` per entity per
    ``RERUN_CHUNK`` steps (``rr.TimeColumn`` of a numpy range; the ``Scalars`` column as one
    ``rr.components.ScalarBatch`` with its offsets, the SDK's cheapest route), close, wall and
    CPU against the loop alone; ``per_entity`` the schema's nine entities, ``packed`` one entity with
    all eleven values per step. ``per_entity/over_loop`` above 0.2 means the target cannot be met in
    that layout on this machine whatever RerunLog does.
    ``logging_over_loop`` = (streamed - alone) / alone, wall time; ``cpu_over_loop`` the
    same with the process's CPU time (all threads: the SDK's writer thread too), the cost on a machine
    without a free second core. Per phase of the streamed run: open, the log_trace calls, close.
    ``second_core_speedup_before/after``: whether a second core was free around the measurement.
    """
    t_import = time.perf_counter()
    import rerun  # noqa: F401  (a fixed cost of the first recording in a process, reported apart)

    from agents.rerun_log import RerunLog, trace_columns

    import_s = time.perf_counter() - t_import
    chunks = [(s, min(RERUN_CHUNK, steps - s)) for s in range(0, steps, RERUN_CHUNK)]

    def alone() -> tuple[float, float]:
        loop = _loop(1, PAIRS[3:4])
        w, c = time.perf_counter(), time.process_time()
        loop.run(steps, fast=True)
        return time.perf_counter() - w, time.process_time() - c

    def alone_chunked() -> tuple[float, float]:
        loop = _loop(1, PAIRS[3:4])
        trace = loop.empty_trace(steps)
        w, c = time.perf_counter(), time.process_time()
        for s, n in chunks:
            loop.run(n, trace=trace, offset=s, fast=True)
        return time.perf_counter() - w, time.process_time() - c

    def streamed(
        tmp: str, background: bool = False, packed: bool = False
    ) -> tuple[float, float, float, float, float]:
        loop = _loop(1, PAIRS[3:4])
        trace = loop.empty_trace(steps)
        w, c = time.perf_counter(), time.process_time()
        name = "packed.rrd" if packed else "streamed.rrd"
        log = RerunLog("save", Path(tmp) / name, background=background, packed=packed)
        opened = time.perf_counter()
        send = 0.0
        for s, n in chunks:
            loop.run(n, trace=trace, offset=s, fast=True)
            t = time.perf_counter()
            log.log_trace(trace, steps=slice(s, s + n))
            send += time.perf_counter() - t
        t = time.perf_counter()
        log.close()
        end = time.perf_counter()
        return end - w, time.process_time() - c, opened - w, send, end - t

    reference = _loop(1, PAIRS[3:4]).run(steps, fast=True)
    floor_columns = {p: np.ascontiguousarray(v, dtype=np.float64)
                     for p, v in trace_columns(reference, 0, slice(0, steps)).items()}  # fmt: skip
    floor_packed = np.concatenate([v.reshape(steps, -1) for v in floor_columns.values()], axis=1)

    def sdk_floor(tmp: str, packed: bool) -> tuple[float, float]:
        import rerun as rr

        series = {"packed": floor_packed} if packed else floor_columns
        w, c = time.perf_counter(), time.process_time()
        rec = rr.RecordingStream("turni-floor")
        rec.save(Path(tmp) / "floor.rrd")
        for s, n in chunks:
            index = [rr.TimeColumn("step", sequence=np.arange(s, s + n))]
            for path, values in series.items():
                part = values[s : s + n]
                k = 1 if part.ndim == 1 else part.shape[1]
                column = rr.ComponentColumn(rr.Scalars.descriptor_scalars(),
                                            rr.components.ScalarBatch(part.reshape(-1)),
                                            offsets=np.arange(0, n * k + 1, k, dtype=np.int32))  # fmt: skip
                rec.send_columns(path, indexes=index, columns=[column])
        rr.disconnect(recording=rec)
        return time.perf_counter() - w, time.process_time() - c

    def bulk(tmp: str) -> tuple[float, float]:
        loop = _loop(1, PAIRS[3:4])
        w, c = time.perf_counter(), time.process_time()
        log = RerunLog("save", Path(tmp) / "bulk.rrd")
        log.log_trace(loop.run(steps, fast=True))
        log.close()
        return time.perf_counter() - w, time.process_time() - c

    best: dict[str, tuple[float, ...]] = {}

    def keep(name: str, result: tuple[float, ...]) -> None:
        if name not in best or result[0] < best[name][0]:
            best[name] = result

    cpu: dict[str, float] = {}
    speedup_before = _second_core_speedup()
    with tempfile.TemporaryDirectory() as tmp:
        alone()  # the fast path's once-per-process self-check and caches, outside the figures
        first = streamed(tmp)[0]  # the process's first recording loads the SDK's lazy parts: apart
        for _ in range(repeats):
            for name, fn in (("alone", alone), ("alone_chunked", alone_chunked),
                             ("streamed", lambda: streamed(tmp)), ("bulk", lambda: bulk(tmp)),
                             ("background", lambda: streamed(tmp, background=True)),
                             ("packed", lambda: streamed(tmp, background=True, packed=True)),
                             ("floor_entity", lambda: sdk_floor(tmp, packed=False)),
                             ("floor_packed", lambda: sdk_floor(tmp, packed=True))):  # fmt: skip
                result = fn()
                keep(name, result)
                cpu[name] = min(cpu.get(name, np.inf), result[1])
        size = (Path(tmp) / "streamed.rrd").stat().st_size
        packed_size = (Path(tmp) / "packed.rrd").stat().st_size
    speedup_after = _second_core_speedup()
    loop_s = best["alone"][0]
    _, _, open_s, send_s, close_s = best["streamed"]
    prefix = f"loop/rerun/TurniLinear/R1/{steps}steps"
    return {
        f"{prefix}/loop_seconds": round(loop_s, 4),
        f"{prefix}/loop_in_{RERUN_CHUNK}_step_chunks_seconds": round(best["alone_chunked"][0], 4),
        f"{prefix}/streamed/seconds": round(best["streamed"][0], 4),
        f"{prefix}/streamed/logging_over_loop": round((best["streamed"][0] - loop_s) / loop_s, 3),
        f"{prefix}/streamed/cpu_over_loop": round((cpu["streamed"] - cpu["alone"]) / cpu["alone"], 3),
        f"{prefix}/streamed/open_seconds": round(open_s, 4),
        f"{prefix}/streamed/send_columns_seconds": round(send_s, 4),
        f"{prefix}/streamed/close_seconds": round(close_s, 4),
        f"{prefix}/streamed/send_columns_over_loop": round(send_s / loop_s, 3),
        f"{prefix}/streamed/recording_megabytes": round(size / 1e6, 2),
        f"{prefix}/streamed/logging_over_sdk_floor": round(
            (best["streamed"][0] - loop_s) / best["floor_entity"][0], 3
        ),
        f"{prefix}/streamed_background/seconds": round(best["background"][0], 4),
        f"{prefix}/streamed_background/logging_over_loop": round(
            (best["background"][0] - loop_s) / loop_s, 3
        ),
        f"{prefix}/streamed_background/cpu_over_loop": round(
            (cpu["background"] - cpu["alone"]) / cpu["alone"], 3
        ),
        f"{prefix}/streamed_background/close_seconds": round(best["background"][4], 4),
        f"{prefix}/streamed_packed/seconds": round(best["packed"][0], 4),
        f"{prefix}/streamed_packed/logging_over_loop": round((best["packed"][0] - loop_s) / loop_s, 3),
        f"{prefix}/streamed_packed/cpu_over_loop": round((cpu["packed"] - cpu["alone"]) / cpu["alone"], 3),
        f"{prefix}/streamed_packed/recording_megabytes": round(packed_size / 1e6, 2),
        f"{prefix}/sdk_floor/per_entity/entities": len(floor_columns),
        f"{prefix}/sdk_floor/per_entity/seconds": round(best["floor_entity"][0], 4),
        f"{prefix}/sdk_floor/per_entity/over_loop": round(best["floor_entity"][0] / loop_s, 3),
        f"{prefix}/sdk_floor/per_entity/cpu_over_loop": round(cpu["floor_entity"] / cpu["alone"], 3),
        f"{prefix}/sdk_floor/packed/seconds": round(best["floor_packed"][0], 4),
        f"{prefix}/sdk_floor/packed/over_loop": round(best["floor_packed"][0] / loop_s, 3),
        f"{prefix}/sdk_floor/packed/cpu_over_loop": round(cpu["floor_packed"] / cpu["alone"], 3),
        f"{prefix}/target_logging_over_loop": 0.2,
        f"{prefix}/bulk_after_run/logging_over_loop": round((best["bulk"][0] - loop_s) / loop_s, 3),
        f"{prefix}/bulk_after_run/cpu_over_loop": round((cpu["bulk"] - cpu["alone"]) / cpu["alone"], 3),
        f"{prefix}/import_rerun_seconds": round(import_s, 4),
        f"{prefix}/streamed/first_in_process_extra_seconds": round(first - best["streamed"][0], 4),
        f"{prefix}/repeats": repeats,
        f"{prefix}/second_core_speedup_before": round(speedup_before, 2),
        f"{prefix}/second_core_speedup_after": round(speedup_after, 2),
    }


def _rerun_cost_ir(steps: int, repeats: int = 3) -> dict[str, float]:
    """TurniIR-v0 (the per-step loop: pymunk, IR ray casts), one replica with sensors traced: the loop
    alone against loop + a saved recording with the arena, the robot, the 20 sensor series and the IR
    rays (``turni run --env TurniIR-v0 --rerun-save``), best of ``repeats`` alternated, wall time."""
    from agents.controllers import turni
    from agents.loop import build_loop
    from agents.rerun_log import RerunLog

    def loop():  # noqa: ANN202
        lp = build_loop("TurniIR-v0", turni(), ["farlimit"], ["backmodel"], [0])
        lp.record_sensors = True
        return lp

    alone, logged = np.inf, np.inf
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(repeats):
            lp = loop()
            start = time.perf_counter()
            lp.run(steps)
            alone = min(alone, time.perf_counter() - start)
            lp = loop()
            start = time.perf_counter()
            log = RerunLog("save", Path(tmp) / "ir.rrd", world=True, arena_size=lp.world.arena_size,
                           sensors=True, geometry=getattr(lp.world, "geometry", None))  # fmt: skip
            log.log_trace(lp.run(steps))
            log.close()
            logged = min(logged, time.perf_counter() - start)
    prefix = f"loop/rerun/TurniIR/R1/{steps}steps"
    return {
        f"{prefix}/loop_seconds": round(alone, 4),
        f"{prefix}/with_recording_seconds": round(logged, 4),
        f"{prefix}/logging_over_loop": round((logged - alone) / alone, 3),
    }


class SixMotorWorld:
    """A 6-motor, 6-sensor linear body for the benchmark (the :class:`agents.world.World` protocol):
    ``x = A y + 0.05 xi`` with a fixed well-conditioned A, all R replicas in one numpy step."""

    has_pose = False
    n_motors = n_obs = 6

    def __init__(self, R: int) -> None:
        self.R = R
        self.A = np.eye(6) + 0.2 * np.eye(6, k=1)

    def reset(self, seeds: list[int]) -> np.ndarray:
        self.rng = np.random.default_rng(list(seeds))
        return np.zeros((self.R, 6))

    def step(self, y: np.ndarray) -> tuple[np.ndarray, None]:
        return y @ self.A.T + 0.05 * self.rng.standard_normal((self.R, 6)), None


def _bodies(quick: bool) -> dict[str, float]:
    """The loop's overhead over the env alone at R = 25, and the n = 6 linear world's agent-steps/s."""
    from agents.controllers import make_controller
    from agents.loop import build_loop
    from agents.params import ModelParams
    from agents.world import make_world

    R, steps = 25, 100 if quick else 1000
    mlp = ModelParams(hidden=10, model_inputs="action+obs")
    out: dict[str, float] = {}
    envs = ["TurniIR-v0"]
    try:
        import mujoco  # noqa: F401

        envs.append("Reacher-v5")
    except ImportError:
        out["loop/bodies/Reacher-v5/skipped_without_the_mujoco_extra"] = 1.0
    for env in envs:
        world = make_world(env, R)
        controller = make_controller("turni", n_motors=world.n_motors)
        commands = controller.sequence(0, steps)
        for fast in (False, True):  # warm: the numba caches and the fast path's self-check
            build_loop(env, "turni", "farlimit", "backmodel", list(range(R)), model_params=mlp).run(
                20, fast=fast
            )
        alone = np.inf
        loop_s = {False: np.inf, True: np.inf}
        for _ in range(1 if quick else 3):  # alternated: a slow moment of the machine hits all three
            world.reset(list(range(R)))
            start = time.perf_counter()
            for k in range(steps):
                world.step(np.broadcast_to(commands[k], (R, world.n_motors)))
            alone = min(alone, time.perf_counter() - start)
            for fast in (False, True):
                loop = build_loop(env, "turni", "farlimit", "backmodel", list(range(R)), model_params=mlp)
                start = time.perf_counter()
                loop.run(steps, fast=fast)
                loop_s[fast] = min(loop_s[fast], time.perf_counter() - start)
        prefix = f"loop/bodies/{env}/R{R}"
        out[f"{prefix}/env_alone_seconds_per_1000_steps"] = round(alone * 1000 / steps, 3)
        for fast, name in ((True, "fast"), (False, "reference")):
            out[f"{prefix}/{name}/loop_seconds_per_1000_steps"] = round(loop_s[fast] * 1000 / steps, 3)
            out[f"{prefix}/{name}/loop_over_env_alone"] = round(loop_s[fast] / alone, 3)
    for fast in (False, True):  # warm: det's compiled kernel for 6 motors, the fast path's self-check
        build_loop(SixMotorWorld(2), "turni", "farlimit", "backmodel", [0, 1]).run(20, fast=fast)
    for n_rep in (1, 10, 100, 1000) if not quick else (1, 100):
        n_steps = max(200, min(5000, 200000 // n_rep)) if not quick else 200
        best = {False: np.inf, True: np.inf}
        for _ in range(1 if quick else 2):
            for fast in (False, True):
                loop = build_loop(SixMotorWorld(n_rep), "turni", "farlimit", "backmodel", list(range(n_rep)))
                start = time.perf_counter()
                loop.run(n_steps, fast=fast)
                best[fast] = min(best[fast], time.perf_counter() - start)
        prefix = f"loop/bodies/six_motor_linear/R{n_rep}"
        for fast, name in ((True, "fast"), (False, "reference")):
            out[f"{prefix}/{name}/agent_steps_per_s"] = round(n_rep * n_steps / best[fast], 1)
        out[f"{prefix}/fast_over_reference"] = round(best[False] / best[True], 2)
    return out


def run(quick: bool = False) -> dict[str, float]:
    seeds = 25
    R = seeds * len(PAIRS)
    steps = 1000 if quick else 20000
    ref_steps = steps  # the same run: the cost per step changes along a run (shift iterations)
    _timed(2, 50, True)  # compile / load the numba caches and run the self-check outside the timing
    _timed(2, 50, False)
    _timed(2, 50, True, "linesearch")
    fast, ref, fast_ls, fast_2 = np.inf, np.inf, np.inf, np.inf
    for _ in range(1 if quick else 3):  # alternated: a slow moment of the machine hits all four
        fast = min(fast, _timed(seeds, steps, True))
        fast_2 = min(fast_2, _timed(seeds, steps, True, threads=2))
        fast_ls = min(fast_ls, _timed(seeds, steps, True, "linesearch"))
        ref = min(ref, _timed(seeds, ref_steps, False))
    fast_rate = R * steps / fast
    ref_rate = R * ref_steps / ref
    ls_rate = R * steps / fast_ls
    prefix = f"loop/TurniLinear/R{R}"
    out = {
        f"{prefix}/fast/agent_steps_per_s": round(fast_rate, 1),
        f"{prefix}/reference/agent_steps_per_s": round(ref_rate, 1),
        f"{prefix}/fast_over_reference": round(fast_rate / ref_rate, 2),
        f"{prefix}/fast/seconds_for_2.5M_agent_steps": round(2.5e6 / fast_rate, 2),
        f"{prefix}/reference/seconds_for_2.5M_agent_steps": round(2.5e6 / ref_rate, 2),
        f"{prefix}/fast+2threads/seconds_for_2.5M_agent_steps": round(2.5e6 / (R * steps / fast_2), 2),
        f"{prefix}/fast+2threads_speedup": round(fast / fast_2, 3),
        f"{prefix}/fast+linesearch/agent_steps_per_s": round(ls_rate, 1),
        f"{prefix}/fast+linesearch/seconds_for_2.5M_agent_steps": round(2.5e6 / ls_rate, 2),
        f"{prefix}/fast+linesearch_over_fast": round(ls_rate / fast_rate, 3),
        f"{prefix}/physical_limit/memory_seconds_for_2.5M_agent_steps": round(
            2.5e6 * AGENT_STEP_BYTES / _bandwidth(), 4
        ),
        f"{prefix}/physical_limit/compute_seconds_for_2.5M_agent_steps_at_3Gflops": round(
            2.5e6 * AGENT_STEP_FLOPS / SCALAR_FLOPS_PER_S, 4
        ),
    }
    for method in ("loop", "linesearch"):
        out[f"{prefix}/backmodel/{method}/mean_shift_iterations_at_end"] = round(
            _iterations(seeds, steps, method), 3
        )
    out.update(_scaling(quick))
    out.update(_rerun_cost(20000 if quick else 200000))
    out.update(_rerun_cost_ir(500 if quick else 2000))
    out.update(_bodies(quick))
    return out


if __name__ == "__main__":  # pragma: no cover
    for key, value in run(quick=False).items():
        print(f"{key:60s} {value}")
