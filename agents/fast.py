"""The compiled path of the loop (numba): what it covers, and why.

The reference loop (:meth:`agents.loop.SensorimotorLoop._steps`) pays ~55 µs of Python and numpy call
overhead per step, whatever R is (a dozen numpy calls for the pattern, the shift norm, the strategy mix
and det, plus the learner's own numba call). Two compiled paths replace that part; both call
``worldmodels``' own kernels (``learn_kernel`` with one pattern per replica, Learner.kernel_args() giving
its leading arguments; ``jacobian_kernel`` for the MLP's det), never a second learner:

* **The chunk kernel** (:func:`run_fast`, :func:`eligible`): TurniLinear-v0, a sine controller, the
  linear model of y (eq. 6.3; the world has two motors). A whole chunk of steps per replica in compiled
  code, the world too: eq. 6.1 on noise pulled from the env's own noise stream (so the values are the
  env's). Per step, one ``learn_kernel`` call learns all replicas of a rule group, then each replica's
  strategy and world step follow in the same compiled loop; ``threads`` > 1 runs parts of the replicas
  in threads (the kernel releases the GIL).
* **The per-step kernel** (:mod:`agents.fast_step`: ``StepAgent``, ``step_eligible``): every other
  body, whose world steps in Python anyway (TurniIR-v0 and Turni-v0 in pymunk, any Gymnasium env through
  :class:`agents.world.GymWorld`, MuJoCo's included, a user's World, TurniLinear-v0 with the MLP): any
  n motors (up to ``MAX_MOTORS``, 128) and m sensors, the linear model or the MLP, ``action`` or
  ``action+obs`` inputs, the residual model, sine controllers, policies and other controllers that do
  not learn. One call per rule group and step does steps 2-4 of the loop for all the group's replicas
  (the pattern, ``learn_kernel``, the shift norm, the strategy mix, the diverged replicas' zero command)
  and det at the new input (:func:`agents.model.motor_det_kernel`'s block or singular values); the
  world's step, the episode ends and the traces of sensors, poses and contacts stay in
  :meth:`~agents.loop.SensorimotorLoop._steps`, the reference loop's own code. Step t = 0 (nothing
  learnt yet) is the reference step.

Not compiled: the learnt controller (agents.learning; it takes its own step between the model's step
and its command, with the model after its step): the reference loop runs.

Every operation is the reference path's, in the same order and in float64 (the shift norm in numpy's
summation order, ``agents.fast_step._sum_squares``), so the paths give bit-identical traces
(tests/agents/test_loop.py, tests/agents/test_fast_bodies.py: 1, 2, 3, 6 and 9 motors, every model,
strategy and rule); the reference path stays as the specification. Why numba: the learners are numba
kernels already (worldmodels), and a compiled caller calls them without Python in between; the
per-step work is scalar code over tiny arrays (2-20 values per replica), which numpy pays per call and
numba does not.
"""

from __future__ import annotations

import contextlib
import math
import sys
import warnings
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import numba
import numpy as np

from agents.controllers import SineController
from agents.model import WorldModel
from agents.strategies import FAR, FARADAPT, MIDDLE, StrategyParams
from agents.types import Trace
from agents.world import LinearWorld

learn_kernel: Any  # numba's Dispatcher, or None when worldmodels' kernels cannot be imported
try:  # worldmodels' public kernel entry (Learner.kernel_args() gives its leading arguments); self-checked
    from worldmodels import KernelArgs, learn_kernel
except ImportError:  # pragma: no cover - the reference loop still works
    learn_kernel = None

CHUNK = 4096  # steps per kernel call (noise pulled from the env per chunk)
OUTPUTS = ("det", "shift_norm", "active", "threshold", "error", "y", "forward", "turn")  # kernel order


def eligible(loop: Any) -> bool:
    """Whether the chunk kernel applies: TurniLinear-v0, a sine controller, the linear model of y
    (eq. 6.3), no sensor recording."""
    return (
        learn_kernel is not None
        and isinstance(loop.world, LinearWorld)
        and isinstance(loop.controller, SineController)
        and loop.model.linear
        and loop.model.inputs == "action"
        and not loop.record_sensors
    )


