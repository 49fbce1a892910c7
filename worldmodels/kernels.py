"""numba kernels: one online learning step per replica, written as scalar loops like Algorithms 1, 3, 4.

Every kernel loops over replicas r and touches only row r of the weights ``W`` (R, P), of the momentum
state ``M`` (R, P) and of the parameter table ``prm`` (R, N_PARAMS) (columns ``params.P_*``), so a replica
in a batch is bit-identical to itself run alone. The layout table ``tab`` ((L + 1, 5) int64, one row per
unit layer, built by ``NetworkSpec.table``) gives each layer's size, offset into the per-unit buffers,
activation code, bias switch and weight offset. Per-unit buffers: ``A`` activations, ``Z`` net inputs,
``D`` deltas (eq. 3.6; the factor 2 of the gradient is omitted as in eq. 3.5, so a step
``w += eta * a_i * D_j`` is ``-eta/2`` times the gradient of E, and ``v += eps * D_input`` is ``-eps/2``
times the gradient of F, eq. 4.4).

Interpretation choices (docs/interpretation/worldmodels.md) are marked ``# choice:`` below.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from worldmodels.params import (
    N_EPS_SLOTS,
    P_DAMPING,
    P_DECAY,
    P_EARLY_STOP,
    P_EPS0,
    P_EPS_LAST,
    P_EPS_MAX,
    P_EPS_MIN,
    P_ETA,
    P_FLAT,
    P_FORWARDS,
    P_GAMMA,
    P_LAMBDA,
    P_MAX_ITER,
    P_MOMENTUM,
    P_MU,
    P_SHIFT_METHOD,
    P_TAKE_BACK,
    P_TAU,
    P_WARM_START,
)

LINEAR, TANH, SIGMOID = 0, 1, 2  # activation codes (index in network.ACTIVATIONS)
T_SIZE, T_UOFF, T_ACT, T_BIAS, T_WOFF = 0, 1, 2, 3, 4  # columns of the layout table
# index in params.RULES
R_BACKPROP, R_GIANT, R_BACKMODEL, R_NOBP, R_FULLBP, R_SIM, R_QUERY = 0, 1, 2, 3, 4, 5, 6
PENALTY_TOL = 1e-6  # eq. 4.6 variant: stop when a step lowers F_lambda by less than this fraction
ACCEPT_TOL = 1e-9  # a shift step must lower F by more than this fraction to count as a decrease
LS_MARGIN = 1e-6  # linesearch aims at gamma F(0) (1 - LS_MARGIN), so rounding cannot leave F a hair above it
EARLY_MISSES = 3  # early stop: consecutive accepted steps that predict eq. 4.7 out of reach
LS_MIN_SCALE = 1e-8  # linesearch: after this many halvings (rejected steps) the shift gives up


@numba.njit(cache=True, error_model="numpy", inline="always")
def _g(z: float, act: int) -> float:
    if act == TANH:
        return math.tanh(z)
    if act == SIGMOID:
        return 1.0 / (1.0 + math.exp(-z))
    return z


@numba.njit(cache=True, error_model="numpy", inline="always")
def _dg(a: float, act: int, flat: float) -> float:
    """g' from the activation a; flat-spot elimination lifts it for tanh/sigmoid (§3.3.4)."""
    if act == TANH:
        return 1.0 - a * a + flat
    if act == SIGMOID:
        return a * (1.0 - a) + flat
    return 1.0  # choice: linear units (and inputs) are not lifted


@numba.njit(cache=True, error_model="numpy", inline="always")
def _forward(W, r, tab, bias_value, A, Z, l0, l1):
    """Activate unit layers l0+1 .. l1 from the activations of layer l0 (eq. 3.1)."""
    for l in range(l0 + 1, l1 + 1):
        n_in, ui = tab[l - 1, T_SIZE], tab[l - 1, T_UOFF]
        n, uo, wo, act = tab[l, T_SIZE], tab[l, T_UOFF], tab[l, T_WOFF], tab[l, T_ACT]
        for j in range(n):
            Z[uo + j] = 0.0
        for i in range(n_in):
            a = A[ui + i]
            base = wo + i * n
            for j in range(n):
                Z[uo + j] += a * W[r, base + j]
        if tab[l, T_BIAS]:
            base = wo + n_in * n
            for j in range(n):
                Z[uo + j] += bias_value * W[r, base + j]
        for j in range(n):
            A[uo + j] = _g(Z[uo + j], act)


