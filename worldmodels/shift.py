"""The shift calculation alone (§4.2, §4.5.1): the input shift v that BACKMODELGIANT would use."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from worldmodels.kernels import shift_kernel
from worldmodels.network import Network
from worldmodels.params import LearnParams


class ShiftResult(NamedTuple):
    """Per replica: v (R, n_in) shift, iterations (R,), ratio (R,) = F(v)/F(0) (0 if F(0) = 0),
    hit_max (R,) whether max_iter was reached without meeting eq. 4.7."""

    v: np.ndarray
    iterations: np.ndarray
    ratio: np.ndarray
    hit_max: np.ndarray

    @property
    def shift_norm(self) -> np.ndarray:
        """|v| per replica: (R,)."""
        return np.sqrt(np.sum(self.v * self.v, axis=-1))


def shift(net: Network, x: np.ndarray, target: np.ndarray, params: LearnParams | None = None) -> ShiftResult:
    """Gradient descent on F(v) = |target - psi(x + v)|^2 (eq. 4.4-4.5) with the stepwidth adaptation
    eq. 4.27 and the stopping criterion eq. 4.7 (or the penalty eq. 4.6); the weights are not changed.
    The shift scheme is BACKMODELGIANT's (``shift_method="auto"``: the loop with the early stop;
    ``shift_method="loop"``: the thesis's loop).
    x: (R, n_in), target: (R, n_out)."""
    params = LearnParams() if params is None else params
    R, n_in, n_out = net.R, net.spec.n_in, net.spec.n_out
    x = np.ascontiguousarray(x, dtype=np.float64)
    target = np.ascontiguousarray(target, dtype=np.float64)
    if x.shape != (R, n_in) or target.shape != (R, n_out):
        raise ValueError(
            f"x and target must have shapes ({R}, {n_in}) and ({R}, {n_out}), "
            f"got {x.shape} and {target.shape}"
        )
    V = np.empty((R, n_in))
    ITER = np.empty(R, dtype=np.int64)
    RATIO = np.empty(R)
    HIT = np.empty(R, dtype=np.bool_)
    prm = params.for_rule("backmodelgiant").pack(R)  # shift_method "auto": BACKMODELGIANT's default
    shift_kernel(net.W, net.table, net.spec.bias_value, prm, x, target, V, ITER, RATIO, HIT)
    return ShiftResult(V, ITER, RATIO, HIT)
