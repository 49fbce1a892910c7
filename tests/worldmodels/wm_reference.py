"""A second, plain-numpy implementation of the networks for the worldmodels tests.

Gradients here are central finite differences only (no backpropagation), so comparing the numba
rules against it checks every delta, shift and weight update. Bias rows are last (as in Network).
"""

from __future__ import annotations

import numpy as np

from worldmodels import Network, NetworkSpec

H = 1e-6  # finite-difference step


def act(name: str, z: np.ndarray) -> np.ndarray:
    if name == "tanh":
        return np.tanh(z)
    if name == "sigmoid":
        return 1.0 / (1.0 + np.exp(-z))
    return z


def layers(spec: NetworkSpec, w: np.ndarray) -> list[np.ndarray]:
    """The (n_in + bias, n_out) matrices of one replica's flat weights w: (P,)."""
    out, off = [], 0
    for a, b in spec.layer_shapes():
        out.append(w[off : off + a * b].reshape(a, b))
        off += a * b
    return out


def forward_from(spec: NetworkSpec, w: np.ndarray, a: np.ndarray, start: int = 0, stop: int | None = None):
    """Activations of unit layer ``stop`` (default: output) from those of unit layer ``start``."""
    mats = layers(spec, w)
    stop = len(mats) if stop is None else stop
    for k in range(start, stop):
        if spec.bias[k]:
            a = np.append(a, spec.bias_value)
        a = act(spec.activations[k], a @ mats[k])
    return a


def net_input(spec: NetworkSpec, w: np.ndarray, x: np.ndarray, layer: int) -> np.ndarray:
    """Net input z of unit layer ``layer`` >= 1 for input x."""
    a = forward_from(spec, w, x, 0, layer - 1)
    if spec.bias[layer - 1]:
        a = np.append(a, spec.bias_value)
    return a @ layers(spec, w)[layer - 1]


def fd_grad(f, p: np.ndarray, mask: np.ndarray | None = None) -> np.ndarray:
    """Central finite-difference gradient of the scalar f at p (only where mask is True)."""
    g = np.zeros_like(p)
    for q in range(p.size):
        if mask is not None and not mask[q]:
            continue
        e = np.zeros_like(p)
        e[q] = H
        g[q] = (f(p + e) - f(p - e)) / (2 * H)
    return g


def sq(d: np.ndarray) -> float:
    return float(np.sum(d * d))


def layer_mask(spec: NetworkSpec, layer: int) -> np.ndarray:
    """True on the flat weights into unit layer ``layer`` (1-based)."""
    shapes = spec.layer_shapes()
    mask = np.zeros(spec.n_weights, dtype=bool)
    off = sum(a * b for a, b in shapes[: layer - 1])
    mask[off : off + shapes[layer - 1][0] * shapes[layer - 1][1]] = True
    return mask


def single(spec: NetworkSpec, w: np.ndarray) -> Network:
    return Network(spec, w[None].copy())
