"""The training protocol of §4.6.1: pattern presentation, stopping criteria, measures; R replicas batched.

One epoch presents ``epoch_size`` patterns (default: the dataset size N) to every active replica in one
compiled ``learner.learn_sequence`` call; after each epoch every replica is evaluated and those whose
stopping criterion holds become inactive (their weights are no longer touched). Counting (§4.6.2): an
*iteration* is one pattern presentation, i.e. one learning step; shift iterations are reported apart.

Presentation (``order``): ``ordered`` (the same order every epoch), ``shuffled`` (a fresh permutation
per epoch and replica), ``sampled`` (drawn with replacement, uniformly), ``propselection`` (drawn with
replacement with the PROPSELECTION m probabilities of §5.1, from the shifts of the last presentation of
each pattern). Stopping (``stop``): ``tolerance`` (every output within ``tolerance`` of its target,
§4.6.2), ``threshold`` (validation error below ``threshold``, §4.6.1 "Perfect Data", §5.3.1),
``gl`` (GL_alpha^k, eq. 4.30), ``cap`` (only the cap: a fixed number of presentations, §4.6.4).
Every criterion is also bounded by ``cap`` presentations.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from worldmodels.params import did_you_mean
from worldmodels.selection import QueryParams, QueryStrategy, choice_rows, propselection_probabilities
from worldmodels.tasks import TOLERANCE, Dataset, forward_all

ORDERS: tuple[str, ...] = ("ordered", "shuffled", "sampled", "propselection")
STOPS: tuple[str, ...] = ("tolerance", "threshold", "gl", "cap")
VAL_MEASURES: tuple[str, ...] = ("mse", "sse")
_CHUNK = 64  # epochs of presentation indices drawn at once per replica (fixed: keeps seeds reproducible)


@dataclass(frozen=True)
class TrainParams:
    """How patterns are presented and when training stops (§4.6.1)."""

    order: str = field(default="sampled", metadata={"help": "ordered, shuffled, sampled or propselection"})
    cap: int = field(default=32000, metadata={"help": "maximal pattern presentations", "range": "[1, inf)"})
    stop: str = field(default="tolerance", metadata={"help": "tolerance, threshold, gl or cap"})
    tolerance: float = field(
        default=TOLERANCE,
        metadata={
            "help": "solved when every output is within this of its target (§4.6.2)",
            "range": "(0, inf)",
        },
    )
    threshold: float = field(
        default=0.15,
        metadata={
            "help": "stop when the validation error is below this (stop=threshold)",
            "range": "(0, inf)",
        },
    )
    gl_alpha: float = field(
        default=0.05,
        metadata={"help": "generalisation-loss level alpha of GL_alpha^k (eq. 4.30)", "range": "[0, inf)"},
    )
    gl_k: int = field(
        default=10,
        metadata={
            "help": "memory k of GL_alpha^k: stop after k epochs in a row with GL > alpha",
            "range": "[1, inf)",
        },
    )
    m: float = field(
        default=1.0,
        metadata={
            "help": "PROPSELECTION m: minimal probability as a fraction of the largest (§5.1)",
            "range": "(0, 1]",
        },
    )
    epoch_size: int = field(
        default=0, metadata={"help": "presentations per epoch (0: the dataset size N)", "range": "[0, inf)"}
    )
    val_measure: str = field(
        default="mse",
        metadata={"help": "validation error: mse (mean squared) or sse (summed squared over the set)"},
    )

    def __post_init__(self) -> None:
        for name, value, known in (
            ("order", self.order, ORDERS),
            ("stop", self.stop, STOPS),
            ("val_measure", self.val_measure, VAL_MEASURES),
        ):
            if value not in known:
                raise did_you_mean(name, value, known)
        if self.cap < 1:
            raise ValueError(f"cap must be >= 1, got {self.cap}")
        if not self.tolerance > 0:
            raise ValueError(f"tolerance must be > 0, got {self.tolerance}")
        if not self.threshold > 0:
            raise ValueError(f"threshold must be > 0, got {self.threshold}")
        if not self.gl_alpha >= 0:
            raise ValueError(f"gl_alpha must be >= 0, got {self.gl_alpha}")
        if self.gl_k < 1:
            raise ValueError(f"gl_k must be >= 1, got {self.gl_k}")
        if not 0 < self.m <= 1:
            raise ValueError(f"m must be in (0, 1], got {self.m}")
        if self.epoch_size < 0:
            raise ValueError(f"epoch_size must be >= 0 (0: dataset size), got {self.epoch_size}")


class TrainResult(NamedTuple):
    """Measures of R replicas, each (R,) unless noted.

    presentations: pattern presentations until the stop (the cap if never stopped); epochs: epochs run;
    solved: the criterion held before the cap (for stop='cap': True); train_error / val_error /
    test_error: mean squared error per pattern on each set at the end (NaN without the set);
    class_error: fraction of training patterns outside the tolerance at the end; mean_shift: mean |v| of
    the input shifts over all presentations; mean_shift_iterations: mean shift iterations per
    presentation; queried: fraction of presentations that were answered queries (§5.2; 0 without);
    curve: (R, epochs+1) validation (or, without one, training) error after each epoch,
    column 0 before training, NaN after a replica stopped.
    """

    presentations: np.ndarray
    epochs: np.ndarray
    solved: np.ndarray
    train_error: np.ndarray
    val_error: np.ndarray
    test_error: np.ndarray
    class_error: np.ndarray
    mean_shift: np.ndarray
    mean_shift_iterations: np.ndarray
    queried: np.ndarray
    curve: np.ndarray


# --- stopping criteria (pure, testable on hand-made error curves) --------------------------------------
def within_tolerance(out: np.ndarray, target: np.ndarray, tolerance: float) -> np.ndarray:
    """out: (R, N, n_out), target: (N, n_out) -> (R,) True where every |out - target| < tolerance."""
    return np.all(np.abs(out - target[None]) < tolerance, axis=(1, 2))


class GeneralisationLoss:
    """GL_alpha^k (eq. 4.30 with a memory of k epochs): GL(t) = E_val(t) / min_{t'<t} E_val(t') - 1;
    stop at the first epoch that ends k epochs in a row with GL > alpha. State per replica: (R,)."""

    def __init__(self, R: int, alpha: float, k: int) -> None:
        self.alpha, self.k = float(alpha), int(k)
        self.best = np.full(R, np.inf)  # min over the epochs before the current one
        self.count = np.zeros(R, dtype=np.int64)

    def update(self, e_val: np.ndarray) -> np.ndarray:
        """Feed the validation errors (R,) of one epoch; returns (R,) True where training should stop."""
        with np.errstate(divide="ignore", invalid="ignore"):
            gl = np.where(np.isfinite(self.best), e_val / self.best - 1.0, -np.inf)
        self.count = np.where(gl > self.alpha, self.count + 1, 0)
        self.best = np.minimum(self.best, e_val)
        return self.count >= self.k


def gl_stop_epoch(curve: np.ndarray, alpha: float, k: int) -> int | None:
    """The first epoch index at which GL_alpha^k stops a validation-error curve (T,), or None."""
    gl = GeneralisationLoss(1, alpha, k)
    for t, e in enumerate(np.asarray(curve, dtype=float)):
        if gl.update(np.array([e]))[0]:
            return t
    return None


def threshold_stop_epoch(curve: np.ndarray, threshold: float) -> int | None:
    """The first epoch index whose validation error is below ``threshold``, or None."""
    below = np.flatnonzero(np.asarray(curve, dtype=float) < threshold)
    return int(below[0]) if below.size else None


# --- presentation --------------------------------------------------------------------------------------
class _Presenter:
    """Per-replica presentation indices for one epoch: (S, R) ints into the dataset.

    ``chunked`` (PROPSELECTION only): draw the uniform numbers of ``_CHUNK`` epochs at once per replica.
    ``Generator.choice(N, S, p=p)`` is ``cdf.searchsorted(rng.random(S), side="right")`` with ``cdf =
    p.cumsum() / p.sum()``, and ``random(a)`` then ``random(b)`` is ``random(a + b)``, so the indices are
    the same as one ``choice`` per epoch, bit for bit (tested), as long as nothing else draws from the
    replica's Generator in between (no epoch noise, no queries: ``train`` decides)."""

    def __init__(
        self, order: str, N: int, S: int, rngs: list[np.random.Generator], m: float, chunked: bool = False
    ) -> None:
        self.order, self.N, self.S, self.rngs, self.m = order, N, S, rngs, m
        self.chunked = chunked
        self.buffer: np.ndarray | None = None
        self.pos = _CHUNK
        self.shift = np.zeros((len(rngs), N))  # |v| of the last presentation of each pattern (PROPSELECTION)

    def next(self) -> np.ndarray:
        R = len(self.rngs)
        if self.order == "ordered":
            return np.broadcast_to((np.arange(self.S) % self.N)[:, None], (self.S, R))
        if self.order == "propselection":
            p = propselection_probabilities(self.shift, self.m)  # (R, N)
            if not self.chunked:  # one rng.choice(N, S, p=p[r]) per replica (choice_rows)
                return choice_rows(p, np.stack([rng.random(self.S) for rng in self.rngs])).T
            if self.pos >= _CHUNK:
                self.buffer = np.stack([rng.random(_CHUNK * self.S) for rng in self.rngs]).reshape(
                    R, _CHUNK, -1
                )
                self.pos = 0
            assert self.buffer is not None, "the buffer is drawn on the first call (pos starts at _CHUNK)"
            u = self.buffer[:, self.pos]  # (R, S)
            self.pos += 1
            return choice_rows(p, u).T
        if self.pos >= _CHUNK:  # draw _CHUNK epochs at once per replica
            if self.order == "shuffled":
                draw = [np.concatenate([rng.permutation(self.N) for _ in range(_CHUNK)]) for rng in self.rngs]
            else:
                draw = [rng.integers(0, self.N, _CHUNK * self.S) for rng in self.rngs]
            self.buffer = np.stack(draw, axis=1).reshape(_CHUNK, -1, R)
            self.pos = 0
        assert self.buffer is not None, "the buffer is drawn on the first call (pos starts at _CHUNK)"
        idx = self.buffer[self.pos]
        self.pos += 1
        return idx[: self.S]

    def record(self, idx: np.ndarray, size: np.ndarray, active: np.ndarray) -> None:
        """Remember the shift sizes (S, R) of an epoch's presentations (later ones override)."""
        if self.order != "propselection":
            return
        S = idx.shape[0]
        hit = idx[:, :, None] == np.arange(self.N)  # (S, R, N): pattern i presented at step s
        last = S - 1 - np.argmax(hit[::-1], axis=0)  # (R, N) the last step that presented pattern i
        seen = hit.any(axis=0) & active[:, None]
        replica = np.arange(size.shape[1])[:, None]
        self.shift = np.where(seen, size[last, replica], self.shift)


