"""Presentation strategies: how the motor command is made from y_K and the virtual controller value.

Thesis §5.2.2 and §6.2.1. Each step the controller gives ``y_K`` and backward modelling gives the
virtual controller value ``y_virtual = y + v`` (the model's shifted input, §4.2). A strategy decides
the command sent to the motors:

========== ===========================================================================================
passive    ``y = y_K``; never active (the thesis's passive learning).
middle     ``y = alpha * y_K + (1 - alpha) * y_virtual`` (eq. 6.12); active on every step (alpha < 1).
far        ``y = y_virtual`` if ``|v| > rho`` else ``y_K``.
farlimit   FAR with a limit of ``k`` consecutive active steps (see "FARLIMIT reading" below).
faradapt   FAR with the adaptive threshold ``rho_{t+1} = (1 - beta) rho_t + beta |v_t|`` (eq. 6.13),
           started at ``rho0``; optionally with the limit ``faradapt_limit``.
========== ===========================================================================================

FARLIMIT reading (docs/interpretation/loop.md, "FARLIMIT"): "active learning is disabled after at least
k cycles of active learning control" (§6.2.1). Here, after ``k`` consecutive active steps active learning
is disabled for ``limit_pause`` steps (default 1) or until the shift norm drops to the threshold,
whichever comes first; then it may switch on again. ``limit_pause = 0`` keeps it disabled until the
shift drops. The default follows the thesis's Fig. 6.5 text, "for a low threshold the behaviour is
similar to the one of MIDDLE": with a pause that lasts until the shift drops, a low threshold (which
noise alone exceeds) would give one period of k active steps and then none.

Saturation: the virtual value is clipped to the action space [-1, 1] before mixing (a near-singular
model produces huge shifts; a real motor saturates), and the mixed command is clipped again. A
non-finite virtual value or shift norm makes that replica's step passive (``y = y_K``, not active) and
leaves its adaptive threshold unchanged; the loop counts such replicas as diverged.

All replicas are mixed in one vectorised operation; replicas may run different strategies (per-replica
strategy codes), see :func:`combine`. State per replica: the consecutive-active counter, the remaining
disabled steps of the limit, the adaptive threshold.
"""

from __future__ import annotations

import difflib
from dataclasses import asdict, dataclass, field

import numpy as np

STRATEGIES: tuple[str, ...] = ("passive", "middle", "far", "farlimit", "faradapt")
PASSIVE, MIDDLE, FAR, FARLIMIT, FARADAPT = range(5)
NO_LIMIT = np.iinfo(np.int64).max  # limit value of strategies without a limit
UNTIL_DROP = 2**62  # pause of limit_pause = 0: disabled until |v| drops to the threshold