@numba.njit(cache=True, error_model="numpy", inline="always")
def _tangent(W, r, tab, A, dA, l0, l1):
    """Forward-mode derivative: dA of layers l0+1 .. l1 from dA of layer l0 (a direction in the
    activations of layer l0), with the true g' at the activations A (no flat-spot lift, no bias)."""
    for l in range(l0 + 1, l1 + 1):
        n_in, ui = tab[l - 1, T_SIZE], tab[l - 1, T_UOFF]
        n, uo, wo, act = tab[l, T_SIZE], tab[l, T_UOFF], tab[l, T_WOFF], tab[l, T_ACT]
        for j in range(n):
            dA[uo + j] = 0.0
        for i in range(n_in):
            a = dA[ui + i]
            base = wo + i * n
            for j in range(n):
                dA[uo + j] += a * W[r, base + j]
        for j in range(n):
            dA[uo + j] *= _dg(A[uo + j], act, 0.0)


@numba.njit(cache=True, error_model="numpy", inline="always")
def _error(A, tab, l, target):
    """Squared error sum_j (target_j - A_j)^2 at unit layer l (eq. 3.4 / 4.4)."""
    n, uo = tab[l, T_SIZE], tab[l, T_UOFF]
    e = 0.0
    for j in range(n):
        d = target[j] - A[uo + j]
        e += d * d
    return e


@numba.njit(cache=True, error_model="numpy", inline="always")
def _out_delta(A, D, tab, l, target, flat):
    """Alg. 1 line 7: delta_j = g'(y_j) (target_j - y_j) at unit layer l."""
    n, uo, act = tab[l, T_SIZE], tab[l, T_UOFF], tab[l, T_ACT]
    for j in range(n):
        D[uo + j] = _dg(A[uo + j], act, flat) * (target[j] - A[uo + j])


@numba.njit(cache=True, error_model="numpy", inline="always")
def _backward(W, r, tab, A, D, l0, l1, flat):
    """Alg. 1 lines 8-10 (eq. 3.6, 4.25): deltas of layers l1-1 .. l0 from those of layer l1."""
    for l in range(l1, l0, -1):
        n_in, ui, act_in = tab[l - 1, T_SIZE], tab[l - 1, T_UOFF], tab[l - 1, T_ACT]
        n, uo, wo = tab[l, T_SIZE], tab[l, T_UOFF], tab[l, T_WOFF]
        for i in range(n_in):
            s = 0.0
            base = wo + i * n
            for j in range(n):
                s += D[uo + j] * W[r, base + j]
            D[ui + i] = _dg(A[ui + i], act_in, flat) * s


@numba.njit(cache=True, error_model="numpy", inline="always")
def _update(W, M, r, tab, bias_value, A, D, l, eta, alpha, decay):
    """Alg. 1 line 11 for the weights into unit layer l: dw = eta a_i delta_j (eq. 3.5),
    minus decay * w (eq. 3.9, sign as the penalty of eq. 3.8 implies), with momentum (eq. 3.7)."""
    n_in, ui = tab[l - 1, T_SIZE], tab[l - 1, T_UOFF]
    n, uo, wo = tab[l, T_SIZE], tab[l, T_UOFF], tab[l, T_WOFF]
    rows = n_in + tab[l, T_BIAS]
    for i in range(rows):
        a = A[ui + i] if i < n_in else bias_value
        base = wo + i * n
        for j in range(n):
            dw = eta * a * D[uo + j]
            if decay > 0.0:
                dw -= decay * W[r, base + j]
            if alpha > 0.0:
                dw = (1.0 - alpha) * dw + alpha * M[r, base + j]
                M[r, base + j] = dw
            W[r, base + j] += dw