def _mse(out: np.ndarray, target: np.ndarray) -> np.ndarray:
    """(R, M, n_out) outputs vs (M, n_out) targets -> (R,) mean squared error per pattern."""
    return np.mean(np.sum((out - target[None]) ** 2, axis=2), axis=1)


class _Queries:
    """Step-wise presentation with virtual inputs as queries (§5.2): after each learning step the
    virtual input x + v is a query; ``QueryStrategy`` decides whether its answer or the regular pattern
    comes next. One ``learner.learn`` call per step (the next input depends on the last shift)."""

    def __init__(self, params: QueryParams, data: Dataset, rngs: list[np.random.Generator]) -> None:
        if params.continuous and data.f is None:
            raise ValueError(f"continuous queries need a teacher function, dataset {data.name!r} has none")
        self.strategy = QueryStrategy(params, data.x, rngs)
        self.data, self.rngs = data, rngs
        self.last: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None  # (query, x, idx) of the last step

    def epoch(self, learner, idx: np.ndarray, active: np.ndarray):  # noqa: ANN001, ANN201
        """Present one epoch; idx: (S, R) regular schedule.

        Returns v (S, R, n_in), shift iterations (S, R) and queried (S, R) bool."""
        data = self.data
        vs, its, used = [], [], []
        for s in range(idx.shape[0]):
            x_reg, i_reg = data.x[idx[s]], idx[s]
            if self.last is None:
                x, i, q_used = x_reg, i_reg, np.zeros(idx.shape[1], dtype=bool)
            else:
                x, i, q_used = self.strategy.choose(self.last[0], self.last[1], self.last[2], x_reg, i_reg)
            target = np.where((i >= 0)[:, None], data.y[np.maximum(i, 0)], 0.0)
            if (i < 0).any():  # the teacher answers a continuous query (Square): target f(x)
                assert data.f is not None, "a query off the dataset is continuous: f is checked in __init__"
                target = np.where((i < 0)[:, None], data.f(x), target)
            if data.noise > 0:
                target = target + np.stack(
                    [rng.uniform(-data.noise, data.noise, target.shape[1]) for rng in self.rngs]
                )
            info = learner.learn(x, target, active)
            v = np.asarray(info.v)
            # an inactive replica keeps its last query: its schedule stays as it was
            if self.last is not None:
                keep = ~active
                x = np.where(keep[:, None], self.last[1], x)
                i = np.where(keep, self.last[2], i)
            self.last = (x + v, x, i)
            vs.append(v)
            its.append(np.asarray(info.iterations))
            used.append(q_used)
        return np.stack(vs), np.stack(its), np.stack(used)