@numba.njit(cache=True)
def _clip1(a: float) -> float:
    return min(max(a, -1.0), 1.0)


@numba.njit(cache=True, nogil=True)
def _threshold(r, codes, rho, rho_adapt, gate):  # fmt: skip
    """Replica r's threshold and its trace value (agents.strategies: FARADAPT's is the adapted one; the
    gate's is the larger of the two; MIDDLE has none, but its gate's)."""
    adaptive = codes[r] == FARADAPT
    th = rho_adapt[r] if adaptive else rho[r]
    if codes[r] >= FAR:
        return th, (max(th, rho_adapt[r]) if gate[r] else th)
    return th, (rho_adapt[r] if gate[r] and codes[r] == MIDDLE else np.nan)


@numba.njit(cache=True, nogil=True)
def _mix_state(r, norm, finite, th, codes, limit, pause, beta, w_active, gate,
               counter, off, rho_adapt):  # fmt: skip
    """agents.strategies.Strategy.mix's decision for replica r: whether the virtual command is active;
    the strategy state counter, off and rho_adapt updated in place (both kernels call it)."""
    adaptive = codes[r] == FARADAPT
    switching = codes[r] >= FAR
    gate_ok = (not gate[r]) or norm > rho_adapt[r]
    above = finite and norm > th and gate_ok
    active = (above and off[r] == 0) if switching else (finite and w_active[r] < 1.0 and gate_ok)
    c = counter[r] + 1 if active else 0
    if c >= limit[r]:
        off[r] = pause[r]
        c = 0
    elif above:
        off[r] = max(off[r] - 1, 0)
    else:
        off[r] = 0
    counter[r] = c
    if (adaptive or gate[r]) and finite:
        rho_adapt[r] = (1.0 - beta[r]) * rho_adapt[r] + beta[r] * norm
    return active