@numba.njit(cache=True, error_model="numpy", inline="always")
def _update_all(W, M, r, tab, bias_value, A, D, prm):
    for l in range(1, tab.shape[0]):
        _update(W, M, r, tab, bias_value, A, D, l, prm[r, P_ETA], prm[r, P_MOMENTUM], prm[r, P_DECAY])


@numba.njit(cache=True, error_model="numpy", inline="always")
def _clip(eps, lo, hi):
    return lo if eps < lo else (hi if eps > hi else eps)


# The helpers called once per replica and step (_shift_loop, _layerwise_step, _sim_step) are compiled
# without numba's reference counting (``_nrt=False``, numba's switch for it): they allocate nothing and
# their callers own every array. With it, each call increfs and decrefs each array argument (LLVM's
# refcount pruning gives up on these functions: a ``break`` in a loop, an ``if`` holding an array's last
# use, a call that may raise), a pair of atomic operations per array, ~100 ns per _shift_loop call
# (measured): more than the whole shift of the chapter-6 2x2 model. Same operations, same results.
_njit_no_refcount = numba.njit(cache=True, error_model="numpy", _nrt=False)  # type: ignore[call-overload]  # _nrt is not in numba's stubs


@_njit_no_refcount
def _shift_loop(W, r, tab, bias_value, A, Z, D, dA, v, vnew, x0, target, l0, l1, prm):
    """The shift calculation on the sub-network l0 -> l1 (Alg. 3 lines 6-22, eq. 4.24-4.27).

    On entry A, Z hold the activations at the unshifted input and D the deltas backpropagated from
    ``target`` down to layer l0. choice: the shift lives in activation space, x_virtual = x + v
    (Alg. 3 line 16), also when layer l0 is a hidden layer of BACKMODEL; its step is eq. 4.25,
    dv_i = eps g'(y_i) sum_j delta_j w_ij, with g' at the unit's current (virtual) activation.
    On return v is the shift, A and D are at the virtual input. Returns (iterations, F(v), F(0), hit_max).
    After a rejected step only the sub-network's inputs are put back; the layers above are
    recomputed once, when the loop ends there (the next step's feed-forward overwrites them anyway).

    Options (prm columns; all 0 is the thesis's loop): P_SHIFT_METHOD = 1 ("linesearch") takes
    the step along the same direction whose length reaches gamma F(0) on the sub-network's
    linearisation (its tangent pass, into ``dA``), or the line minimum if gamma F(0) is not reachable
    on that line, clipped to [eps_min, eps_max]: exact for linear sub-networks (F is then quadratic
    along the line), a Gauss-Newton step otherwise; eq. 4.27 is not used then. P_EARLY_STOP = 1 ends a
    shift when EARLY_MISSES consecutive accepted steps predict (from geometrically shrinking decreases)
    that F cannot reach gamma F(0) within max_iter; it is reported as hit_max. P_WARM_START = 1 starts
    eq. 4.27 at the stepwidth this replica's previous shift of the same sub-network (column P_EPS_LAST +
    l1 - 1) ended with, if that shift met eq. 4.7 (else at the one before; eps0 at first).
    Adds the feed-forward passes computed to prm[r, P_FORWARDS] (iterations counted without being
    computed, after eps is stuck at eps_min, are not among them).
    """
    n0, u0 = tab[l0, T_SIZE], tab[l0, T_UOFF]
    n1, u1 = tab[l1, T_SIZE], tab[l1, T_UOFF]
    gamma, lam = prm[r, P_GAMMA], prm[r, P_LAMBDA]
    eps, eps_min, eps_max = prm[r, P_EPS0], prm[r, P_EPS_MIN], prm[r, P_EPS_MAX]
    warm, slot = prm[r, P_WARM_START] != 0.0, P_EPS_LAST + min(l1 - 1, N_EPS_SLOTS - 1)
    if warm and prm[r, slot] > 0.0:
        eps = _clip(prm[r, slot], eps_min, eps_max)
    mu, tau, max_iter, flat = prm[r, P_MU], prm[r, P_TAU], int(prm[r, P_MAX_ITER]), prm[r, P_FLAT]
    linesearch, early = prm[r, P_SHIFT_METHOD] == 1.0, prm[r, P_EARLY_STOP] != 0.0
    penalty = lam >= 0.0
    for i in range(n0):
        v[i] = 0.0
        x0[i] = A[u0 + i]
    e0 = _error(A, tab, l1, target)
    F = e0  # F(v), eq. 4.4
    obj = e0  # the objective descended: F, or F_lambda (eq. 4.6)
    it, computed = 0, 0
    stale = False  # layers above l0 not at the accepted point (after a rejected step)
    need_line, s_line, scale = linesearch, 0.0, 1.0  # linesearch: step length on the current line
    prev_dec, misses, gave_up = 0.0, 0, False  # early stop: last accepted decrease, failed predictions
    while it < max_iter:
        # choice: eq. 4.7 is tested before each step (a while loop), so gamma = 1 gives v = 0
        if obj <= 0.0 or (not penalty and gamma * e0 >= F):
            break
        if need_line:  # A, D at the accepted point: to first order F(v + s D) = |e - s J D|^2
            for i in range(n0):
                dA[u0 + i] = D[u0 + i]
            _tangent(W, r, tab, A, dA, l0, l1)
            b, a2 = 0.0, 0.0
            for j in range(n1):
                c = dA[u1 + j]
                b += (target[j] - A[u1 + j]) * c
                a2 += c * c
            if b > 0.0 and a2 > 0.0:
                rest = F - gamma * e0 * (1.0 - LS_MARGIN)
                disc = b * b - a2 * rest
                # the smaller root of a2 s^2 - 2 b s + rest = 0 (stable form), else the line minimum
                s_line = rest / (b + math.sqrt(disc)) if disc >= 0.0 else b / a2
                # choice: within eq. 4.27's clip, the loop's trust region (a flat network would otherwise
                # get a huge shift, and the eq. 4.26 update at it huge weights)
                s_line = _clip(s_line, eps_min, eps_max)
            else:  # no descent along D on the linearisation: the loop's stepwidth
                s_line = eps
            need_line, scale = False, 1.0
        step_width = s_line * scale if linesearch else eps
        moved = False
        for i in range(n0):  # eq. 4.24/4.25: dv_i = eps * delta_i (penalty: - eps * lambda * v_i)
            step = step_width * (D[u0 + i] - lam * v[i]) if penalty else step_width * D[u0 + i]
            vnew[i] = v[i] + step
            moved = moved or vnew[i] != v[i]
            A[u0 + i] = x0[i] + vnew[i]  # Alg. 3 line 16: the virtual input
        if not moved:  # Alg. 2: stationary (dv = 0); A is unchanged
            break
        it += 1
        computed += 1
        _forward(W, r, tab, bias_value, A, Z, l0, l1)
        stale = False
        F_new = _error(A, tab, l1, target)
        obj_new = F_new
        if penalty:
            for i in range(n0):
                obj_new += lam * vnew[i] * vnew[i]
        # choice: a step is accepted only if it lowers the objective by more than ACCEPT_TOL (relative);
        # rounding-level "decreases" would let eps gain^2 = 2 oscillate between mirror points forever
        decrease = obj - obj_new
        if penalty and abs(decrease) <= PENALTY_TOL * obj:  # at the minimum of F_lambda (eq. 4.6)
            if decrease > ACCEPT_TOL * obj:
                for i in range(n0):
                    v[i] = vnew[i]
                F, obj = F_new, obj_new
                _out_delta(A, D, tab, l1, target, flat)
                _backward(W, r, tab, A, D, l0, l1, flat)
            else:
                for i in range(n0):
                    A[u0 + i] = x0[i] + v[i]
                stale = True
            break
        if decrease > ACCEPT_TOL * obj:  # accepted: F (or F_lambda) decreased
            k = obj_new / obj
            _out_delta(A, D, tab, l1, target, flat)
            _backward(W, r, tab, A, D, l0, l1, flat)
            slope = 0.0  # descent direction at the new point along the step (< 0: past the line minimum)
            for i in range(n0):
                slope += ((D[u0 + i] - lam * vnew[i]) if penalty else D[u0 + i]) * (vnew[i] - v[i])
                v[i] = vnew[i]
            # the loop ends before its next step (eq. 4.7 met or max_iter): the next stepwidth would be
            # unused, so eq. 4.27's exp is skipped (same v, F, iterations, bit for bit); kept for warm start
            ends = it >= max_iter or obj_new <= 0.0 or (not penalty and gamma * e0 >= F_new)
            if linesearch:
                need_line = True
            elif warm or not ends:
                if slope < 0.0:
                    # choice: oscillation ("k negative", §4.5.1): the signed error ratio -sqrt(k) in eq. 4.27
                    k = -math.sqrt(k)
                eps = _clip(eps * math.exp(tau * (k - mu)), eps_min, eps_max)  # eq. 4.27
            F, obj = F_new, obj_new
            if early and not penalty and prev_dec > 0.0 and gamma * e0 < F:
                # predicted from shrinking decreases (q < 1): the next m decreases shrink by q each;
                # growing ones (eq. 4.27 raising eps) predict nothing
                q, m = decrease / prev_dec, max_iter - it
                reach = decrease * q * (1.0 - q**m) / (1.0 - q) if q < 1.0 else math.inf
                misses = misses + 1 if F - reach > gamma * e0 else 0
                if misses >= EARLY_MISSES:
                    gave_up = True
                    break
            prev_dec = decrease
        else:
            # choice: the error grew (eq. 4.27 would raise eps further and diverge): reject the step,
            # restore the last accepted point and shrink eps by 1 / (1 + sqrt(k)), which for a linear
            # model is the largest stepwidth that does not overshoot.
            for i in range(n0):  # back to the last accepted point
                A[u0 + i] = x0[i] + v[i]
            stale = True
            if linesearch:  # the linearisation overshot: halve the step along the same line
                scale *= 0.5
                if scale < LS_MIN_SCALE:
                    it = max_iter
                continue
            eps_rejected = eps
            if math.isfinite(obj_new):
                eps = _clip(eps / (1.0 + math.sqrt(obj_new / obj)), eps_min, eps_max)
            else:
                eps = eps_min
            if eps == eps_rejected:
                # the stepwidth is stuck at eps_min: every later step would repeat this one (same v, deltas
                # and eps) and be rejected until max_iter. Count them as the loop would, without doing
                # them (same v, same iterations and hit flag, bit for bit).
                it = max_iter
    if stale:  # the activations at the last accepted point (recomputed: same operations, same bits)
        _forward(W, r, tab, bias_value, A, Z, l0, l1)
    # hit_max: max_iter reached (or given up) without meeting eq. 4.7 (penalty variant: max_iter reached)
    hit = (it >= max_iter or gave_up) and (penalty or gamma * e0 < F)
    prm[r, P_FORWARDS] += computed
    if warm and not hit:
        prm[r, slot] = eps
    return it, F, e0, hit