def train(
    learner,
    data: Dataset,
    params: TrainParams,
    rngs: list[np.random.Generator],
    query: QueryParams | None = None,
) -> TrainResult:
    """Train the R replicas of ``learner`` (from ``make_learner``) on ``data`` until each one stops.

    rngs: one Generator per replica for presentation order and epoch noise (not the ones that drew the
    initial weights, so the order does not depend on the network size). query: present virtual inputs
    as queries (§5.2) instead of the passive schedule alone (step-wise, slower).
    """
    net = learner.net
    spec = net.spec
    R, N = net.R, data.x.shape[0]
    if len(rngs) != R:
        raise ValueError(f"rngs must hold one Generator per replica (R = {R}), got {len(rngs)}")
    if params.stop in ("threshold", "gl") and data.x_val is None:
        raise ValueError(f"stop={params.stop!r} needs a validation set, but dataset {data.name!r} has none")
    S = params.epoch_size or N
    # PROPSELECTION's draws come in chunks only where nothing else draws from the replicas' Generators
    chunked = data.noise == 0 and query is None
    presenter = _Presenter(params.order, N, S, list(rngs), params.m, chunked=chunked)
    queries = _Queries(query, data, list(rngs)) if query is not None else None
    queried_sum = np.zeros(R)
    active = np.ones(R, dtype=bool)
    presentations = np.zeros(R, dtype=np.int64)
    epochs = np.zeros(R, dtype=np.int64)
    solved = np.zeros(R, dtype=bool)
    shift_sum, iter_sum = np.zeros(R), np.zeros(R)
    gl = GeneralisationLoss(R, params.gl_alpha, params.gl_k)
    has_val = data.x_val is not None
    curve = [np.full(R, np.nan)]
    scale = data.x_val.shape[0] if (data.x_val is not None and params.val_measure == "sse") else 1
    need_train_out = params.stop == "tolerance" or not has_val

    def evaluate(mask: np.ndarray) -> np.ndarray:
        """Which replicas of ``mask`` meet the criterion now; appends to the error curve. Only the
        replicas of ``mask`` are evaluated: ``forward_all`` of a subset of replicas gives their rows
        of the whole batch, bit for bit (tested), and the others are not looked at."""
        rows = np.flatnonzero(mask)
        weights = net.weights()
        if rows.size < R:
            weights = [w[rows] for w in weights]
        out = forward_all(spec, weights, data.x) if need_train_out else None
        if has_val:
            assert data.x_val is not None and data.y_val is not None, "a validation set has x_val and y_val"
            err_m = _mse(forward_all(spec, weights, data.x_val), data.y_val) * scale
        else:
            assert out is not None, "without a validation set the training outputs are computed"
            err_m = _mse(out, data.y)
        err = np.full(R, np.nan)
        err[rows] = err_m
        curve[-1] = err
        met = np.zeros(R, dtype=bool)
        if params.stop == "tolerance":
            assert out is not None, "stop='tolerance' computes the training outputs"
            met[rows] = within_tolerance(out, data.y, params.tolerance)
        elif params.stop == "threshold":
            met[rows] = err_m < params.threshold
        elif params.stop == "gl":
            met = gl.update(np.where(mask, err, gl.best))
        return met & mask

    ordered_xt = None  # ordered presentation: the same (X, T) every full epoch
    met = evaluate(active)  # before training (for gl: epoch 0 seeds the minimum of eq. 4.30)
    solved |= met
    active &= ~met
    while active.any():
        left = params.cap - presentations[active].max()
        if left <= 0:
            break
        idx = presenter.next()[: min(S, left)]
        if queries is None:
            if params.order == "ordered" and idx.shape[0] == S:
                if ordered_xt is None:
                    ordered_xt = (data.x[idx], data.y[idx])
                X, T = ordered_xt
            else:
                X = data.x[idx]  # (S, R, n_in)
                T = data.y[idx]
            if data.noise > 0:  # §4.6.4: fresh noise every epoch
                noise = np.stack([rng.uniform(-data.noise, data.noise, T.shape[::2]) for rng in rngs], axis=1)
                T = T + noise
            steps = learner.learn_sequence(X, T, active)
            v, iterations = np.asarray(steps.v), np.asarray(steps.iterations)
        else:
            v, iterations, used = queries.epoch(learner, idx, active)
            queried_sum += np.where(active, used.sum(axis=0), 0.0)
        size = np.linalg.norm(v, axis=2)  # (S, R)
        presenter.record(idx, size, active)
        shift_sum += np.where(active, size.sum(axis=0), 0.0)
        iter_sum += np.where(active, iterations.sum(axis=0), 0.0)
        presentations += np.where(active, idx.shape[0], 0)
        epochs += active
        curve.append(np.full(R, np.nan))
        met = evaluate(active)
        solved |= met
        active &= ~met
        active &= presentations < params.cap
    if params.stop == "cap":
        solved[:] = True
    weights = net.weights()
    out = forward_all(spec, weights, data.x)
    nan = np.full(R, np.nan)
    val, test = nan, nan
    if has_val:
        assert data.x_val is not None and data.y_val is not None, "a validation set has x_val and y_val"
        val = _mse(forward_all(spec, weights, data.x_val), data.y_val)
    if data.x_test is not None:
        assert data.y_test is not None, "a test set has x_test and y_test"
        test = _mse(forward_all(spec, weights, data.x_test), data.y_test)
    wrong = np.mean(np.any(np.abs(out - data.y[None]) >= params.tolerance, axis=2), axis=1)
    denom = np.maximum(presentations, 1)
    return TrainResult(
        presentations,
        epochs,
        solved,
        _mse(out, data.y),
        val,
        test,
        wrong,
        shift_sum / denom,
        iter_sum / denom,
        queried_sum / denom,
        np.stack(curve, axis=1),
    )
