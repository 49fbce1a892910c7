"""Active pattern selection with backward modelling (chapter 5): shifts as information gain (§5.1) and
virtual inputs as queries (§5.2), batched over R replicas.

- ``propselection_probabilities``: PROPSELECTION m, pattern probabilities proportional to the size of
  the last shift, at least m times the largest (§5.1).
- ``nearest_pattern``: the pattern of a fixed dataset that answers a query x_virtual = x + v (§5.2.1):
  lowest Euclidean distance, the same with the previous pattern moved away, or Boltzmann (eq. 5.1).
- ``QueryStrategy``: when the queried pattern is presented instead of the regular one (§5.2.2):
  UNEQUAL, FAR (rho), FARLIMIT (rho, k), MIDDLE (alpha). For a continuous environment (Square) the
  teacher answers the query itself: the queried input is x + v and its target f(x + v).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from worldmodels.params import did_you_mean

NEAREST_RULES: tuple[str, ...] = ("nearest", "nearest-other", "boltzmann")
STRATEGIES: tuple[str, ...] = ("unequal", "far", "farlimit", "middle")


def propselection_probabilities(shift: np.ndarray, m: float) -> np.ndarray:
    """PROPSELECTION m (§5.1). shift: (R, N) sizes |v| of each pattern's last shift -> (R, N) probabilities.

    p_i is proportional to max(|v_i|, m * max_j |v_j|): every pattern keeps at least m times the
    probability of the most likely one; m = 1 is the uniform distribution, and so is a row of all-zero
    shifts (nothing measured yet).
    """
    if not 0 < m <= 1:
        raise ValueError(f"m must be in (0, 1], got {m}")
    shift = np.abs(np.asarray(shift, dtype=np.float64))
    top = shift.max(axis=-1, keepdims=True)
    with np.errstate(divide="ignore", invalid="ignore"):
        rel = shift / top  # relative to the largest shift first: no underflow of m * top
    q = np.where(top > 0, np.maximum(rel, m), 1.0)
    return q / q.sum(axis=-1, keepdims=True)


def choice_rows(p: np.ndarray, u: np.ndarray) -> np.ndarray:
    """``rngs[r].choice(N, size, p=p[r])`` for every row r at once, given the uniforms that call draws.

    p: (R, N) probabilities; u: (R,) or (R, S) uniforms, ``rngs[r].random(size)``. ``Generator.choice``
    with ``p`` returns ``cdf.searchsorted(u, side="right")`` with ``cdf = p.cumsum() / its last entry``:
    the number of cdf entries <= u (the cdf does not decrease), the same indices bit for bit (tested).
    Returns int64 indices of u's shape."""
    cdf = np.cumsum(p, axis=1)
    cdf /= cdf[:, -1:]
    u = np.asarray(u)
    flat = u.reshape(u.shape[0], -1)
    return np.count_nonzero(cdf[:, None, :] <= flat[:, :, None], axis=2).reshape(u.shape)


def boltzmann_probabilities(d: np.ndarray, theta: float) -> np.ndarray:
    """eq. 5.1: p_i = exp(-theta d_i) / sum_j exp(-theta d_j). d: (R, N) distances -> (R, N).

    Computed with the smallest distance subtracted (same p, no overflow for large theta)."""
    if not (np.isfinite(theta) and theta >= 0):
        raise ValueError(f"theta must be finite and >= 0, got {theta}")
    d = np.asarray(d, dtype=np.float64)
    z = np.exp(-theta * (d - d.min(axis=-1, keepdims=True)))
    return z / z.sum(axis=-1, keepdims=True)


def nearest_pattern(
    query: np.ndarray,
    patterns: np.ndarray,
    rule: str,
    rngs: list[np.random.Generator] | None = None,
    current: np.ndarray | None = None,
    theta: float = 1.0,
) -> np.ndarray:
    """The dataset pattern answering each replica's query (§5.2.1).

    query: (R, n_in) virtual inputs; patterns: (N, n_in); current: (R,) index of the pattern just
    presented (used by 'nearest-other', which moves it away, i.e. excludes it); rngs: one Generator per
    replica (for 'boltzmann'). Returns (R,) pattern indices.
    """
    if rule not in NEAREST_RULES:
        raise did_you_mean("nearest-pattern rule", rule, NEAREST_RULES)
    d = np.linalg.norm(np.asarray(query)[:, None, :] - np.asarray(patterns)[None, :, :], axis=2)  # (R, N)
    if rule == "nearest":
        return np.argmin(d, axis=1)
    if rule == "nearest-other":
        if current is None:
            raise ValueError("rule 'nearest-other' needs the current pattern indices, got current=None")
        if patterns.shape[0] < 2:
            raise ValueError("rule 'nearest-other' needs at least 2 patterns")
        d = d.copy()
        d[np.arange(d.shape[0]), current] = np.inf
        return np.argmin(d, axis=1)
    if rngs is None or len(rngs) != d.shape[0]:
        raise ValueError(f"rule 'boltzmann' needs one Generator per replica ({d.shape[0]}), got {rngs!r:.40}")
    p = boltzmann_probabilities(d, theta)
    # = [rng.choice(N, p=p[r]) for r, rng in enumerate(rngs)], one uniform per replica (choice_rows)
    return choice_rows(p, np.array([rng.random() for rng in rngs]))


