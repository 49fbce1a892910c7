"""A compiled layer product for the epoch-wise evaluation of ``tasks.forward_all``, bit for bit what
``np.einsum("rni,rio->rno", a, W)`` gives for layers of more than one output unit.

For such layers NumPy's einsum sums each output over i from 0 upwards, one product after the other
(measured on 4-6-1, 10-5-...-10 and 1-4-1 layers: no bit differs from this loop), ten times slower
than the loop for the small layers of chapters 4 and 5. For a layer with one output unit einsum sums
in another order (SIMD partial sums: bits differ), so ``forward_all`` keeps einsum there; ``np.matmul``
differs in both cases. No fastmath: LLVM then does not fuse the products and sums.
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True)
def layer_product(a: np.ndarray, W: np.ndarray) -> np.ndarray:  # pragma: no cover - compiled
    """a: (R, N, I) activations (with the bias column), W: (R, I, O) -> (R, N, O), summed over i in order."""
    R, N, I = a.shape
    O = W.shape[2]
    out = np.empty((R, N, O))
    for r in range(R):
        for n in range(N):
            for o in range(O):
                s = 0.0
                for i in range(I):
                    s += a[r, n, i] * W[r, i, o]
                out[r, n, o] = s
    return out