@numba.njit(cache=True, error_model="numpy", inline="always")
def _set_input(A, Z, x, n0):
    """Put the pattern x (n0,) on the input units."""
    for i in range(n0):
        A[i] = x[i]
        Z[i] = x[i]


@numba.njit(cache=True, error_model="numpy")
def forward_kernel(W, tab, bias_value, X, Y):
    """Y[r] = psi_r(X[r]): X (R, n_in), Y (R, n_out)."""
    L, U = tab.shape[0] - 1, tab[-1, T_UOFF] + tab[-1, T_SIZE]
    A, Z = np.empty(U), np.empty(U)
    n0, uL, nL = tab[0, T_SIZE], tab[L, T_UOFF], tab[L, T_SIZE]
    for r in range(W.shape[0]):
        _set_input(A, Z, X[r], n0)
        _forward(W, r, tab, bias_value, A, Z, 0, L)
        for j in range(nL):
            Y[r, j] = A[uL + j]


@numba.njit(cache=True, error_model="numpy")
def jacobian_kernel(W, tab, bias_value, X, J):
    """J[r, j, i] = d psi_r(X[r])_j / d x_i (no flat-spot lift): X (R, n_in), J (R, n_out, n_in)."""
    L, U = tab.shape[0] - 1, tab[-1, T_UOFF] + tab[-1, T_SIZE]
    A, Z, D = np.empty(U), np.empty(U), np.empty(U)
    n0, uL, nL, actL = tab[0, T_SIZE], tab[L, T_UOFF], tab[L, T_SIZE], tab[L, T_ACT]
    for r in range(W.shape[0]):
        _set_input(A, Z, X[r], n0)
        _forward(W, r, tab, bias_value, A, Z, 0, L)
        for j in range(nL):
            for q in range(nL):
                D[uL + q] = 0.0
            D[uL + j] = _dg(A[uL + j], actL, 0.0)
            _backward(W, r, tab, A, D, 0, L, 0.0)
            for i in range(n0):
                J[r, j, i] = D[i]


