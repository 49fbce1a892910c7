"""The per-step kernel of the compiled loop (agents/fast.py's module docstring: what it covers, why).

For every body whose world steps in Python (TurniIR-v0, Turni-v0, Gymnasium envs, a user's World), any
n motors and m sensors, the linear model or the MLP, ``action`` or ``action+obs`` inputs, the residual
model: :class:`StepAgent` is called by :meth:`agents.loop.SensorimotorLoop._steps` once per step t > 0
and calls :func:`_step_kernel` once per rule group, which does steps 2-4 of the loop (the pattern,
worldmodels' ``learn_kernel``, the shift norm, the strategy mix) and det at the new input (worldmodels'
``jacobian_kernel`` for the MLP, :func:`agents.model.motor_det_kernel`), every operation the reference
step's, in the same order and in float64. The world steps in Python between two calls.
"""

from __future__ import annotations

import math
from typing import Any

import numba
import numpy as np

from agents.fast import _clip1, _mix_state, _threshold, learn_kernel
from agents.model import WorldModel, motor_det_kernel
from agents.types import Trace
from worldmodels.kernels import jacobian_kernel  # Network.jacobian's kernel (the MLP's det)

MAX_MOTORS = 128  # _sum_squares follows numpy's pairwise sum for up to one 128-value block


@numba.njit(cache=True, error_model="numpy", inline="always")
def _sum_squares(v: np.ndarray, n: int) -> float:
    """sum_q v[q]^2 of the first n values in numpy's order (``(vy * vy).sum(1)``, as agents.loop sums it):
    from 0 upwards below 8 values, else numpy's pairwise sum of one block (8 running partial sums, then
    their tree, then the rest), measured bit for bit against numpy for n = 1 .. 39, 100, 128."""
    if n < 8:
        s = 0.0
        for q in range(n):
            s += v[q] * v[q]
        return s
    p = np.empty(8)
    for j in range(8):
        p[j] = v[j] * v[j]
    q = 8
    while q < n - n % 8:
        for j in range(8):
            p[j] += v[q + j] * v[q + j]
        q += 8
    s = ((p[0] + p[1]) + (p[2] + p[3])) + ((p[4] + p[5]) + (p[6] + p[7]))
    while q < n:
        s += v[q] * v[q]
        q += 1
    return s


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _step_kernel(rule, W, M, tab, bv, prm, idx, linear, residual, with_obs, rows,
                 codes, rho, limit, pause, beta, w_active, gate, counter, off, rho_adapt,
                 yk, y_prev, x_prev, x_target, x, diverged, y,
                 i, det, shift, act, thr, err, ys):  # fmt: skip
    """Step 2-4 of agents.loop (t > 0) for the replicas ``idx`` of one rule group, and det at the new input.

    Batch arrays (R, ...), read and written at rows ``idx``: yk (R or 1, n) y_K,t (1 row: the same for
    all); y_prev (R, n), x_prev, x_target, x (R, m); diverged (R,); y (R, n) the command (written);
    strategy state counter, off, rho_adapt updated in place; trace arrays det, shift, act, thr, err (S, R),
    ys (S, R, n), row ``i`` written. rows: det's sensor block (agents.model.motor_det's ``idx``).
    """
    Rg, n, m = idx.shape[0], y.shape[1], x.shape[1]
    n_in = tab[0, 0]
    X1 = np.empty((1, Rg, n_in))  # the patterns (u_{t-1}, x_t)
    T1 = np.empty((1, Rg, m))
    V1 = np.empty((1, Rg, n_in))
    I1 = np.empty((1, Rg), dtype=np.int64)
    E1 = np.empty((1, Rg))
    H1 = np.empty((1, Rg), dtype=np.bool_)
    everyone = np.ones(Rg, dtype=np.bool_)
    for j in range(Rg):
        r = idx[j]
        for q in range(n):
            X1[0, j, q] = y_prev[r, q]
        if with_obs:
            for q in range(m):
                X1[0, j, n + q] = x_prev[r, q]
        for q in range(m):  # residual: the net's target is the change x_t - x_{t-1}
            T1[0, j, q] = x_target[r, q] - x_prev[r, q] if residual else x_target[r, q]
    learn_kernel(rule, W, M, tab, bv, prm, X1, T1, everyone, V1, I1, E1, H1)
    U = np.empty((Rg, n_in))  # the new input u_t = (y_t, x_t), det's point
    for j in range(Rg):
        r = idx[j]
        rk = r if yk.shape[0] > 1 else 0
        th, thr[i, r] = _threshold(r, codes, rho, rho_adapt, gate)
        v = V1[0, j]
        norm = math.sqrt(_sum_squares(v, n))
        # agents.strategies.Strategy.mix, one replica, n motors
        finite = np.isfinite(norm)
        for q in range(n):
            finite = finite and np.isfinite(y_prev[r, q] + v[q])
        active = _mix_state(r, norm, finite, th, codes, limit, pause, beta, w_active, gate, counter, off,
                            rho_adapt)  # fmt: skip
        w = w_active[r] if active else 1.0
        for q in range(n):
            k = yk[rk, q]
            u = _clip1(y_prev[r, q] + v[q]) if finite else k
            y[r, q] = 0.0 if diverged[r] else _clip1(w * k + (1.0 - w) * u)
            ys[i, r, q] = y[r, q]
            U[j, q] = y[r, q]
        if with_obs:
            for q in range(m):
                U[j, n + q] = x[r, q]
        shift[i, r], act[i, r], err[i, r] = norm, active, E1[0, j]
    # det of d x_hat / d y at u_t (agents.model.WorldModel.det): W's motor rows, or the net's Jacobian
    J = np.empty((Rg, m, n))
    if linear:  # W[r, q * m + o] is the weight from input q to output o
        for j in range(Rg):
            for o in range(m):
                for q in range(n):
                    J[j, o, q] = W[j, q * m + o]
    else:
        Jfull = np.empty((Rg, m, n_in))
        jacobian_kernel(W, tab, bv, U, Jfull)
        for j in range(Rg):
            for o in range(m):
                for q in range(n):
                    J[j, o, q] = Jfull[j, o, q]
    if rows.shape[0] == n and n <= 2:  # agents.model.motor_det's numpy formula
        for j in range(Rg):
            if n == 1:
                det[i, idx[j]] = J[j, rows[0], 0]
            else:
                det[i, idx[j]] = J[j, rows[0], 0] * J[j, rows[1], 1] - J[j, rows[0], 1] * J[j, rows[1], 0]
    else:
        out = np.empty(Rg)
        motor_det_kernel(J, rows, out)
        for j in range(Rg):
            det[i, idx[j]] = out[j]


