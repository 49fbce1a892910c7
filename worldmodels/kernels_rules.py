"""numba kernels of the learning rules: BACKPROP (Alg. 1), BACKMODELGIANT (Alg. 3), the layer-wise
BACKMODEL family (Alg. 4, §4.5.3) and BACKMODELSIM (§4.5.2); one online step per replica per pattern.

``learn_kernel`` runs S steps for each active replica (replica-major: replica r's S steps, then r+1),
reading the pattern stream X (S, R, n_in), T (S, R, n_out). Interpretation choices are marked
``# choice:`` (docs/interpretation/worldmodels.md).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from worldmodels.kernels import (
    R_BACKMODEL,
    R_BACKPROP,
    R_FULLBP,
    R_GIANT,
    R_SIM,
    T_SIZE,
    T_UOFF,
    _backward,
    _clip,
    _error,
    _forward,
    _hit,
    _out_delta,
    _set_input,
    _shift_loop,
    _update,
    _update_all,
)
from worldmodels.params import (
    P_DAMPING,
    P_DECAY,
    P_EPS0,
    P_EPS_MAX,
    P_EPS_MIN,
    P_ETA,
    P_FLAT,
    P_GAMMA,
    P_MAX_ITER,
    P_MOMENTUM,
    P_MU,
    P_TAKE_BACK,
    P_TAU,
)


@numba.njit(cache=True)
def _backprop_step(W, M, r, tab, bv, A, Z, D, x, y, p):
    """Alg. 1 at (x, y); returns E before the update."""
    L = tab.shape[0] - 1
    _set_input(A, Z, x, tab[0, T_SIZE])
    _forward(W, r, tab, bv, A, Z, 0, L)
    err = _error(A, tab, L, y)
    _out_delta(A, D, tab, L, y, p[P_FLAT])
    _backward(W, r, tab, A, D, 1, L, p[P_FLAT])
    _update_all(W, M, r, tab, bv, A, D, p)
    return err


@numba.njit(cache=True)
def _giant_step(W, M, r, tab, bv, B, x, y, p, v_out):
    """Alg. 3: shift the inputs, learn with the virtual inputs (eq. 4.26), then BACKPROP at (x, y)."""
    A, Z, D, Abak = B[0], B[1], B[2], B[3]
    L, n0 = tab.shape[0] - 1, tab[0, T_SIZE]
    _set_input(A, Z, x, n0)
    _forward(W, r, tab, bv, A, Z, 0, L)
    err = _error(A, tab, L, y)
    _out_delta(A, D, tab, L, y, p[P_FLAT])
    _backward(W, r, tab, A, D, 0, L, p[P_FLAT])
    vnew = B[4]
    it, F, e0 = _shift_loop(W, r, tab, bv, A, Z, D, Abak, v_out, vnew, y, 0, L, p)
    _update_all(W, M, r, tab, bv, A, D, p)  # A, D are at the virtual input: eq. 4.26
    _backprop_step(W, M, r, tab, bv, A, Z, D, x, y, p)  # "Additional BACKPROP step" (§4.5.1)
    return it, err, _hit(it, F, e0, p)


@numba.njit(cache=True)
def _layerwise_step(W, M, r, tab, bv, B, x, y, p, v_out, variant):
    """Alg. 4: BACKMODELGIANT on each 2-layer sub-network, output layer first; the virtual
    activations of layer l-1 become the targets of the sub-network below (§4.4.1)."""
    A, Z, D, Abak, vbuf, vnew, tgt, Aorig, Zorig, Dpre = (
        B[0],
        B[1],
        B[2],
        B[3],
        B[4],
        B[5],
        B[6],
        B[7],
        B[8],
        B[9],
    )
    L, n0 = tab.shape[0] - 1, tab[0, T_SIZE]
    flat = p[P_FLAT]
    _set_input(A, Z, x, n0)
    _forward(W, r, tab, bv, A, Z, 0, L)
    err = _error(A, tab, L, y)
    U = A.shape[0]
    for u in range(U):
        Aorig[u] = A[u]
        Zorig[u] = Z[u]
    for j in range(tab[L, T_SIZE]):
        tgt[j] = y[j]
    total, hit = 0, False
    for l in range(L, 0, -1):
        ul, nl = tab[l, T_UOFF], tab[l, T_SIZE]
        ui, ni = tab[l - 1, T_UOFF], tab[l - 1, T_SIZE]
        _out_delta(A, D, tab, l, tgt, flat)
        # choice: BACKMODEL's local BP step uses the error of this sub-network before its shift and
        # before its virtual-input update ("obtained before starting to shift", §4.5.3)
        for j in range(nl):
            Dpre[ul + j] = D[ul + j]
        _backward(W, r, tab, A, D, l - 1, l, flat)
        it, F, e0 = _shift_loop(W, r, tab, bv, A, Z, D, Abak, vbuf, vnew, tgt, l - 1, l, p)
        total += it
        hit = hit or _hit(it, F, e0, p)
        _update(W, M, r, tab, bv, A, D, l, p[P_ETA], p[P_MOMENTUM], p[P_DECAY])  # eq. 4.26
        if variant == R_BACKMODEL:
            _update(W, M, r, tab, bv, Aorig, Dpre, l, p[P_ETA], p[P_MOMENTUM], p[P_DECAY])
        if l > 1:
            for i in range(ni):  # nominal value of layer l-1: its virtual activation (Alg. 4 line 14)
                tgt[i] = A[ui + i]
        else:
            for i in range(n0):
                v_out[i] = vbuf[i]
        for u in range(ui, ul + nl):  # restore the sub-network's activations (Alg. 4 line 15)
            A[u] = Aorig[u]
            Z[u] = Zorig[u]
    if variant == R_FULLBP:
        _backprop_step(W, M, r, tab, bv, A, Z, D, x, y, p)
    return total, err, hit


@numba.njit(cache=True)
def _sim_step(W, r, tab, bv, B, Wbak, W0, x, y, p, v):
    """§4.5.2 BACKMODELSIM: shift the inputs and change the weights together (plain eq. 3.5 steps)
    until eq. 4.7 holds or max_iter, then take back the fraction take_back of the weight change."""
    A, Z, D, Abak, vnew = B[0], B[1], B[2], B[3], B[5]
    L, n0, P = tab.shape[0] - 1, tab[0, T_SIZE], W.shape[1]
    gamma, eta, flat = p[P_GAMMA], p[P_ETA], p[P_FLAT]
    eps, eps_min, eps_max, mu, tau = p[P_EPS0], p[P_EPS_MIN], p[P_EPS_MAX], p[P_MU], p[P_TAU]
    max_iter = int(p[P_MAX_ITER])
    _set_input(A, Z, x, n0)
    _forward(W, r, tab, bv, A, Z, 0, L)
    err = _error(A, tab, L, y)
    _out_delta(A, D, tab, L, y, flat)
    _backward(W, r, tab, A, D, 0, L, flat)
    for q in range(P):
        W0[q] = W[r, q]
    for i in range(n0):
        v[i] = 0.0
    F, e0, it = err, err, 0
    U = A.shape[0]
    while it < max_iter and F > 0.0 and gamma * e0 < F:
        it += 1
        for q in range(P):
            Wbak[q] = W[r, q]
        for u in range(U):
            Abak[u] = A[u]
        for l in range(1, L + 1):  # the weight step at the current (virtual) point, no momentum/decay
            _update(W, W, r, tab, bv, A, D, l, eta, 0.0, 0.0)
        for i in range(n0):
            vnew[i] = v[i] + eps * D[i]
            A[i] = x[i] + vnew[i]
        _forward(W, r, tab, bv, A, Z, 0, L)
        F_new = _error(A, tab, L, y)
        if F_new < F:
            eps = _clip(eps * math.exp(tau * (F_new / F - mu)), eps_min, eps_max)  # eq. 4.27
            for i in range(n0):
                v[i] = vnew[i]
            F = F_new
            _out_delta(A, D, tab, L, y, flat)
            _backward(W, r, tab, A, D, 0, L, flat)
        else:  # choice: as in the shift loop, reject the step (weights and shift) and shrink eps
            for q in range(P):
                W[r, q] = Wbak[q]
            for u in range(U):
                A[u] = Abak[u]
            eps = (
                eps_min
                if not math.isfinite(F_new)
                else _clip(eps / (1.0 + math.sqrt(F_new / F)), eps_min, eps_max)
            )
    keep = 1.0 - p[P_TAKE_BACK]
    for q in range(P):
        W[r, q] = W0[q] + keep * (W[r, q] - W0[q])
    return it, err, it >= max_iter and gamma * e0 < F


@numba.njit(cache=True)
def learn_kernel(rule, W, M, tab, bv, prm, X, T, active, V, ITER, ERR, HIT):
    """S online steps of ``rule`` per active replica: X (S, R, n_in), T (S, R, n_out), active (R,).
    Writes V (S, R, n_in) input shifts, ITER (S, R) shift iterations, ERR (S, R) squared error E before
    each step at the real input, HIT (S, R) whether max_iter was hit; inactive replicas are untouched
    (V = 0, ITER = 0, ERR = nan, HIT = False)."""
    S, R = X.shape[0], X.shape[1]
    L, P = tab.shape[0] - 1, W.shape[1]
    U = tab[L, T_UOFF] + tab[L, T_SIZE]
    B = np.zeros((10, U))  # A, Z, D, Abak, v, vnew, target, Aorig, Zorig, Dpre (U >= any layer size)
    Wbak, W0 = np.empty(P), np.empty(P)
    for r in range(R):
        p = prm[r]
        damp = 1.0 - p[P_DAMPING]
        for s in range(S):
            V[s, r, :] = 0.0
            if not active[r]:
                ITER[s, r], ERR[s, r], HIT[s, r] = 0, np.nan, False
                continue
            it, hit = 0, False
            if rule == R_BACKPROP:
                err = _backprop_step(W, M, r, tab, bv, B[0], B[1], B[2], X[s, r], T[s, r], p)
            elif rule == R_GIANT:
                it, err, hit = _giant_step(W, M, r, tab, bv, B, X[s, r], T[s, r], p, V[s, r])
            elif rule == R_SIM:
                it, err, hit = _sim_step(W, r, tab, bv, B, Wbak, W0, X[s, r], T[s, r], p, V[s, r])
            else:
                it, err, hit = _layerwise_step(W, M, r, tab, bv, B, X[s, r], T[s, r], p, V[s, r], rule)
            if damp != 1.0:  # §6.2.1 weight damping, once per learning step
                for q in range(P):
                    W[r, q] *= damp
            ITER[s, r], ERR[s, r], HIT[s, r] = it, err, hit