@numba.njit(cache=True, error_model="numpy")
def gradient_kernel(W, tab, bias_value, X, T, flat, G):
    """G[r] = dE/dW[r] of E = |T[r] - psi_r(X[r])|^2 (eq. 3.4) in the flat layout of W: X (R, n_in),
    T (R, n_out), G (R, P). With flat > 0 the flat-spot-lifted g' is used (then not the exact gradient)."""
    L, U = tab.shape[0] - 1, tab[-1, T_UOFF] + tab[-1, T_SIZE]
    A, Z, D = np.empty(U), np.empty(U), np.empty(U)
    n0 = tab[0, T_SIZE]
    for r in range(W.shape[0]):
        _set_input(A, Z, X[r], n0)
        _forward(W, r, tab, bias_value, A, Z, 0, L)
        _out_delta(A, D, tab, L, T[r], flat)
        _backward(W, r, tab, A, D, 1, L, flat)
        for l in range(1, L + 1):  # dE/dw_ij = -2 a_i delta_j (eq. 3.5 with the factor 2 kept)
            n_in, ui = tab[l - 1, T_SIZE], tab[l - 1, T_UOFF]
            n, uo, wo = tab[l, T_SIZE], tab[l, T_UOFF], tab[l, T_WOFF]
            for i in range(n_in + tab[l, T_BIAS]):
                a = A[ui + i] if i < n_in else bias_value
                for j in range(n):
                    G[r, wo + i * n + j] = -2.0 * a * D[uo + j]