@dataclass(frozen=True)
class StrategyParams:
    """Parameters of the presentation strategies (thesis §5.2.2, §6.2.1); defaults are the thesis's."""

    alpha: float = field(
        default=0.1,
        metadata={"help": "MIDDLE: weight of the controller value y_K in eq. 6.12.", "range": "[0, 1]"},
    )
    rho: float = field(
        default=0.1,
        metadata={"help": "FAR, FARLIMIT: threshold on the shift norm |v|.", "range": "[0, inf)"},
    )
    limit: int = field(
        default=10,
        metadata={"help": "FARLIMIT: limit k of consecutive active steps.", "range": ">= 1"},
    )
    beta: float = field(
        default=0.01,
        metadata={"help": "FARADAPT: adaptation rate of the threshold, eq. 6.13.", "range": "(0, 1]"},
    )
    faradapt_limit: int | None = field(
        default=None,
        metadata={
            "help": "FARADAPT: optional limit k of consecutive active steps (none: no limit).",
            "range": ">= 1",
        },
    )
    limit_pause: int = field(
        default=1,
        metadata={
            "help": "FARLIMIT (and a FARADAPT limit): steps active learning stays disabled after k "
            "consecutive active steps, or until |v| drops to the threshold; 0: until it drops.",
            "range": ">= 0",
        },
    )
    rho0: float | None = field(
        default=None,
        metadata={"help": "FARADAPT: initial threshold rho_0 (none: start at rho).", "range": "[0, inf)"},
    )
    gate: bool = field(
        default=False,
        metadata={
            "help": "remedy for the wrong-signed basin (not in the thesis): FARADAPT's adaptive threshold "
            "rho_t (eq. 6.13, rate beta, start rho0) gates MIDDLE, FAR, FARLIMIT: active only while "
            "|v| > rho_t (FARADAPT: no change). Off: the thesis's strategies bit for bit. Not recommended "
            "since issue 20's grid: on MIDDLE it erases the strategy (active on 0.24-0.54 of the steps) "
            "and in some cells (sigma ~0.2) leaves up to 0.47 of the seeds wrong-signed; the recommended "
            "remedy is the learner backmodel-query. docs/interpretation/loop.md, 'The gate', "
            "'The pre-registered grid'.",
            "range": "true / false",
        },
    )

    def __post_init__(self) -> None:
        if not _is_real(self.alpha) or not 0.0 <= self.alpha <= 1.0:
            raise ValueError(f"alpha must be in [0, 1], got {self.alpha}")
        if not _is_real(self.rho) or not self.rho >= 0.0:
            raise ValueError(f"rho must be >= 0, got {self.rho}")
        if not _is_int(self.limit) or self.limit < 1:
            raise ValueError(f"limit must be an integer >= 1, got {self.limit}")
        if not _is_real(self.beta) or not 0.0 < self.beta <= 1.0:
            raise ValueError(f"beta must be in (0, 1], got {self.beta}")
        if self.faradapt_limit is not None and (not _is_int(self.faradapt_limit) or self.faradapt_limit < 1):
            raise ValueError(f"faradapt_limit must be an integer >= 1 or None, got {self.faradapt_limit}")
        if not _is_int(self.limit_pause) or self.limit_pause < 0:
            raise ValueError(f"limit_pause must be an integer >= 0, got {self.limit_pause}")
        if self.rho0 is not None and (not _is_real(self.rho0) or not self.rho0 >= 0.0):
            raise ValueError(f"rho0 must be >= 0 or None, got {self.rho0}")
        if not isinstance(self.gate, (bool, np.bool_)):
            raise ValueError(f"gate must be true or false, got {self.gate!r}")


def _is_real(value: object) -> bool:
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)


def _is_int(value: object) -> bool:
    return isinstance(value, (int, np.integer)) and not isinstance(value, bool)