def step_eligible(loop: Any) -> bool:
    """Whether the per-step kernel applies: any world, model and strategy, a controller that does not
    learn (agents.learning's controller takes its own step between the model's step and its command,
    with the model after its step) and at most :data:`MAX_MOTORS` motors."""
    return (
        learn_kernel is not None
        and not callable(getattr(loop.controller, "learn", None))
        and loop.n_motors <= MAX_MOTORS
    )


class StepAgent:
    """Steps 2-4 of the loop and det, compiled, for a loop whose world steps in Python
    (:func:`step_eligible`): :meth:`agents.loop.SensorimotorLoop._steps` calls it once per step t > 0
    (the world's step, the episode ends, the traces of sensors, poses and contacts stay there), and it
    calls :func:`_step_kernel` once per rule group. Bit-identical to the reference step (tested).

    The strategy's state arrays (counter, off, rho_adapt) are updated in place."""

    def __init__(self, loop: Any) -> None:
        model: WorldModel = loop.model
        self.R, self.n = loop.R, loop.n_motors
        n, m = model.n_motors, model.n_obs
        self.groups = [
            (learner.kernel_args(), np.asarray(idx, dtype=np.int64)) for _, idx, _, learner in model.groups
        ]
        self.flags: tuple[bool, bool, bool] = (model.linear, model.residual, model.inputs == "action+obs")
        rows = model.motor_sensors
        # det's sensor block, as agents.model.motor_det takes it: J itself if square, none (the singular
        # values) if not and the world names no motor sensors
        self.rows = np.asarray(rows if rows is not None else (range(n) if m == n else ()), dtype=np.int64)
        s = self.strategy = loop.strategy
        c = np.ascontiguousarray
        self.params = (c(s.codes), c(s.rho), c(s.limit), c(s.pause), c(s.beta), c(s._w_active), c(s.gate))
        s.counter, s.off = (np.ascontiguousarray(a, dtype=np.int64) for a in (s.counter, s.off))
        s._rho_adapt = np.ascontiguousarray(s._rho_adapt, dtype=np.float64)

    def __call__(
        self,
        i: int,
        y_K: np.ndarray,
        y_prev: np.ndarray,
        x_prev: np.ndarray,
        x_target: np.ndarray,
        x: np.ndarray,
        diverged: np.ndarray,
        trace: Trace,
    ) -> np.ndarray:
        """The command y_t (R, n) of step t; trace row i's det, shift_norm, active, threshold, error, y.

        y_K: (R, n) or (1, n) (the same for all replicas) controller values."""
        s = self.strategy
        y = np.empty((self.R, self.n))
        y_K = np.ascontiguousarray(y_K, dtype=np.float64)
        y_prev = np.ascontiguousarray(y_prev, dtype=np.float64)  # y_0 of a policy may be float32
        x_prev, x_target, x = (np.ascontiguousarray(a, dtype=np.float64) for a in (x_prev, x_target, x))
        for args, idx in self.groups:
            _step_kernel(
                *args, idx, *self.flags, self.rows, *self.params, s.counter, s.off, s._rho_adapt,
                y_K, y_prev, x_prev, x_target, x, diverged, y,
                i, trace.det, trace.shift_norm, trace.active, trace.threshold, trace.error, trace.y,
            )  # fmt: skip
        return y


class CheckWorld:
    """A small body for the self-check and the tests (the :class:`agents.world.World` protocol):
    ``n`` motors, ``m`` sensors, ``x = tanh(A y) + 0.05 xi`` with a fixed A; replica r's noise xi from
    its own seed."""

    has_pose = False

    def __init__(self, R: int, n: int = 3, m: int = 4) -> None:
        self.R, self.n_motors, self.n_obs = R, n, m
        self.A = np.cos(np.add.outer(np.arange(m), 2.0 * np.arange(n)))  # (m, n), well conditioned
        self.name = f"CheckWorld({n} motors, {m} sensors)"

    def reset(self, seeds: Any) -> np.ndarray:
        self.rngs = [np.random.default_rng(int(s)) for s in seeds]  # replica r's noise from its seed
        return np.zeros((self.R, self.n_obs))

    def step(self, y: np.ndarray) -> tuple[np.ndarray, None]:
        noise = np.stack([rng.standard_normal(self.n_obs) for rng in self.rngs])
        return np.tanh(y @ self.A.T) + 0.05 * noise, None