@numba.njit(cache=True, error_model="numpy")
def shift_kernel(W, tab, bias_value, prm, X, T, V, ITER, RATIO, HIT):
    """The whole-network shift (BACKMODELGIANT's) for X (R, n_in), T (R, n_out); weights unchanged.
    Writes V (R, n_in), ITER (R,), RATIO (R,) = F(v)/F(0) (0 if F(0) = 0), HIT (R,)."""
    L, U = tab.shape[0] - 1, tab[-1, T_UOFF] + tab[-1, T_SIZE]
    A, Z, D, dA = np.empty(U), np.empty(U), np.empty(U), np.empty(U)
    n0 = tab[0, T_SIZE]
    v, vnew, x0, y = np.empty(n0), np.empty(n0), np.empty(n0), np.empty(tab[L, T_SIZE])
    for r in range(W.shape[0]):
        for j in range(y.shape[0]):
            y[j] = T[r, j]
        _set_input(A, Z, X[r], n0)
        _forward(W, r, tab, bias_value, A, Z, 0, L)
        _out_delta(A, D, tab, L, y, prm[r, P_FLAT])
        _backward(W, r, tab, A, D, 0, L, prm[r, P_FLAT])
        it, F, e0, hit = _shift_loop(W, r, tab, bias_value, A, Z, D, dA, v, vnew, x0, y, 0, L, prm)
        for i in range(n0):
            V[r, i] = v[i]
        ITER[r] = it
        RATIO[r] = F / e0 if e0 > 0.0 else 0.0
        HIT[r] = hit


# ---------------------------------------------------------------------------------------------------
# The learning rules: BACKPROP (Alg. 1), BACKMODELGIANT (Alg. 3), the layer-wise BACKMODEL family
# (Alg. 4, §4.5.3) and BACKMODELSIM (§4.5.2); one online step per replica per pattern. They live in this
# file with the primitives because numba's cache only checks the file of the cached function itself.
# ---------------------------------------------------------------------------------------------------