def check_strategy_name(name: str) -> str:
    """The canonical name of ``name`` (case-insensitive); ValueError with a did-you-mean otherwise."""
    key = str(name).strip().lower()
    if key not in STRATEGIES:
        close = difflib.get_close_matches(key, STRATEGIES, n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise ValueError(f"unknown strategy {name!r}, expected one of {', '.join(STRATEGIES)}{hint}")
    return key


GATE = "+gate"  # the remedy's suffix on a strategy name: "middle+gate" = middle with StrategyParams.gate


def split_gate(name: str) -> tuple[str, bool]:
    """``"middle+gate"`` -> ("middle", True), ``"middle"`` -> ("middle", False): the one notation of the
    remedy wherever a strategy is named (``turni run/train --strategy``, ``turni compare --runs``,
    TOML). The base name is checked (did-you-mean); the suffix may be given once."""
    key = str(name).strip().lower()
    base, _, rest = key.partition(GATE)
    if rest.startswith(GATE):
        raise ValueError(f"strategy {name!r}: the suffix {GATE!r} is given twice; write {base + GATE!r}")
    if rest:
        raise ValueError(
            f"strategy {name!r}: {GATE!r} must end the name (e.g. 'middle{GATE}'), got {rest!r} after it"
        )
    return check_strategy_name(base), GATE in key


class Strategy:
    """A batch of R strategies (one per replica) mixing y_K and the virtual value in one vectorised op.

    Build it with :func:`make_strategy` (one strategy for all replicas) or :func:`combine`.
    Arrays: ``codes (R,)`` strategy index into :data:`STRATEGIES`, ``alpha, rho, beta, rho0 (R,)``
    float64, ``limit (R,)`` int64 (:data:`NO_LIMIT` where no limit applies).
    """

    def __init__(self, codes, alpha, rho, limit, beta, rho0, pause=1, gate=False) -> None:  # noqa: ANN001
        self.codes = np.asarray(codes, dtype=np.int64)
        R = self.codes.shape[0]
        self.alpha, self.rho, self.beta, self.rho0 = (
            np.broadcast_to(np.asarray(a, dtype=np.float64), (R,)).copy() for a in (alpha, rho, beta, rho0)
        )
        self.limit = np.broadcast_to(np.asarray(limit, dtype=np.int64), (R,)).copy()
        pause = np.broadcast_to(np.asarray(pause, dtype=np.int64), (R,))
        self.pause = np.where(pause == 0, UNTIL_DROP, pause)  # disabled steps after a limited period
        self.gate = np.broadcast_to(np.asarray(gate, dtype=np.bool_), (R,)).copy()
        self._adaptive = self.codes == FARADAPT
        self._tracks = self._adaptive | self.gate  # replicas whose rho_t follows |v| (eq. 6.13)
        self._switching = self.codes >= FAR  # far, farlimit, faradapt: all-or-nothing switching
        self._middle = self.codes == MIDDLE
        # weight of y_K when not active: 1 for all; when active: alpha for middle, 0 for switching.
        self._w_active = np.where(self._middle, self.alpha, 0.0)
        self._w_active = np.where(self.codes == PASSIVE, 1.0, self._w_active)
        self.reset()

    @property
    def replicas(self) -> int:
        return int(self.codes.shape[0])

    @property
    def names(self) -> list[str]:
        return [STRATEGIES[c] for c in self.codes]

    def reset(self) -> None:
        """Start state: counters 0, no pause, adaptive thresholds at rho0."""
        R = self.replicas
        self.counter = np.zeros(R, dtype=np.int64)  # consecutive active steps so far
        self.off = np.zeros(R, dtype=np.int64)  # remaining disabled steps after a limited period
        self._rho_adapt = self.rho0.copy()

    @property
    def threshold(self) -> np.ndarray:
        """(R,) the threshold the next :meth:`mix` compares |v| with (NaN for passive and middle)."""
        thr = np.where(self._adaptive, self._rho_adapt, self.rho)
        thr = np.where(self.gate, np.maximum(thr, self._rho_adapt), thr)  # the gate: |v| > rho_t too
        return np.where(self._switching, thr, np.where(self.gate & self._middle, self._rho_adapt, np.nan))

    def mix(
        self, y_K: np.ndarray, y_virtual: np.ndarray, shift_norm: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """One step for every replica.

        y_K: (R, 2) controller values; y_virtual: (R, 2) virtual controller values y + v;
        shift_norm: (R,) |v|. Returns ``y (R, 2)`` in [-1, 1] and ``active (R,)`` bool.
        """
        y_K = np.asarray(y_K, dtype=np.float64)
        y_virtual = np.asarray(y_virtual, dtype=np.float64)
        shift_norm = np.asarray(shift_norm, dtype=np.float64)
        finite = np.isfinite(shift_norm) & np.isfinite(y_virtual).all(axis=1)
        thr = np.where(self._adaptive, self._rho_adapt, self.rho)
        gate_ok = ~self.gate | (shift_norm > self._rho_adapt)  # the remedy (module docstring, "Gate")
        above = finite & (shift_norm > thr) & gate_ok
        active = np.where(self._switching, above & (self.off == 0), finite & (self._w_active < 1.0) & gate_ok)
        # limit: after `limit` consecutive active steps, disabled for `pause` steps or until |v| drops
        counter = np.where(active, self.counter + 1, 0)
        hit = counter >= self.limit
        self.off = np.where(hit, self.pause, np.where(above, np.maximum(self.off - 1, 0), 0))
        self.counter = np.where(hit, 0, counter)
        # eq. 6.13: rho_{t+1} = (1 - beta) rho_t + beta |v_t| (finite shifts only)
        upd = self._tracks & finite
        self._rho_adapt = np.where(
            upd, (1.0 - self.beta) * self._rho_adapt + self.beta * shift_norm, self._rho_adapt
        )
        # eq. 6.12 (middle) and switching: y = w y_K + (1 - w) y_virtual, virtual value saturated first
        y_v = np.where(finite[:, None], np.clip(y_virtual, -1.0, 1.0), y_K)
        w = np.where(active, self._w_active, 1.0)[:, None]
        y = np.clip(w * y_K + (1.0 - w) * y_v, -1.0, 1.0)
        return y, active

    def state_dict(self) -> dict[str, np.ndarray]:
        """Parameters and per-replica state as numpy arrays (saved without pickle)."""
        return {
            "codes": self.codes.copy(),
            "alpha": self.alpha.copy(),
            "rho": self.rho.copy(),
            "limit": self.limit.copy(),
            "beta": self.beta.copy(),
            "rho0": self.rho0.copy(),
            "pause": self.pause.copy(),
            "gate": self.gate.copy(),
            "counter": self.counter.copy(),
            "off": self.off.copy(),
            "rho_adapt": self._rho_adapt.copy(),
        }

    def load_state_dict(self, state: dict[str, np.ndarray]) -> None:
        """Restore the per-replica state; the parameters in ``state`` must equal this strategy's."""
        if "gate" not in state:  # saved before the gate existed: the thesis's strategies
            state = {**state, "gate": np.zeros(self.replicas, dtype=np.bool_)}
        for key in ("codes", "alpha", "rho", "limit", "beta", "rho0", "pause", "gate"):
            if key not in state:
                raise ValueError(f"strategy state lacks {key!r}")
            if not np.array_equal(np.asarray(state[key]), getattr(self, key)):
                raise ValueError(
                    f"strategy state was saved with different {key}: {state[key]} != {getattr(self, key)}"
                )
        R = self.replicas
        for key in ("counter", "off", "rho_adapt"):
            if np.shape(state[key]) != (R,):
                raise ValueError(f"strategy state {key!r} must have shape ({R},), got {np.shape(state[key])}")
        self.counter = np.asarray(state["counter"], dtype=np.int64).copy()
        self.off = np.asarray(state["off"], dtype=np.int64).copy()
        self._rho_adapt = np.asarray(state["rho_adapt"], dtype=np.float64).copy()


def make_strategy(name: str, params: StrategyParams | None = None, replicas: int = 1) -> Strategy:
    """``replicas`` copies of the strategy ``name`` (one of :data:`STRATEGIES`) with ``params``."""
    code = STRATEGIES.index(check_strategy_name(name))
    params = StrategyParams() if params is None else params
    if not _is_int(replicas) or replicas < 1:
        raise ValueError(f"replicas must be an integer >= 1, got {replicas}")
    if code == FARLIMIT:
        limit = params.limit
    elif code == FARADAPT and params.faradapt_limit is not None:
        limit = params.faradapt_limit
    else:
        limit = NO_LIMIT
    rho0 = params.rho if params.rho0 is None else params.rho0
    codes = np.full(replicas, code, dtype=np.int64)
    return Strategy(
        codes, params.alpha, params.rho, limit, params.beta, rho0, params.limit_pause, params.gate
    )


def combine(strategies: list[Strategy]) -> Strategy:
    """One batch holding the replicas of ``strategies`` in order (each may be a different strategy)."""
    if not strategies:
        raise ValueError("combine needs at least one strategy")
    cat = {
        k: np.concatenate([getattr(s, k) for s in strategies])
        for k in ("codes", "alpha", "rho", "limit", "beta", "rho0", "pause", "gate")
    }
    out = Strategy(**cat)
    out.load_state_dict(
        {
            **out.state_dict(),
            **{
                "counter": np.concatenate([s.counter for s in strategies]),
                "off": np.concatenate([s.off for s in strategies]),
                "rho_adapt": np.concatenate([s._rho_adapt for s in strategies]),
            },
        }
    )
    return out


def params_dict(params: StrategyParams) -> dict[str, object]:
    """The parameters as a JSON-able dict."""
    return asdict(params)