@numba.njit(cache=True, nogil=True)  # nogil: parts of a batch run in threads (run_fast)
def _chunk_kernel(rule, W, M, tab, bv, prm,
                  codes, rho, limit, pause, beta, w_active, gate, counter, off, rho_adapt,
                  yk, eta, A, identity, h, t0, y_prev, x,
                  det, shift, act, thr, err, ys, fwd, trn):  # fmt: skip
    """C steps of Rg replicas of one rule group.

    yk (C, 2) controller values; eta (C, Rg, 2) noise; y_prev, x (Rg, 2) updated in place; strategy
    state counter, off, rho_adapt (Rg,) updated in place; gate (Rg,) bool, the remedy
    (StrategyParams.gate). Outputs: the trace's own rows (views (C, Rg), ys (C, Rg, 2), float32 but
    ``act``), written in place, so no per-chunk copies follow; float64 values are rounded to float32 on
    the store, as numpy's assignment rounds them.
    """
    C, Rg = yk.shape[0], W.shape[0]
    X1 = np.empty((1, Rg, 2))  # the pattern (y_{t-1}, x_t) of every replica, one learn_kernel call per step
    T1 = np.empty((1, Rg, 2))
    V1 = np.empty((1, Rg, 2))
    I1 = np.empty((1, Rg), dtype=np.int64)
    E1 = np.empty((1, Rg))
    H1 = np.empty((1, Rg), dtype=np.bool_)
    everyone = np.ones(Rg, dtype=np.bool_)
    a11, a12, a21, a22 = A[0], A[1], A[2], A[3]
    for s in range(C):
        k0, k1 = yk[s, 0], yk[s, 1]
        first = t0 + s == 0
        if not first:
            for r in range(Rg):
                X1[0, r, 0], X1[0, r, 1], T1[0, r, 0], T1[0, r, 1] = (
                    y_prev[r, 0],
                    y_prev[r, 1],
                    x[r, 0],
                    x[r, 1],
                )
            learn_kernel(rule, W, M, tab, bv, prm, X1, T1, everyone, V1, I1, E1, H1)
        for r in range(Rg):
            th, thr[s, r] = _threshold(r, codes, rho, rho_adapt, gate)
            if first:
                y0, y1 = _clip1(k0), _clip1(k1)
                shift[s, r], act[s, r], err[s, r] = 0.0, False, np.nan
            else:
                v0, v1 = V1[0, r, 0], V1[0, r, 1]
                norm = math.sqrt(v0 * v0 + v1 * v1)
                # agents.strategies.Strategy.mix, one replica
                u0, u1 = y_prev[r, 0] + v0, y_prev[r, 1] + v1
                finite = np.isfinite(norm) and np.isfinite(u0) and np.isfinite(u1)
                active = _mix_state(r, norm, finite, th, codes, limit, pause, beta, w_active, gate,
                                    counter, off, rho_adapt)  # fmt: skip
                if finite:
                    u0, u1 = _clip1(u0), _clip1(u1)
                else:
                    u0, u1 = k0, k1
                w = w_active[r] if active else 1.0
                y0 = _clip1(w * k0 + (1.0 - w) * u0)
                y1 = _clip1(w * k1 + (1.0 - w) * u1)
                shift[s, r], act[s, r], err[s, r] = norm, active, E1[0, r]
            det[s, r] = W[r, 0] * W[r, 3] - W[r, 1] * W[r, 2]
            ys[s, r, 0], ys[s, r, 1] = y0, y1
            # eq. 6.1 as the env computes it: A y + eta, saturated sensors, float32
            if identity:
                z0 = y0 + eta[s, r, 0]
                z1 = y1 + eta[s, r, 1]
            else:
                z0 = a11 * y0 + a12 * y1 + eta[s, r, 0]
                z1 = a21 * y0 + a22 * y1 + eta[s, r, 1]
            o0 = np.float32(min(max(z0, -h), h))
            o1 = np.float32(min(max(z1, -h), h))
            # (x1 + x2) / 2 and (x2 - x1) / 2 of the float32 observation, as agents.loop computes them in
            # float32: the float64 sum of two float32 values is exact, so its rounding is the float32 sum,
            # and halving is exact
            fwd[s, r] = 0.5 * (np.float64(o0) + np.float64(o1))
            trn[s, r] = 0.5 * (np.float64(o1) - np.float64(o0))
            y_prev[r, 0], y_prev[r, 1], x[r, 0], x[r, 1] = y0, y1, np.float64(o0), np.float64(o1)


_status: dict[str, bool] = {}  # per kernel ("chunk", "step"): checked in this process
# measured (2026-12-18, a fresh NUMBA_CACHE_DIR, load ~2.5 on 2 cores): the first TurniLinear-v0 run 49 s,
# then the per-step kernel's first body (TurniIR-v0, MLP) 16 s more; from the cache 1 s
COMPILE_MESSAGE = (
    "compiling (once) the numba kernels: cached on disk for later runs; ~30 s on a free core, "
    "a minute or more on a busy machine..."
)
_said: list[bool] = []  # the message is said once per process (the CLI's notice shares it)


@contextlib.contextmanager
def compile_notice(write: Callable[[str], Any] | None = None, once: bool = True) -> Iterator[None]:
    """Within the block, say :data:`COMPILE_MESSAGE` (stderr, or ``write``) when a numba kernel starts
    to compile (numba's ``numba:compile`` events); a run that loads cached kernels says nothing.
    once: at most once per process (the loop: :meth:`agents.loop.SensorimotorLoop.run` runs in it, so the
    Python API says it as the CLI does); False: once per block (the CLI's own notice), which also counts
    as said for the loop. Nested blocks (the CLI's around the loop's) say it once between them."""
    from numba.core import event

    start = len(_said)  # said by any block since this one began: not again

    class _Notice(event.Listener):
        def on_start(self, ev: Any) -> None:
            if len(_said) == start:
                _said.append(True)
                (write or (lambda m: print(m, file=sys.stderr, flush=True)))(COMPILE_MESSAGE)

        def on_end(self, ev: Any) -> None:
            pass

    if once and _said:
        yield
        return
    with event.install_listener("numba:compile", _Notice()):
        yield