@_njit_no_refcount  # no refcounts: see _shift_loop
def _layerwise_step(W, M, r, tab, bv, prm, A, Z, D, dA, v, vnew, x0, y, tgt, Aorig, Dpre, v_in, variant):
    """Alg. 4: BACKMODELGIANT on each 2-layer sub-network, output layer first; the virtual
    activations of layer l-1 become the targets of the sub-network below (§4.4.1).
    On entry A, Z are the activations at the real input. Returns (iterations summed over the
    sub-networks, hit_max of any); v_in: the input shift. BACKMODELFULLBP's BACKPROP step is the caller's.
    variant R_QUERY (backmodel-query, not in the thesis): the same shifts, no weight step at all here (the
    caller takes BACKPROP's step at the real input)."""
    L, n0 = tab.shape[0] - 1, tab[0, T_SIZE]
    flat, eta, alpha, decay = prm[r, P_FLAT], prm[r, P_ETA], prm[r, P_MOMENTUM], prm[r, P_DECAY]
    for u in range(A.shape[0]):
        Aorig[u] = A[u]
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
        it, F, e0, hit_l = _shift_loop(W, r, tab, bv, A, Z, D, dA, v, vnew, x0, tgt, l - 1, l, prm)
        total += it
        hit = hit or hit_l
        if variant != R_QUERY:  # backmodel-query: the shift is only a query, no step at the virtual input
            _update(W, M, r, tab, bv, A, D, l, eta, alpha, decay)  # eq. 4.26 on this sub-network
        if variant == R_BACKMODEL:
            _update(W, M, r, tab, bv, Aorig, Dpre, l, eta, alpha, decay)
        if l > 1:
            for i in range(ni):  # nominal value of layer l-1: its virtual activation (Alg. 4 line 14)
                tgt[i] = A[ui + i]
        else:
            for i in range(n0):
                v_in[i] = v[i]
        for u in range(ui, ul + nl):  # restore the sub-network's activations (Alg. 4 line 15)
            A[u] = Aorig[u]
    return total, hit


@_njit_no_refcount  # no refcounts: see _shift_loop
def _sim_step(W, r, tab, bv, prm, A, Z, D, Abak, v, vnew, xb, y, Wbak, W0):
    """§4.5.2 BACKMODELSIM: shift the inputs and change the weights together (plain eq. 3.5 steps)
    until eq. 4.7 holds or max_iter, then take back the fraction take_back of the weight change.
    On entry A, D are the activations and deltas (down to the inputs) at the real input."""
    L, n0, P = tab.shape[0] - 1, tab[0, T_SIZE], W.shape[1]
    gamma, eta, flat = prm[r, P_GAMMA], prm[r, P_ETA], prm[r, P_FLAT]
    eps, eps_min, eps_max = prm[r, P_EPS0], prm[r, P_EPS_MIN], prm[r, P_EPS_MAX]
    mu, tau, max_iter = prm[r, P_MU], prm[r, P_TAU], int(prm[r, P_MAX_ITER])
    err = _error(A, tab, L, y)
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
            A[i] = xb[i] + vnew[i]
        _forward(W, r, tab, bv, A, Z, 0, L)
        F_new = _error(A, tab, L, y)
        if F - F_new > ACCEPT_TOL * F:
            k = F_new / F
            _out_delta(A, D, tab, L, y, flat)
            _backward(W, r, tab, A, D, 0, L, flat)
            slope = 0.0
            for i in range(n0):
                slope += D[i] * (vnew[i] - v[i])
                v[i] = vnew[i]
            k = -math.sqrt(k) if slope < 0.0 else k  # oscillation, as in the shift loop
            eps = _clip(eps * math.exp(tau * (k - mu)), eps_min, eps_max)  # eq. 4.27
            F = F_new
        else:  # choice: as in the shift loop, reject the step (weights and shift) and shrink eps
            for q in range(P):
                W[r, q] = Wbak[q]
            for u in range(U):
                A[u] = Abak[u]
            ok = math.isfinite(F_new)
            eps = _clip(eps / (1.0 + math.sqrt(F_new / F)), eps_min, eps_max) if ok else eps_min
    keep = 1.0 - prm[r, P_TAKE_BACK]
    for q in range(P):
        W[r, q] = W0[q] + keep * (W[r, q] - W0[q])
    return it, it >= max_iter and gamma * e0 < F


