"""The compiled steps of :class:`agents.learning.LearningController` for linear models, any number of
motors m and sensors n: TurniLinear-v0, Turni-v0 and TurniIR-v0 (2 x 10) all run here.

``step_linear`` is :func:`agents.learning.prediction_gradient` / :func:`agents.learning.homeokinesis_gradient`
for the model x' = A y + S x + b written out per replica, with (L L^T + lambda I) v = xi solved by a
Cholesky factorisation; ``learn_model`` is the own model's step (Sox's), ``command`` y = tanh(C u + h).
They agree with the numpy functions to rounding (tests/agents/test_learning_controller.py) and save
the ~20 numpy calls per step that made the learnt-controller loop slower than the fixed one
(``turni bench --only controller``).
"""

from __future__ import annotations

import math

import numba
import numpy as np


@numba.njit(cache=True, inline="always")
def _clip(a: float, c: float) -> float:
    return min(max(a, -c), c)


@numba.njit(cache=True)
def step_linear(homeo, xi_fixed, s_loop, C, h, u, xm, A, S, b, x, reg, eps, eps_h, clip, E):  # noqa: ANN001, ANN201
    """One step for R replicas, in place: C (R, m, n), h (R, m); u (R, n) the last command's input,
    xm (R, n) the model's sensor input, x (R, n) the sensor values that followed; the model
    x' = A y + S xm + b with A (R, n, m), S (R, n, n), b (R, n); ``s_loop``: L = A G' C + S (Sox's
    timing), else L = A G' C; E (R,) receives the error."""
    R, m, n = C.shape
    y, gp, a, cw, gz = np.empty(m), np.empty(m), np.empty(m), np.empty(m), np.empty(m)
    xi, v, w = np.empty(n), np.empty(n), np.empty(n)
    L, Q = np.empty((n, n)), np.empty((n, n))
    gC = np.empty((m, n))
    for r in range(R):
        for i in range(m):
            z = h[r, i]
            for k in range(n):
                z += C[r, i, k] * u[r, k]
            y[i] = math.tanh(z)
            gp[i] = 1.0 - y[i] * y[i]
        for j in range(n):
            p = b[r, j]
            for i in range(m):
                p += A[r, j, i] * y[i]
            for k in range(n):
                p += S[r, j, k] * xm[r, k]
            xi[j] = x[r, j] - p
        if not homeo:  # prediction: E = |xi|^2
            e = 0.0
            for j in range(n):
                e += xi[j] * xi[j]
            E[r] = e
            for i in range(m):
                s = 0.0
                for j in range(n):
                    s += A[r, j, i] * xi[j]
                gz[i] = -2.0 * gp[i] * s
                for k in range(n):
                    gC[i, k] = gz[i] * u[r, k]
        else:  # homeokinesis: E = xi^T (L L^T + reg I)^-1 xi
            for j in range(n):
                for k in range(n):
                    s = S[r, j, k] if s_loop else 0.0
                    for i in range(m):
                        s += A[r, j, i] * gp[i] * C[r, i, k]
                    L[j, k] = s
            for j in range(n):  # Q = L L^T + reg I (lower triangle), then its Cholesky factor in place
                for q in range(j + 1):
                    s = reg if q == j else 0.0
                    for k in range(n):
                        s += L[j, k] * L[q, k]
                    Q[j, q] = s
            for j in range(n):
                s = Q[j, j]
                for k in range(j):
                    s -= Q[j, k] * Q[j, k]
                Q[j, j] = math.sqrt(s)
                for q in range(j + 1, n):
                    s = Q[q, j]
                    for k in range(j):
                        s -= Q[q, k] * Q[j, k]
                    Q[q, j] = s / Q[j, j]
            for j in range(n):  # forward: Lc t = xi
                s = xi[j]
                for k in range(j):
                    s -= Q[j, k] * v[k]
                v[j] = s / Q[j, j]
            for j in range(n - 1, -1, -1):  # backward: Lc^T v = t
                s = v[j]
                for k in range(j + 1, n):
                    s -= Q[k, j] * v[k]
                v[j] = s / Q[j, j]
            e = 0.0
            for j in range(n):
                e += xi[j] * v[j]
            E[r] = e
            for k in range(n):  # w = L^T v
                s = 0.0
                for j in range(n):
                    s += L[j, k] * v[j]
                w[k] = s
            for i in range(m):
                s = 0.0
                for j in range(n):
                    s += A[r, j, i] * v[j]
                a[i] = s  # A^T v
                s = 0.0
                for k in range(n):
                    s += C[r, i, k] * w[k]
                cw[i] = s  # C w
                inner = -2.0 * y[i] * a[i] * cw[i]
                if not xi_fixed:
                    inner += a[i]
                gz[i] = -2.0 * gp[i] * inner
                for k in range(n):
                    gC[i, k] = gz[i] * u[r, k] - 2.0 * gp[i] * a[i] * w[k]
        for i in range(m):
            for k in range(n):
                C[r, i, k] -= _clip(eps * gC[i, k], clip)
            h[r, i] -= _clip(eps_h * gz[i], clip)


@numba.njit(cache=True)
def learn_model(A, S, b, y, xm, x, eps, clip, extended):  # noqa: ANN001, ANN201
    """Sox's model step for R replicas, in place: xi = x - (A y + S xm + b); A += clip(eps xi y^T),
    and with ``extended`` S += clip(eps xi xm^T), b += clip(eps xi); A (R, n, m), S (R, n, n), b (R, n)."""
    R, n, m = A.shape
    xi = np.empty(n)
    for r in range(R):
        for j in range(n):
            p = b[r, j]
            for i in range(m):
                p += A[r, j, i] * y[r, i]
            for k in range(n):
                p += S[r, j, k] * xm[r, k]
            xi[j] = x[r, j] - p
        for j in range(n):
            for i in range(m):
                A[r, j, i] += _clip(eps * xi[j] * y[r, i], clip)
            if extended:
                for k in range(n):
                    S[r, j, k] += _clip(eps * xi[j] * xm[r, k], clip)
                b[r, j] += _clip(eps * xi[j], clip)


@numba.njit(cache=True)
def command(C, h, u, y):  # noqa: ANN001, ANN201
    """y = tanh(C u + h) for R replicas: C (R, m, n), h (R, m), u (R, n) -> y (R, m) in place."""
    for r in range(C.shape[0]):
        for i in range(C.shape[1]):
            z = h[r, i]
            for k in range(C.shape[2]):
                z += C[r, i, k] * u[r, k]
            y[r, i] = math.tanh(z)
