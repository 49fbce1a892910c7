"""The compiled learning step of :class:`agents.learning.LearningController` for two sensors and the
linear model x = W y of eq. 6.3 (TurniLinear-v0 and Turni-v0's defaults).

The same formulas as :func:`agents.learning.prediction_gradient` and
:func:`agents.learning.homeokinesis_gradient` written out per replica, with the 2x2 solve of
(L L^T + lambda I) v = xi in closed form; it agrees with the numpy functions to rounding
(tests/agents/test_learning_controller.py) and saves the ~20 numpy calls per step that made the
learnt-controller loop ~2x slower than the fixed one at R = 125 (``turni bench --only controller``).
"""

from __future__ import annotations

import math

import numba
import numpy as np


@numba.njit(cache=True, inline="always")
def _clip(a: float, c: float) -> float:
    return min(max(a, -c), c)


@numba.njit(cache=True)
def step_linear2(homeo, xi_fixed, C, h, u, x, W, reg, eps, eps_h, clip, E):  # noqa: ANN001, ANN201
    """One step for R replicas, in place: C (R, 2, 2), h (R, 2); u, x (R, 2); W (R, 4) the model's flat
    weights (W[r, 2 i + j]: input y_i -> output x_j); E (R,) receives the error."""
    gC = np.empty((2, 2))
    for r in range(C.shape[0]):
        m11, m12, m21, m22 = W[r, 0], W[r, 2], W[r, 1], W[r, 3]  # M[j, i] = W[r, 2 i + j]
        y1 = math.tanh(C[r, 0, 0] * u[r, 0] + C[r, 0, 1] * u[r, 1] + h[r, 0])
        y2 = math.tanh(C[r, 1, 0] * u[r, 0] + C[r, 1, 1] * u[r, 1] + h[r, 1])
        g1, g2 = 1.0 - y1 * y1, 1.0 - y2 * y2
        xi1 = x[r, 0] - (m11 * y1 + m12 * y2)
        xi2 = x[r, 1] - (m21 * y1 + m22 * y2)
        if not homeo:  # prediction: E = |xi|^2
            E[r] = xi1 * xi1 + xi2 * xi2
            gz1 = -2.0 * g1 * (m11 * xi1 + m21 * xi2)
            gz2 = -2.0 * g2 * (m12 * xi1 + m22 * xi2)
            gC[0, 0], gC[0, 1], gC[1, 0], gC[1, 1] = (
                gz1 * u[r, 0],
                gz1 * u[r, 1],
                gz2 * u[r, 0],
                gz2 * u[r, 1],
            )
        else:  # homeokinesis: E = xi^T (L L^T + reg I)^-1 xi, L = M G' C
            a11, a12, a21, a22 = m11 * g1, m12 * g2, m21 * g1, m22 * g2  # M G'
            L11 = a11 * C[r, 0, 0] + a12 * C[r, 1, 0]
            L12 = a11 * C[r, 0, 1] + a12 * C[r, 1, 1]
            L21 = a21 * C[r, 0, 0] + a22 * C[r, 1, 0]
            L22 = a21 * C[r, 0, 1] + a22 * C[r, 1, 1]
            q11 = L11 * L11 + L12 * L12 + reg
            q12 = L11 * L21 + L12 * L22
            q22 = L21 * L21 + L22 * L22 + reg
            det = q11 * q22 - q12 * q12
            v1 = (q22 * xi1 - q12 * xi2) / det
            v2 = (q11 * xi2 - q12 * xi1) / det
            E[r] = xi1 * v1 + xi2 * v2
            w1, w2 = L11 * v1 + L21 * v2, L12 * v1 + L22 * v2  # L^T v
            b1, b2 = m11 * v1 + m21 * v2, m12 * v1 + m22 * v2  # M^T v
            cw1 = C[r, 0, 0] * w1 + C[r, 0, 1] * w2
            cw2 = C[r, 1, 0] * w1 + C[r, 1, 1] * w2
            i1 = -2.0 * y1 * b1 * cw1
            i2 = -2.0 * y2 * b2 * cw2
            if not xi_fixed:
                i1 += b1
                i2 += b2
            gz1, gz2 = -2.0 * g1 * i1, -2.0 * g2 * i2
            gC[0, 0] = gz1 * u[r, 0] - 2.0 * g1 * b1 * w1
            gC[0, 1] = gz1 * u[r, 1] - 2.0 * g1 * b1 * w2
            gC[1, 0] = gz2 * u[r, 0] - 2.0 * g2 * b2 * w1
            gC[1, 1] = gz2 * u[r, 1] - 2.0 * g2 * b2 * w2
        for i in range(2):
            for k in range(2):
                C[r, i, k] -= _clip(eps * gC[i, k], clip)
        h[r, 0] -= _clip(eps_h * gz1, clip)
        h[r, 1] -= _clip(eps_h * gz2, clip)


@numba.njit(cache=True)
def command(C, h, u, y):  # noqa: ANN001, ANN201
    """y = tanh(C u + h) for R replicas: C (R, 2, n), h (R, 2), u (R, n) -> y (R, 2) in place."""
    for r in range(C.shape[0]):
        for i in range(2):
            z = h[r, i]
            for k in range(C.shape[2]):
                z += C[r, i, k] * u[r, k]
            y[r, i] = math.tanh(z)