def usable(kind: str = "chunk") -> bool:
    """Whether the compiled ``kind`` kernel ("chunk": :func:`run_fast`, "step": agents.fast_step)
    equals the reference loop, checked once per process and kernel (all rules and strategies, with
    and without the gate, 30 steps; "step": a 3-motor body with the residual ``action+obs`` MLP and
    with the linear model). numba's on-disk cache is keyed by this file only, so a changed
    ``worldmodels`` kernel would otherwise run stale here: on a mismatch the kernel is recompiled and
    checked again; if it still differs, or does not compile, the reference loop is used (a warning).
    A changed kernel that computes the same bits passes the check and stays stale until this file
    changes (as it did with issue 14's speed-up of the shift helpers in ``worldmodels/kernels.py``)."""
    if kind not in _status:
        _status[kind] = False  # while checking, any loop the check builds runs the reference path
        try:
            ok = _matches(kind)
            if not ok:
                if kind == "chunk":
                    _chunk_kernel.recompile()
                else:
                    from agents import fast_step

                    fast_step._step_kernel.recompile()
                ok = _matches(kind)
            reason = "its traces differ from the reference loop's"
        except Exception as err:  # e.g. a changed worldmodels kernel signature
            ok, reason = False, f"{type(err).__name__}: {err}"
        if not ok:
            warnings.warn(
                f"agents.fast is disabled ({kind} kernel), the reference loop runs instead: {reason}",
                stacklevel=2,
            )
        _status[kind] = ok
    return _status[kind]


def _matches(kind: str = "chunk") -> bool:
    from agents.controllers import turni
    from agents.fast_step import CheckWorld, StepAgent
    from agents.loop import build_loop
    from agents.params import ModelParams
    from agents.strategies import STRATEGIES
    from worldmodels import RULES

    n = 2 * len(RULES)  # every rule and strategy, the second half with the gate (the remedy)
    strategies = [STRATEGIES[i % len(STRATEGIES)] for i in range(n)]
    rules, seeds = list(RULES) * 2, list(range(n))
    sp = [StrategyParams(gate=i >= len(RULES)) for i in range(n)]
    if kind == "chunk":
        fast_loop = build_loop("TurniLinear-v0", turni(), strategies, rules, seeds, sp)
        fast = Trace.empty(30, n)
        run_fast(fast_loop, 30, fast, 0)
        ref = build_loop("TurniLinear-v0", turni(), strategies, rules, seeds, sp).run(30, fast=False)
        return all(np.array_equal(v, ref.arrays()[k], equal_nan=True) for k, v in fast.arrays().items())
    mlp = ModelParams(hidden=3, model_inputs="action+obs", residual=True)
    for params, m in ((mlp, 4), (ModelParams(), 3)):
        a, b = (
            build_loop(CheckWorld(n, 3, m), turni(n_motors=3), strategies, rules, seeds, sp, params)
            for _ in range(2)
        )
        got, ref = a._steps(30, a.empty_trace(30), 0, None, StepAgent(a)), b.run(30, fast=False)
        if not all(np.array_equal(v, ref.arrays()[k], equal_nan=True) for k, v in got.arrays().items()):
            return False
    return True


def _parts(sel: slice | np.ndarray, n: int, threads: int) -> list[tuple[slice, slice | np.ndarray]]:
    """The ``n`` replicas of a group (``sel``: its selector into the batch) cut into at most ``threads``
    contiguous parts: (the part's rows in the group's arrays, its selector into the batch)."""
    bounds = np.linspace(0, n, min(threads, n) + 1).round().astype(int)
    cuts = [slice(int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:], strict=True) if b > a]
    if isinstance(sel, slice):
        return [(c, slice(sel.start + c.start, sel.start + c.stop)) for c in cuts]
    return [(c, sel[c]) for c in cuts]


