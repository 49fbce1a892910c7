"""The learning tasks of §4.6 and §5.3: n-Parity, Encoder and Square, as datasets plus network specs.

A ``Dataset`` is plain data: inputs ``x`` (N, n_in), nominal outputs ``y`` (N, n_out) and, for the
regression task, validation and test sets. Classification tasks are solved when every output is within
``tolerance`` of its nominal value (§4.6.2: targets ±0.9, tolerance 0.4, i.e. outputs beyond ±0.5).
Everything random takes a numpy Generator.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from worldmodels.forward_kernels import layer_product
from worldmodels.network import NetworkSpec

TASKS: tuple[str, ...] = ("parity", "encoder", "square")
TARGET = 0.9  # §4.6.2: nominal outputs -0.9 / 0.9 for inputs -1 / 1
TOLERANCE = 0.4  # §4.6.2: outputs < -0.5 are False, > 0.5 True


class Dataset(NamedTuple):
    """Patterns of one task. x: (N, n_in); y: (N, n_out); x_val/y_val, x_test/y_test: (M, ·) or None.

    noise: half-width of uniform noise added to ``y`` fresh every epoch (the noise experiment of §4.6.4;
    0 for a fixed dataset). f: the teacher for queries (x (..., n_in) -> y (..., n_out)), or None when only
    the fixed patterns exist.
    """

    name: str
    x: np.ndarray
    y: np.ndarray
    x_val: np.ndarray | None = None
    y_val: np.ndarray | None = None
    x_test: np.ndarray | None = None
    y_test: np.ndarray | None = None
    noise: float = 0.0
    f: Callable[[np.ndarray], np.ndarray] | None = None


def hidden_units(n: int) -> int:
    """h = 1.5 n rounded up (§4.6.2; 4-Parity: 6 units, XOR: 3; docs/interpretation/experiments.md)."""
    return int(math.ceil(1.5 * n))


# --- n-Parity (§4.6.2) ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class ParityParams:
    """n-Parity with an n-h-1 'recoding' network."""

    n: int = field(default=4, metadata={"help": "number of inputs n (2 = XOR)", "range": "[1, 16]"})
    hidden: int = field(
        default=0, metadata={"help": "hidden units h (0: h = ceil(1.5 n))", "range": "[0, inf)"}
    )

    def __post_init__(self) -> None:
        if not 1 <= self.n <= 16:
            raise ValueError(f"n must be in [1, 16], got {self.n}")
        if self.hidden < 0:
            raise ValueError(f"hidden must be >= 0 (0: 1.5 n), got {self.hidden}")


def parity(n: int) -> Dataset:
    """All 2^n patterns: inputs ±1 (True = 1), target 0.9 iff the number of True inputs is odd, else -0.9.

    Pattern i has input bit j = (i >> (n-1-j)) & 1, so pattern 0 is all False.
    """
    bits = (np.arange(2**n)[:, None] >> np.arange(n - 1, -1, -1)[None, :]) & 1
    x = np.where(bits == 1, 1.0, -1.0)
    odd = bits.sum(axis=1) % 2 == 1
    y = np.where(odd, TARGET, -TARGET)[:, None]
    return Dataset(f"{n}-parity", x, y)


def parity_spec(p: ParityParams) -> NetworkSpec:
    """n linear inputs without bias, h tanh hidden units with bias, 1 tanh output with bias (§4.6.2)."""
    h = p.hidden or hidden_units(p.n)
    return NetworkSpec(sizes=(p.n, h, 1), activations=("tanh", "tanh"), bias=(True, True))


# --- Encoder (§4.6.3) ----------------------------------------------------------------------------------
@dataclass(frozen=True)
class EncoderParams:
    """The n-h-...-h-n encoder (10-5-10 in the thesis) with a number of hidden layers."""

    n: int = field(default=10, metadata={"help": "inputs = outputs n", "range": "[2, 64]"})
    hidden: int = field(default=5, metadata={"help": "units h per hidden layer", "range": "[1, inf)"})
    hidden_layers: int = field(default=3, metadata={"help": "number of hidden layers", "range": "[1, 12]"})

    def __post_init__(self) -> None:
        if not 2 <= self.n <= 64:
            raise ValueError(f"n must be in [2, 64], got {self.n}")
        if self.hidden < 1:
            raise ValueError(f"hidden must be >= 1, got {self.hidden}")
        if not 1 <= self.hidden_layers <= 12:
            raise ValueError(f"hidden_layers must be in [1, 12], got {self.hidden_layers}")


def encoder(n: int) -> Dataset:
    """n patterns: input i is one-hot (+1 at i, -1 elsewhere), the nominal output the same times 0.9."""
    x = np.where(np.eye(n) > 0, 1.0, -1.0)
    return Dataset(f"{n}-encoder", x, TARGET * x)


def encoder_spec(p: EncoderParams) -> NetworkSpec:
    """tanh hidden and output units with bias, linear inputs (§4.6.3)."""
    sizes = (p.n, *([p.hidden] * p.hidden_layers), p.n)
    layers = len(sizes) - 1
    return NetworkSpec(sizes=sizes, activations=("tanh",) * layers, bias=(True,) * layers)


# --- Square (§4.6.4, §5.3.1) ---------------------------------------------------------------------------
@dataclass(frozen=True)
class SquareParams:
    """Square y = x^2 + xi (eq. 4.31) with a 1-h-1 network.

    Datasets as in §4.6.4 (setting 'extrapolation' or 'noise') or §5.3.1 (setting 'active')."""

    setting: str = field(
        default="extrapolation",
        metadata={"help": "extrapolation (§4.6.4), noise (§4.6.4) or active (§5.3.1)"},
    )
    hidden: int = field(default=4, metadata={"help": "hidden tanh units h", "range": "[1, inf)"})
    n_train: int = field(
        default=0, metadata={"help": "training samples (0: 40, or 10 for 'active')", "range": "[0, inf)"}
    )
    noise: float = field(
        default=-1.0,
        metadata={
            "help": "half-width of the uniform training noise xi (<0: 0.15, the thesis's 'active' value)",
            "range": "[0, inf) or <0",
        },
    )

    def __post_init__(self) -> None:
        if self.setting not in SQUARE_SETTINGS:
            from worldmodels.params import did_you_mean

            raise did_you_mean("square setting", self.setting, SQUARE_SETTINGS)
        if self.hidden < 1:
            raise ValueError(f"hidden must be >= 1, got {self.hidden}")
        if self.n_train < 0:
            raise ValueError(f"n_train must be >= 0 (0: default), got {self.n_train}")


SQUARE_SETTINGS: tuple[str, ...] = ("extrapolation", "noise", "active")
SQUARE_NOISE = 0.15  # §5.3.1: xi in (-0.15, 0.15)


def _square_f(x: np.ndarray) -> np.ndarray:
    return x**2


def square(p: SquareParams, rng: np.random.Generator) -> Dataset:
    """Square datasets (eq. 4.31; sets: docs/interpretation/experiments.md).

    extrapolation: n_train (40) samples uniform in [-1.5, 1.5], fixed noise; test 150 evenly on [-3, 3].
    noise: n_train (40) clean samples evenly in [-1.5, 1.5], fresh noise each epoch; validation 40 clean
      samples uniform in [-1.5, 1.5]; test = validation.
    active: 10 samples evenly in [-1.5, 1.5] with fixed noise in (-0.15, 0.15); validation 20 samples
      evenly on [-2, 2]; test 150 evenly on [-2, 2]. Validation and test targets are noiseless.
    """
    noise = SQUARE_NOISE if p.noise < 0 else float(p.noise)
    if p.setting == "noise":
        n = p.n_train or 40
        x = np.linspace(-1.5, 1.5, n)[:, None]
        x_val = rng.uniform(-1.5, 1.5, (40, 1))
        return Dataset(
            "square-noise",
            x,
            _square_f(x),
            x_val,
            _square_f(x_val),
            x_val,
            _square_f(x_val),
            noise=noise,
            f=_square_f,
        )
    n = p.n_train or (10 if p.setting == "active" else 40)
    # 'active': 10 evenly spaced samples (random ones may miss the ends of the interval, and the
    # validation set on [-2, 2] then measures mostly extrapolation); 'extrapolation': 40 uniform samples
    x = np.linspace(-1.5, 1.5, n)[:, None] if p.setting == "active" else rng.uniform(-1.5, 1.5, (n, 1))
    y = _square_f(x) + rng.uniform(-noise, noise, (n, 1))
    if p.setting == "active":
        x_val = np.linspace(-2.0, 2.0, 20)[:, None]
        x_test = np.linspace(-2.0, 2.0, 150)[:, None]
    else:
        x_val = x_test = np.linspace(-3.0, 3.0, 150)[:, None]
    return Dataset(
        f"square-{p.setting}", x, y, x_val, _square_f(x_val), x_test, _square_f(x_test), f=_square_f
    )


def square_spec(p: SquareParams) -> NetworkSpec:
    """1 linear input, h tanh hidden units with bias, 1 linear output with bias (§4.6.4)."""
    return NetworkSpec(sizes=(1, p.hidden, 1), activations=("tanh", "linear"), bias=(True, True))


def forward_all(spec: NetworkSpec, weights: list[np.ndarray], x: np.ndarray) -> np.ndarray:
    """Outputs of R replicas on N shared inputs: weights from ``Network.weights()``, x: (N, n_in) ->
    (R, N, n_out). Plain numpy (einsum); used for epoch-wise evaluation of the whole dataset."""
    R = weights[0].shape[0]
    a = np.broadcast_to(np.asarray(x, dtype=np.float64), (R, *np.shape(x)))
    for act, bias, W in zip(spec.activations, spec.bias, weights, strict=True):
        if bias:
            a = np.concatenate([a, np.full((*a.shape[:2], 1), spec.bias_value)], axis=2)
        # the compiled loop gives einsum's bits for more than one output (forward_kernels), einsum else
        a = layer_product(a, W) if W.shape[2] > 1 else np.einsum("rni,rio->rno", a, W)
        if act == "tanh":
            a = np.tanh(a)
        elif act == "sigmoid":
            a = 1.0 / (1.0 + np.exp(-a))
    return a
