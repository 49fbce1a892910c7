"""Feed-forward networks batched over R independent replicas (thesis §3.1-3.2, §4.6.2).

A network is described by data (``NetworkSpec``: layer sizes, an activation and a bias switch per layer
of connections, the bias unit's output value). ``Network`` holds the weights of R replicas packed in one
flat ``(R, P)`` float64 array ``W``; the weights into unit layer l are the block
``W[:, w_off:w_off + (n_{l-1} + bias) * n_l]`` read as an ``(n_{l-1} + bias, n_l)`` matrix, row-major,
the bias row last (``Network.weights()`` gives these as ``(R, n_in + bias, n_out)`` views). Replica r
depends only on row r, so a replica in a batch behaves exactly as if it ran alone.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from worldmodels import kernels
from worldmodels.params import did_you_mean

ACTIVATIONS: tuple[str, ...] = ("linear", "tanh", "sigmoid")
MIN_ABS_WEIGHT = (
    1e-4  # §4.6.2: "connections have a minimal absolute weight of 1e-4 to avoid dead connections"
)


@dataclass(frozen=True)
class NetworkSpec:
    """Layer sizes and, per layer of connections l (into unit layer l+1), its activation and bias switch."""

    sizes: tuple[int, ...] = field(default=(4, 6, 1), metadata={"help": "units per layer, input first"})
    activations: tuple[str, ...] = field(
        default=("tanh", "tanh"),
        metadata={"help": "activation of each non-input layer: linear, tanh, sigmoid"},
    )
    bias: tuple[bool, ...] = field(
        default=(True, True), metadata={"help": "bias unit into each non-input layer"}
    )
    bias_value: float = field(default=1.0, metadata={"help": "output of the bias unit (thesis: 1.0 or 0.05)"})

    def __post_init__(self) -> None:
        sizes = tuple(int(s) for s in self.sizes)
        if len(sizes) < 2 or any(s < 1 for s in sizes):
            raise ValueError(f"sizes must list >= 2 layer sizes, each >= 1, got {self.sizes}")
        acts = (self.activations,) if isinstance(self.activations, str) else tuple(self.activations)
        bias = (self.bias,) if isinstance(self.bias, bool) else tuple(bool(b) for b in self.bias)
        n_layers = len(sizes) - 1
        if len(acts) == 1 and n_layers > 1:
            acts = acts * n_layers
        if len(bias) == 1 and n_layers > 1:
            bias = bias * n_layers
        if len(acts) != n_layers:
            raise ValueError(
                f"activations must have len(sizes) - 1 = {n_layers} entries, got {len(acts)}: {acts}"
            )
        if len(bias) != n_layers:
            raise ValueError(f"bias must have len(sizes) - 1 = {n_layers} entries, got {len(bias)}: {bias}")
        for name in acts:
            if name not in ACTIVATIONS:
                raise did_you_mean("activation", name, ACTIVATIONS)
        bias_value = float(self.bias_value)
        if not np.isfinite(bias_value) or bias_value == 0:
            raise ValueError(f"bias_value must be finite and non-zero, got {self.bias_value}")
        object.__setattr__(self, "sizes", sizes)
        object.__setattr__(self, "activations", acts)
        object.__setattr__(self, "bias", bias)
        object.__setattr__(self, "bias_value", bias_value)

    @property
    def n_in(self) -> int:
        return self.sizes[0]

    @property
    def n_out(self) -> int:
        return self.sizes[-1]

    def layer_shapes(self) -> list[tuple[int, int]]:
        """(n_in + bias, n_out) of each layer of connections."""
        return [(self.sizes[k] + int(self.bias[k]), self.sizes[k + 1]) for k in range(len(self.sizes) - 1)]

    @property
    def n_weights(self) -> int:
        """P, the number of weights of one replica."""
        return sum(a * b for a, b in self.layer_shapes())

    def table(self) -> np.ndarray:
        """The (L + 1, 5) int64 layout table of the kernels, one row per unit layer:
        [size, unit offset, activation code, bias into this layer, weight offset into this layer]."""
        rows = np.zeros((len(self.sizes), 5), dtype=np.int64)
        unit_off = w_off = 0
        for l, size in enumerate(self.sizes):
            rows[l, kernels.T_SIZE] = size
            rows[l, kernels.T_UOFF] = unit_off
            unit_off += size
            if l > 0:
                rows[l, kernels.T_ACT] = ACTIVATIONS.index(self.activations[l - 1])
                rows[l, kernels.T_BIAS] = int(self.bias[l - 1])
                rows[l, kernels.T_WOFF] = w_off
                w_off += (self.sizes[l - 1] + int(self.bias[l - 1])) * size
        return rows


class Network:
    """R replicas of one feed-forward architecture; ``W``: (R, P) float64, row r = replica r."""

    def __init__(self, spec: NetworkSpec, W: np.ndarray) -> None:
        W = np.ascontiguousarray(W, dtype=np.float64)
        if W.ndim != 2 or W.shape[1] != spec.n_weights:
            raise ValueError(f"W must have shape (R, {spec.n_weights}), got {W.shape}")
        self.spec = spec
        self.W = W
        self.table = spec.table()

    # -- construction ---------------------------------------------------------------------------------
    @classmethod
    def init(
        cls,
        spec: NetworkSpec,
        rngs: Sequence[np.random.Generator],
        init: float = 0.1,
        min_abs: float = MIN_ABS_WEIGHT,
    ) -> Network:
        """Weights uniform in [-init, init], lifted to |w| >= min_abs keeping the sign (§4.6.2).

        Replica r draws its P weights (flat layout order) from ``rngs[r]`` only, so it does not depend
        on R or on the other replicas.
        """
        if not (np.isfinite(init) and init > 0):
            raise ValueError(f"init must be finite and > 0, got {init}")
        if not (min_abs >= 0):
            raise ValueError(f"min_abs must be >= 0, got {min_abs}")
        if len(rngs) == 0:
            raise ValueError("rngs must hold one numpy Generator per replica, got an empty sequence")
        W = np.empty((len(rngs), spec.n_weights))
        for r, rng in enumerate(rngs):
            u = rng.uniform(-init, init, spec.n_weights)
            W[r] = np.where(u < 0, -1.0, 1.0) * np.maximum(np.abs(u), min_abs)
        return cls(spec, W)

    @classmethod
    def from_weights(cls, spec: NetworkSpec, weights: Sequence[np.ndarray]) -> Network:
        """From a list of (R, n_in + bias, n_out) arrays, one per layer of connections (bias row last)."""
        shapes = spec.layer_shapes()
        if len(weights) != len(shapes):
            raise ValueError(f"weights must hold {len(shapes)} arrays (one per layer), got {len(weights)}")
        blocks = []
        for k, (w, shape) in enumerate(zip(weights, shapes, strict=True)):
            w = np.asarray(w, dtype=np.float64)
            if w.ndim == 2:
                w = w[None]
            if w.shape[1:] != shape:
                raise ValueError(f"weights[{k}] must have shape (R, {shape[0]}, {shape[1]}), got {w.shape}")
            blocks.append(w.reshape(w.shape[0], -1))
        if len({b.shape[0] for b in blocks}) != 1:
            raise ValueError(f"all weights must have the same R, got {[b.shape[0] for b in blocks]}")
        return cls(spec, np.concatenate(blocks, axis=1))

    def copy(self) -> Network:
        return Network(self.spec, self.W.copy())

    def replica(self, r: int) -> Network:
        """Replica r alone (R = 1), as a copy."""
        return Network(self.spec, self.W[r : r + 1].copy())

    # -- views ----------------------------------------------------------------------------------------
    @property
    def R(self) -> int:  # noqa: N802 (thesis notation)
        return self.W.shape[0]

    def weights(self) -> list[np.ndarray]:
        """Views (R, n_in + bias, n_out) of W, one per layer of connections; writing them writes W."""
        return self.layer_views(self.W)

    def layer_views(self, flat: np.ndarray) -> list[np.ndarray]:
        """Any (R, P) array in W's layout (W itself, a gradient, the momentum state) as views
        (R, n_in + bias, n_out), one per layer of connections, bias row last."""
        if flat.shape != self.W.shape:
            raise ValueError(f"flat must have the shape of W, {self.W.shape}, got {flat.shape}")
        out, off = [], 0
        for a, b in self.spec.layer_shapes():
            out.append(flat[:, off : off + a * b].reshape(flat.shape[0], a, b))
            off += a * b
        return out

    # -- evaluation -----------------------------------------------------------------------------------
    def _inputs(self, x: np.ndarray) -> np.ndarray:
        x = np.ascontiguousarray(x, dtype=np.float64)
        if x.shape != (self.R, self.spec.n_in):
            raise ValueError(f"x must have shape (R, n_in) = ({self.R}, {self.spec.n_in}), got {x.shape}")
        return x

    def forward(self, x: np.ndarray) -> np.ndarray:
        """Outputs (R, n_out) for inputs x: (R, n_in), replica r on x[r]."""
        x = self._inputs(x)
        y = np.empty((self.R, self.spec.n_out))
        kernels.forward_kernel(self.W, self.table, self.spec.bias_value, x, y)
        return y

    def gradient(self, x: np.ndarray, target: np.ndarray, flat_spot: float = 0.0) -> np.ndarray:
        """dE/dW of E = |target - psi(x)|^2 (eq. 3.4): (R, P), the shape and layout of W
        (``layer_views`` splits it per layer). A BACKPROP step is ``W -= eta / 2 * gradient`` (eq. 3.5,
        the factor 2 moved into eta). ``flat_spot`` > 0 lifts g' as the learners do (§3.3.4)."""
        x = self._inputs(x)
        target = np.ascontiguousarray(target, dtype=np.float64)
        if target.shape != (self.R, self.spec.n_out):
            raise ValueError(
                f"target must have shape (R, n_out) = ({self.R}, {self.spec.n_out}), got {target.shape}"
            )
        if not (np.isfinite(flat_spot) and flat_spot >= 0):
            raise ValueError(f"flat_spot must be finite and >= 0, got {flat_spot}")
        G = np.empty_like(self.W)
        kernels.gradient_kernel(self.W, self.table, self.spec.bias_value, x, target, float(flat_spot), G)
        return G

    def jacobian(self, x: np.ndarray) -> np.ndarray:
        """d psi / d x at x: (R, n_out, n_in) (without flat-spot lift); for the 2x2 model det(J)."""
        x = self._inputs(x)
        J = np.empty((self.R, self.spec.n_out, self.spec.n_in))
        kernels.jacobian_kernel(self.W, self.table, self.spec.bias_value, x, J)
        return J

    def __repr__(self) -> str:
        return f"Network(sizes={self.spec.sizes}, activations={self.spec.activations}, R={self.R})"
