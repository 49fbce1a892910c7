"""Sensor noise xi of eq. 6.1: white (Gaussian or uniform) or coloured (first-order low-pass filtered).

Thesis §6.2.1 "Behaviour": "The motor commands are just combined with additive white or coloured noise
and are returned as wheel sensor values". The thesis gives neither the distribution, the level nor the
colouring; the choices (docs/interpretation/envs.md, "Noise model") are:

* unit-variance innovations ``w_t``: Gaussian ``N(0, 1)`` or uniform on ``[-sqrt(3), sqrt(3)]``;
* coloured noise is the first-order low-pass (AR(1)) filter with time constant ``tau`` (in control steps)
  that robot simulators offer (LpzRobots' ``ColorUniformNoise`` with gain ``sqrt(1/tau)``), here with
  the gain ``b`` that keeps the stationary variance at exactly ``sigma**2`` whatever ``tau``::

      a = 1 - 1 / tau,   b = sqrt(1 - a**2)
      eta_0 = sigma * w_0                          # started in the stationary distribution
      eta_t = a * eta_{t-1} + b * sigma * w_t      # autocorrelation a**k at lag k, variance sigma**2

  ``tau = 1`` gives ``a = 0``: white noise ``eta_t = sigma * w_t``.

Speed and equality of single and vectorised envs: the innovations are drawn from the env's
``np_random`` in blocks (``rng.standard_normal((block, n))``), by the single env
(:class:`NoiseStream`, ``BLOCK`` steps) and, per sub-env from that sub-env's own Generator, by the vector
env (:class:`VectorNoiseStream`, ``BLOCK`` or fewer steps for many envs). A numpy Generator gives the same
values however its draws are chunked, so a vector env gives bit-identical values to N single envs
seeded alike.
"""

from __future__ import annotations

import difflib
import math
from dataclasses import dataclass, field

import numpy as np

BLOCK = 1024  # control steps of innovations drawn per Generator call (single env)
VECTOR_BUFFER_VALUES = 1 << 18  # innovations buffered by a vector env (x 2 buffers x 8 bytes = 4 MB)
NOISE_KINDS = ("gaussian", "uniform")
SQRT3 = math.sqrt(3.0)


@dataclass
class NoiseParams:
    """Additive sensor noise xi (eq. 6.1); defaults: white Gaussian noise with sigma = 0.05."""

    noise: str = field(
        default="gaussian",
        metadata={
            "help": "distribution of the noise innovations: gaussian or uniform",
            "range": "{gaussian, uniform}",
        },
    )
    sigma: float = field(
        default=0.05,
        metadata={
            "help": "noise standard deviation (stationary, also for coloured noise), in sensor units",
            "range": "[0, inf)",
        },
    )
    tau: float = field(
        default=1.0,
        metadata={
            "help": "time constant of the low-pass noise filter in control steps; 1 = white noise",
            "range": "[1, inf)",
        },
    )

    def __post_init__(self) -> None:
        if self.noise not in NOISE_KINDS:
            hint = difflib.get_close_matches(str(self.noise), NOISE_KINDS, n=1)
            extra = f" (did you mean {hint[0]!r}?)" if hint else ""
            raise ValueError(f"noise must be one of {list(NOISE_KINDS)}, got {self.noise!r}{extra}")
        number = (int, float)  # not bool (True is an int): sigma=True is a mistake, not 1.0
        if isinstance(self.sigma, bool) or not (
            isinstance(self.sigma, number) and math.isfinite(self.sigma) and self.sigma >= 0
        ):
            raise ValueError(f"sigma must be a finite number >= 0, got {self.sigma!r}")
        if isinstance(self.tau, bool) or not (
            isinstance(self.tau, number) and math.isfinite(self.tau) and self.tau >= 1
        ):
            raise ValueError(
                f"tau must be a finite number >= 1 (control steps; 1 = white noise), got {self.tau!r}"
            )
        self.sigma = float(self.sigma)
        self.tau = float(self.tau)

    @property
    def a(self) -> float:
        """Filter coefficient ``1 - 1/tau`` (0 for white noise); the lag-k autocorrelation is ``a**k``."""
        return 1.0 - 1.0 / self.tau

    @property
    def b(self) -> float:
        """Innovation gain ``sqrt(1 - a**2)`` that keeps the stationary variance at ``sigma**2``."""
        return math.sqrt(1.0 - self.a * self.a)

    @property
    def noise_bound(self) -> float:
        """A magnitude bound of the noise: ``10 sigma`` for Gaussian (never reached in practice), and for
        uniform the exact ``sqrt(3) sigma b / (1 - a)`` (the filter's sum of gains times max |w|)."""
        if self.noise == "uniform":
            return SQRT3 * self.sigma * (1.0 if self.a == 0.0 else self.b / (1.0 - self.a))
        return 10.0 * self.sigma


def draw_innovations(
    rng: np.random.Generator, kind: str, shape: tuple[int, ...], out: np.ndarray | None = None
) -> np.ndarray:
    """Unit-variance innovations ``w`` of the given shape, float64; into ``out`` (C-contiguous, of that
    shape) if given: the same values (Gaussian draws are written there without a copy)."""
    if kind == "uniform":
        w = rng.uniform(-SQRT3, SQRT3, size=shape)
        if out is None:
            return w
        out[...] = w
        return out
    if out is None:
        return rng.standard_normal(shape)
    return rng.standard_normal(out=out)