@numba.njit(cache=True, error_model="numpy")
def learn_kernel(rule, W, M, tab, bv, prm, X, T, active, V, ITER, ERR, HIT):
    """S online steps of ``rule`` per active replica: X (S, R, n_in), T (S, R, n_out), active (R,).
    Writes V (S, R, n_in) input shifts, ITER (S, R) shift iterations, ERR (S, R) squared error E before
    each step at the real input, HIT (S, R) whether max_iter was hit; inactive replicas are untouched
    (V = 0, ITER = 0, ERR = nan, HIT = False)."""
    S, R = X.shape[0], X.shape[1]
    L, P = tab.shape[0] - 1, W.shape[1]
    U = tab[L, T_UOFF] + tab[L, T_SIZE]
    n0, nL = tab[0, T_SIZE], tab[L, T_SIZE]
    A, Z, D, Abak, Aorig, Dpre = np.zeros(U), np.zeros(U), np.zeros(U), np.zeros(U), np.zeros(U), np.zeros(U)
    dA = np.zeros(U)
    v, vnew, x0, tgt, v_in = np.zeros(U), np.zeros(U), np.zeros(U), np.zeros(U), np.zeros(n0)
    xb, y = np.zeros(n0), np.zeros(nL)
    Wbak, W0 = np.empty(P), np.empty(P)
    for s in range(S):  # step-major: X, T are read in order; a replica's weights stay in cache
        for r in range(R):
            damp = 1.0 - prm[r, P_DAMPING]
            if not active[r]:
                for i in range(n0):
                    V[s, r, i] = 0.0
                ITER[s, r], ERR[s, r], HIT[s, r] = 0, np.nan, False
                continue
            for i in range(n0):
                xb[i] = X[s, r, i]
            for j in range(nL):
                y[j] = T[s, r, j]
            it, hit, flat = 0, False, prm[r, P_FLAT]
            # activate at the real input (Alg. 1, 3, 4 line 6)
            _set_input(A, Z, xb, n0)
            _forward(W, r, tab, bv, A, Z, 0, L)
            err = _error(A, tab, L, y)
            if rule in (R_GIANT, R_SIM):
                _out_delta(A, D, tab, L, y, flat)
                _backward(W, r, tab, A, D, 0, L, flat)
                if rule == R_GIANT:  # Alg. 3: shift, then learn at the virtual input (eq. 4.26)
                    it, F, e0, hit = _shift_loop(W, r, tab, bv, A, Z, D, dA, v, vnew, x0, y, 0, L, prm)
                    _update_all(W, M, r, tab, bv, A, D, prm)
                else:
                    it, hit = _sim_step(W, r, tab, bv, prm, A, Z, D, Abak, v, vnew, xb, y, Wbak, W0)
            elif rule != R_BACKPROP:
                it, hit = _layerwise_step(
                    W, M, r, tab, bv, prm, A, Z, D, dA, v, vnew, x0, y, tgt, Aorig, Dpre, v_in, rule
                )
                for i in range(n0):
                    v[i] = v_in[i]
            if rule in (R_GIANT, R_FULLBP):  # re-activate at the real input (§4.5.1)
                _set_input(A, Z, xb, n0)
                _forward(W, r, tab, bv, A, Z, 0, L)
            # backmodel-query: the weights did not change, and _layerwise_step restored the activations at
            # the real input, so BACKPROP's step follows on them directly
            if rule in (R_BACKPROP, R_GIANT, R_FULLBP, R_QUERY):  # Alg. 1 lines 7-11
                _out_delta(A, D, tab, L, y, flat)
                _backward(W, r, tab, A, D, 1, L, flat)
                _update_all(W, M, r, tab, bv, A, D, prm)
            for i in range(n0):
                V[s, r, i] = v[i] if it > 0 else 0.0
            if damp != 1.0:  # §6.2.1 weight damping, once per learning step
                for q in range(P):
                    W[r, q] *= damp
            ITER[s, r], ERR[s, r], HIT[s, r] = it, err, hit