@dataclass(frozen=True)
class QueryParams:
    """Virtual inputs as queries (§5.2): how a query is answered and when it is used."""

    strategy: str = field(default="unequal", metadata={"help": "unequal, far, farlimit or middle (§5.2.2)"})
    rule: str = field(
        default="nearest",
        metadata={
            "help": "nearest-pattern rule for a fixed dataset: nearest, nearest-other, boltzmann (§5.2.1)"
        },
    )
    theta: float = field(
        default=1.0, metadata={"help": "Boltzmann temperature Theta (eq. 5.1)", "range": "[0, inf)"}
    )
    rho: float = field(
        default=0.1, metadata={"help": "FAR/FARLIMIT distance threshold rho", "range": "[0, inf)"}
    )
    limit: int = field(
        default=3, metadata={"help": "FARLIMIT: at most k queried patterns in a row", "range": "[1, inf)"}
    )
    alpha: float = field(
        default=0.5,
        metadata={
            "help": "MIDDLE: weight of the queried input in alpha*x_query + (1-alpha)*x_regular",
            "range": "[0, 1]",
        },
    )
    continuous: bool = field(
        default=False,
        metadata={"help": "the teacher answers any input (Square) instead of the nearest dataset pattern"},
    )

    def __post_init__(self) -> None:
        if self.strategy not in STRATEGIES:
            raise did_you_mean("query strategy", self.strategy, STRATEGIES)
        if self.rule not in NEAREST_RULES:
            raise did_you_mean("nearest-pattern rule", self.rule, NEAREST_RULES)
        if not (np.isfinite(self.theta) and self.theta >= 0):
            raise ValueError(f"theta must be finite and >= 0, got {self.theta}")
        if not self.rho >= 0:
            raise ValueError(f"rho must be >= 0, got {self.rho}")
        if self.limit < 1:
            raise ValueError(f"limit must be >= 1, got {self.limit}")
        if not 0 <= self.alpha <= 1:
            raise ValueError(f"alpha must be in [0, 1], got {self.alpha}")
        if self.strategy == "unequal" and self.continuous:
            raise ValueError("strategy 'unequal' is only for a fixed dataset (§5.2.2), got continuous=True")


class QueryStrategy:
    """Chooses each replica's next input from its last query and the next regular pattern (§5.2.2).

    For a continuous environment queries are clipped to the box spanned by the dataset's inputs.
    ``choose`` returns ``(x, idx, queried)``: inputs (R, n_in), dataset indices (R,) (-1 for a
    continuous input that is no dataset pattern) and (R,) True where the queried pattern is used.
    """

    def __init__(self, params: QueryParams, patterns: np.ndarray, rngs: list[np.random.Generator]) -> None:
        self.p = params
        self.patterns = np.asarray(patterns, dtype=np.float64)
        self.rngs = rngs
        self.run = np.zeros(len(rngs), dtype=np.int64)  # queried patterns in a row (FARLIMIT)
        # a continuous environment answers inside its domain, the box spanned by the dataset's inputs:
        # unbounded queries on Square run away (x + v grows, so does the target x^2, so does the shift)
        self.low, self.high = self.patterns.min(axis=0), self.patterns.max(axis=0)

    def answer(self, query: np.ndarray, current: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The answered input (R, n_in) and index (R,) of a query (R, n_in)."""
        if self.p.continuous:
            return np.clip(query, self.low, self.high), np.full(query.shape[0], -1)
        idx = nearest_pattern(query, self.patterns, self.p.rule, self.rngs, current, self.p.theta)
        return self.patterns[idx], idx

    def choose(
        self,
        query: np.ndarray,
        x_now: np.ndarray,
        idx_now: np.ndarray,
        x_regular: np.ndarray,
        idx_regular: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """query: (R, n_in) x_now + v of the step just learned; x_now/idx_now: that step's input and index;
        x_regular/idx_regular: the pattern the passive schedule would present next."""
        x_q, idx_q = self.answer(query, idx_now)
        s = self.p.strategy
        if s == "middle":
            x = self.p.alpha * x_q + (1.0 - self.p.alpha) * x_regular
            if self.p.continuous:
                return x, np.full(x.shape[0], -1), np.ones(x.shape[0], dtype=bool)
            x_mid, idx_mid = self.answer(x, idx_now)
            return x_mid, idx_mid, idx_mid != idx_regular
        if s == "unequal":
            use = idx_q != idx_now
        else:
            use = np.linalg.norm(x_q - x_now, axis=1) > self.p.rho
            if s == "farlimit":
                use &= self.run < self.p.limit
        self.run = np.where(use, self.run + 1, 0)
        x = np.where(use[:, None], x_q, x_regular)
        return x, np.where(use, idx_q, idx_regular), use