class NoiseStream:
    """The noise of one env, ``n`` channels, as Python floats (a single env's step is Python-speed)."""

    def __init__(self, params: NoiseParams, n: int = 2) -> None:
        self.params = params
        self.n = n
        self._a = params.a
        self._bs = params.b * params.sigma
        self._rng: np.random.Generator | None = None
        self._raw: list[list[float]] = []
        self._scaled: list[list[float]] = []
        self._k = BLOCK
        self.eta = [0.0] * n

    def _row(self) -> tuple[list[float], list[float]]:
        if self._k >= BLOCK:
            assert self._rng is not None, "NoiseStream.reset(rng) comes before the first draw"
            raw = draw_innovations(self._rng, self.params.noise, (BLOCK, self.n))
            self._raw = raw.tolist()
            self._scaled = (raw * self._bs).tolist()
            self._k = 0
        k = self._k
        self._k = k + 1
        return self._raw[k], self._scaled[k]

    def reset(self, rng: np.random.Generator, new_rng: bool) -> list[float]:
        """Start the noise (stationary draw ``eta_0 = sigma w_0``); ``new_rng``: drop buffered draws."""
        if new_rng or rng is not self._rng:
            self._rng = rng
            self._k = BLOCK
        raw, _ = self._row()
        sigma = self.params.sigma
        self.eta = [sigma * w for w in raw]
        return self.eta

    def next(self) -> list[float]:
        """The next noise values ``eta_t`` (list of ``n`` floats)."""
        _, scaled = self._row()
        if self._a == 0.0:  # white: eta_t = sigma w_t (same values as a * eta + b sigma w with a = 0)
            self.eta = scaled
        else:
            a = self._a
            self.eta = [a * e + s for e, s in zip(self.eta, scaled, strict=True)]
        return self.eta


def vector_block(num_envs: int, n: int = 2) -> int:
    """Steps per block for ``num_envs`` envs: ``BLOCK``, fewer for many envs (buffers stay ~4 MB)."""
    return int(min(BLOCK, max(8, VECTOR_BUFFER_VALUES // (num_envs * n))))


class VectorNoiseStream:
    """The noise of ``R`` envs at once, each from its own Generator: arrays of shape ``(R, n)``.

    All sub-envs reset together, so one block index serves all of them. The block length may differ
    from the single env's: numpy Generators give the same stream however the draws are chunked
    (``rng.standard_normal(5)`` then ``(3)`` equals ``(8)``; tested).
    """

    def __init__(self, params: NoiseParams, num_envs: int, n: int = 2, block: int | None = None) -> None:
        self.params = params
        self.num_envs = num_envs
        self.n = n
        self.block = vector_block(num_envs, n) if block is None else int(block)
        self._a = params.a
        self._bs = params.b * params.sigma
        self._rngs: list[np.random.Generator] = []
        self._raw = np.zeros((self.block, num_envs, n))
        self._scaled = np.zeros((self.block, num_envs, n))
        self._k = self.block
        self.eta = np.zeros((num_envs, n))

    def _refill(self) -> None:
        for i, rng in enumerate(self._rngs):  # one Generator call per sub-env and block
            self._raw[:, i, :] = draw_innovations(rng, self.params.noise, (self.block, self.n))
        np.multiply(self._raw, self._bs, out=self._scaled)
        self._k = 0

    def reset(self, rngs: list[np.random.Generator] | None) -> np.ndarray:
        """Start the noise of all sub-envs; ``rngs`` given: new Generators (drop buffered draws)."""
        if rngs is not None:
            assert len(rngs) == self.num_envs, f"need {self.num_envs} generators, got {len(rngs)}"
            self._rngs = list(rngs)
            self._k = self.block
        if self._k >= self.block:
            self._refill()
        self.eta = self._raw[self._k] * self.params.sigma
        self._k += 1
        return self.eta

    def take(self, steps: int) -> np.ndarray:
        """The next ``steps`` noise values at once, ``(steps, R, n)`` float64: the values ``steps`` calls
        of :meth:`next` would give, in their order. White noise: the rest of the buffered block, then
        the remaining steps drawn straight from each sub-env's Generator (a Generator gives the same
        stream however its draws are chunked, so the next refill continues it); coloured noise runs the
        recurrence step by step."""
        out = np.empty((steps, self.num_envs, self.n))
        if self._a != 0.0:
            for s in range(steps):
                out[s] = self.next()
            return out
        n = min(steps, self.block - self._k)  # what is left of the buffered block
        out[:n] = self._scaled[self._k : self._k + n]
        self._k += n
        m = steps - n
        if m:
            raw = np.empty((self.num_envs, m, self.n))
            for i, rng in enumerate(self._rngs):
                draw_innovations(rng, self.params.noise, (m, self.n), out=raw[i])
            np.multiply(raw.transpose(1, 0, 2), self._bs, out=out[n:])
            self._k = self.block  # the buffer is used up; the next draw refills it from the streams
        if steps:
            self.eta = out[-1].copy()
        return out

    def next(self) -> np.ndarray:
        """The next noise values, ``(R, n)`` float64 (a view or a fresh array: do not keep it)."""
        if self._k >= self.block:
            self._refill()
        scaled = self._scaled[self._k]
        self._k += 1
        if self._a == 0.0:
            self.eta = scaled
        else:
            eta = self.eta * self._a
            eta += scaled
            self.eta = eta
        return self.eta