def run_fast(
    loop: Any, steps: int, trace: Trace, offset: int, progress: Any = None, threads: int = 1
) -> None:
    """Run ``steps`` steps of an eligible ``loop`` into ``trace`` rows ``offset..``; the loop advances.

    ``threads`` > 1 cuts every rule group into that many parts of replicas and runs the parts' kernels
    in threads (the kernel releases the GIL). A replica touches only its own rows of the weights, the
    strategy state and the trace, so the trace is the same bit for bit whatever ``threads`` is (tested).
    """
    world, strategy = loop.world, loop.strategy
    model: WorldModel = loop.model  # typed: its learners' kernel_args() give the kernel's first arguments
    env = world.env
    A = np.asarray(env.params.A, dtype=np.float64)
    identity = bool(env.params.A == (1.0, 0.0, 0.0, 1.0))
    h = float(env.params.obs_high)
    # per part: the learner's kernel arguments of the part's replicas, the part's selector into the batch
    jobs: list[tuple[KernelArgs, slice | np.ndarray]] = []
    for (_, _, _, learner), sel in zip(model.groups, model._contiguous, strict=True):
        rule, W, M, tab, bv, prm = learner.kernel_args()
        for rows_g, part in _parts(sel, W.shape[0], threads):  # rows of the group's arrays: views
            jobs.append((KernelArgs(rule, W[rows_g], M[rows_g], tab, bv, prm[rows_g]), part))

    def run_part(
        args: KernelArgs, sel: slice | np.ndarray, rows: slice, yk: np.ndarray, eta: np.ndarray
    ) -> None:
        counter = strategy.counter[sel].copy()
        off = strategy.off[sel].copy()
        rho_adapt = strategy._rho_adapt[sel].copy()
        y_prev = np.ascontiguousarray(loop.y_prev[sel])
        x = np.ascontiguousarray(loop.obs[sel])
        codes, rho, limit, pause, beta = (  # named, not a list: mypy can count the kernel's arguments
            a[sel].copy()
            for a in (strategy.codes, strategy.rho, strategy.limit, strategy.pause, strategy.beta)
        )
        w_active = strategy._w_active[sel].copy()
        gate = strategy.gate[sel].copy()
        # a contiguous part writes into views of the trace's rows; an interleaved one into copies
        outputs = tuple(getattr(trace, name)[rows, sel] for name in OUTPUTS)
        det, shift, act, thr, err, ys, fwd, trn = outputs  # named: mypy can count the kernel's arguments
        _chunk_kernel(
            *args,
            codes, rho, limit, pause, beta, w_active, gate, counter, off, rho_adapt,
            yk, eta[:, sel], A, identity, h, loop.t, y_prev, x, det, shift, act, thr, err, ys, fwd, trn,
        )  # fmt: skip
        if not isinstance(sel, slice):  # the outputs were copies (fancy indexing): store them
            for name, values in zip(OUTPUTS, outputs, strict=True):
                getattr(trace, name)[rows, sel] = values
        strategy.counter[sel], strategy.off[sel], strategy._rho_adapt[sel] = counter, off, rho_adapt
        loop.y_prev[sel], loop.obs[sel] = y_prev, x

    pool = ThreadPoolExecutor(threads) if threads > 1 and len(jobs) > 1 else None
    try:
        done = 0
        while done < steps:
            C = min(CHUNK, steps - done)
            yk = np.ascontiguousarray(loop.controller.sequence(loop.t, C))
            eta = env.draw_noise(C)  # the env's noise stream (its values, its order); its clock advances
            rows = slice(offset + done, offset + done + C)
            if pool is None:
                for args, sel in jobs:
                    run_part(args, sel, rows, yk, eta)
            else:  # .result() re-raises a part's error here
                for future in [pool.submit(run_part, args, sel, rows, yk, eta) for args, sel in jobs]:
                    future.result()
            loop.t += C
            done += C
            if progress is not None:
                progress(C)
    finally:
        if pool is not None:
            pool.shutdown()
