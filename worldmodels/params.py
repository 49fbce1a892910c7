"""Learning parameters of BACKPROP and the backward-modelling rules (thesis §3.3, §4.2, §4.5).

``LearnParams`` holds every knob of every rule; a rule ignores what it does not use (``take_back`` only
matters for ``backmodelsim``). Any float field may be a scalar or an ``(R,)`` array, so a sweep over, say,
learning rates runs as one batch of R replicas: replica r then uses ``eta[r]``. Values are validated once,
in ``__post_init__``; the learners pack them into one ``(R, N_PARAMS)`` float64 table (``pack``).
"""

from __future__ import annotations

import difflib
from dataclasses import dataclass, field, fields, replace

import numpy as np

# Canonical rule names (used by the CLI and configs everywhere).
RULES: tuple[str, ...] = (
    "backprop",
    "backmodelgiant",
    "backmodel",
    "backmodel-nobp",
    "backmodel-fullbp",
    "backmodelsim",
    # not in the thesis (issue 20): BACKPROP's step at the real input (y_{t-1}, x_t); BACKMODEL's layer-wise
    # shift only as the query that gives the virtual value (docs/interpretation/worldmodels.md)
    "backmodel-query",
)

# Columns of the packed per-replica parameter table; the kernels read them by these indices.
P_ETA, P_GAMMA, P_EPS0, P_EPS_MIN, P_EPS_MAX, P_MU, P_TAU, P_LAMBDA = 0, 1, 2, 3, 4, 5, 6, 7
P_MOMENTUM, P_DECAY, P_DAMPING, P_FLAT, P_TAKE_BACK, P_MAX_ITER = 8, 9, 10, 11, 12, 13
P_SHIFT_METHOD, P_EARLY_STOP = 14, 15
P_WARM_START = 16  # option: 1 = each shift starts at the stepwidth its sub-network's last shift ended with
# Per-replica state the kernels write (not parameters; LearnParams.pack sets them to 0):
P_FORWARDS = 17  # diagnostic: feed-forward passes the shift loops computed, summed over presentations
P_EPS_LAST = 18  # warm start: the stepwidth the last shift of sub-network k ended with, column P_EPS_LAST + k
N_EPS_SLOTS = 4  # sub-networks with their own slot (deeper ones share the last); 0 = none yet
N_PARAMS = P_EPS_LAST + N_EPS_SLOTS
N_PARAMS_V1 = 14  # tables saved before the shift options (their columns: the defaults)
N_PARAMS_V2 = 16  # tables saved before the warm start and the per-replica state columns

# How a shift step's length is chosen (docs/interpretation/worldmodels.md, "Faster shifts"):
# "loop": the thesis's stepwidth adaptation eq. 4.27 (the reference); "linesearch": the step that reaches
# gamma F(0) (or the minimum) along the step direction on the sub-network's linearisation, exact for
# linear sub-networks.
SHIFT_METHODS: tuple[str, ...] = ("loop", "linesearch")
# "auto" resolves per rule (LearnParams.for_rule) to the scheme that passed the 4-Parity equivalence rule
# against the loop and left the chapter-4 Encoder and Square verdicts unchanged (docs/interpretation/
# worldmodels.md, "Faster shifts"): (shift_method, shift_early_stop). Rules not listed (and any rule with
# penalty_lambda) get the thesis's loop: BACKMODEL's early stop passed the grid but changed chapter 6,
# BACKMODELFULLBP's linesearch + early stop passed it but flipped a chapter-4 Square verdict.
RULE_SHIFT_DEFAULTS: dict[str, tuple[str, bool]] = {
    "backmodelgiant": ("loop", True),
}


def did_you_mean(kind: str, name: object, known: tuple[str, ...] | list[str]) -> ValueError:
    """A ValueError for an unknown name, with the closest known names (difflib)."""
    close = difflib.get_close_matches(str(name), list(known), n=3, cutoff=0.5)
    hint = f" (did you mean {' or '.join(repr(c) for c in close)}?)" if close else ""
    return ValueError(f"unknown {kind} {name!r}{hint}; known: {', '.join(known)}")


def check_rule(name: str) -> str:
    """The canonical rule name, or a ValueError with a did-you-mean."""
    if name not in RULES:
        raise did_you_mean("rule", name, RULES)
    return name


def _as_values(name: str, value: object) -> float | np.ndarray:
    """A float, or a read-only 1-D float64 copy of an array; strings from the CLI are parsed."""
    arr = np.array(value, dtype=np.float64)
    if arr.ndim == 0:
        return float(arr)
    if arr.ndim != 1 or arr.size == 0:
        raise ValueError(f"{name} must be a scalar or a non-empty (R,) array, got shape {arr.shape}")
    arr.setflags(write=False)
    return arr


def _check(name: str, value: float | np.ndarray, ok: np.ndarray | bool, expected: str) -> None:
    """Raise ``ValueError("<name> must be <expected>, got <value>")`` where ``ok`` is False."""
    ok = np.asarray(ok)
    if ok.all():
        return
    if np.ndim(value) == 0:
        raise ValueError(f"{name} must be {expected}, got {value}")
    bad = int(np.flatnonzero(~ok)[0])
    raise ValueError(f"{name} must be {expected}, got {value[bad]} at index {bad}")  # type: ignore[index]


_NOT_ARRAYS = ("max_iter", "penalty_lambda", "shift_method", "shift_early_stop", "shift_warm_start")


@dataclass(frozen=True)
class LearnParams:
    """Parameters of one learning rule; float fields are scalars or (R,) arrays (one per replica)."""

    eta: float | np.ndarray = field(
        default=0.1,
        metadata={"help": "learning rate eta of the weight updates (eq. 3.5)", "range": "[0, inf)"},
    )
    gamma: float | np.ndarray = field(
        default=0.5,
        metadata={
            "help": "partial shift ratio: stop the shift when F(v)/F(0) <= gamma (eq. 4.7)",
            "range": "(0, 1]",
        },
    )
    max_iter: int = field(
        default=100, metadata={"help": "maximal shift iterations per pattern (Alg. 3)", "range": "[1, inf)"}
    )
    eps0: float | np.ndarray = field(
        default=0.5,
        metadata={
            "help": "stepwidth eps at the start of each pattern's shift loop (not in the thesis: "
            "docs/interpretation/worldmodels.md)",
            "range": "[eps_min, eps_max]",
        },
    )
    eps_min: float | np.ndarray = field(
        default=0.005, metadata={"help": "lower clip of the stepwidth (eq. 4.27)", "range": "(0, eps_max]"}
    )
    eps_max: float | np.ndarray = field(
        default=2.0, metadata={"help": "upper clip of the stepwidth (eq. 4.27)", "range": "[eps_min, inf)"}
    )
    mu: float | np.ndarray = field(
        default=0.9, metadata={"help": "nominal error ratio per shift step (eq. 4.27)", "range": "(0, 1]"}
    )
    tau: float | np.ndarray = field(
        default=2.0,
        metadata={"help": "steepness of the stepwidth adaptation (eq. 4.27)", "range": "[0, inf)"},
    )
    penalty_lambda: float | None = field(
        default=None,
        metadata={
            "help": "penalty lambda of eq. 4.6 instead of the stopping criterion eq. 4.7 (None: criterion)",
            "range": "[0, inf) or None",
        },
    )
    momentum: float | np.ndarray = field(
        default=0.0, metadata={"help": "momentum term alpha (eq. 3.7)", "range": "[0, 1)"}
    )
    weight_decay: float | np.ndarray = field(
        default=0.0, metadata={"help": "weight decay d per weight update (eq. 3.8/3.9)", "range": "[0, 1)"}
    )
    damping: float | np.ndarray = field(
        default=0.0,
        metadata={
            "help": "weight damping: w *= 1 - damping after every learning step (§6.2.1)",
            "range": "[0, 1)",
        },
    )
    flat_spot: float | np.ndarray = field(
        default=0.0,
        metadata={
            "help": "added to g' of tanh/sigmoid units (flat-spot elimination §3.3.4; thesis 0.05)",
            "range": "[0, inf)",
        },
    )
    shift_method: str = field(
        default="auto",
        metadata={
            "help": "shift step length: loop (eq. 4.27, the thesis's loop; with shift_early_stop unset, "
            "exactly the thesis), linesearch (reaches gamma on the sub-network's linearisation: exact for "
            "linear sub-networks), or auto: the rule's default, backmodelgiant loop + early stop, "
            "every other rule loop "
            "(docs/interpretation/worldmodels.md)",
            "range": "auto, loop or linesearch",
        },
    )
    shift_early_stop: bool | None = field(
        default=None,
        metadata={
            "help": "end a shift whose error decreases predict that eq. 4.7 cannot be met (hit_max); "
            "unset: the rule's default with shift_method auto, else false",
            "range": "true or false",
        },
    )
    shift_warm_start: bool = field(
        default=False,
        metadata={
            "help": "start each shift at the stepwidth eps the replica's previous shift of the same "
            "sub-network ended with, instead of eps0 (eq. 4.27 warm-started; not in the thesis)",
            "range": "true or false",
        },
    )
    take_back: float | np.ndarray = field(
        default=0.9,
        metadata={
            "help": "BACKMODELSIM: fraction of the loop's weight change taken back (§4.5.2)",
            "range": "[0, 1]",
        },
    )

    def __post_init__(self) -> None:
        for f in fields(self):
            if f.name in _NOT_ARRAYS:
                continue
            object.__setattr__(self, f.name, _as_values(f.name, getattr(self, f.name)))
        if isinstance(self.max_iter, bool) or int(self.max_iter) != self.max_iter or self.max_iter < 1:
            raise ValueError(f"max_iter must be an integer >= 1, got {self.max_iter}")
        object.__setattr__(self, "max_iter", int(self.max_iter))
        if self.penalty_lambda is not None:
            lam = float(self.penalty_lambda)
            if not (np.isfinite(lam) and lam >= 0):
                raise ValueError(
                    f"penalty_lambda must be None or a finite number >= 0, got {self.penalty_lambda}"
                )
            object.__setattr__(self, "penalty_lambda", lam)
        if self.shift_method not in ("auto", *SHIFT_METHODS):
            raise did_you_mean("shift_method", self.shift_method, ("auto", *SHIFT_METHODS))
        if self.shift_method == "linesearch" and self.penalty_lambda is not None:
            raise ValueError(
                f"shift_method {self.shift_method!r} stops by eq. 4.7; penalty_lambda must be None, "
                f"got {self.penalty_lambda}"
            )
        if self.shift_early_stop is not None and not isinstance(self.shift_early_stop, (bool, np.bool_)):
            raise ValueError(f"shift_early_stop must be True, False or None, got {self.shift_early_stop!r}")
        if not isinstance(self.shift_warm_start, (bool, np.bool_)):
            raise ValueError(f"shift_warm_start must be True or False, got {self.shift_warm_start!r}")
        v = self
        _check("eta", v.eta, np.isfinite(v.eta) & (np.asarray(v.eta) >= 0), "finite and >= 0")
        _check("gamma", v.gamma, (np.asarray(v.gamma) > 0) & (np.asarray(v.gamma) <= 1), "in (0, 1]")
        _check("eps_min", v.eps_min, np.isfinite(v.eps_min) & (np.asarray(v.eps_min) > 0), "finite and > 0")
        _check(
            "eps_max",
            v.eps_max,
            np.isfinite(v.eps_max) & (np.asarray(v.eps_max) >= v.eps_min),
            f"finite and >= eps_min ({v.eps_min})",
        )
        _check(
            "eps0",
            v.eps0,
            (np.asarray(v.eps0) >= v.eps_min) & (np.asarray(v.eps0) <= v.eps_max),
            f"in [eps_min, eps_max] = [{v.eps_min}, {v.eps_max}]",
        )
        _check("mu", v.mu, (np.asarray(v.mu) > 0) & (np.asarray(v.mu) <= 1), "in (0, 1]")
        _check("tau", v.tau, np.isfinite(v.tau) & (np.asarray(v.tau) >= 0), "finite and >= 0")
        for name in ("momentum", "weight_decay", "damping"):
            val = getattr(v, name)
            _check(name, val, (np.asarray(val) >= 0) & (np.asarray(val) < 1), "in [0, 1)")
        _check(
            "flat_spot",
            v.flat_spot,
            np.isfinite(v.flat_spot) & (np.asarray(v.flat_spot) >= 0),
            "finite and >= 0",
        )
        _check(
            "take_back",
            v.take_back,
            (np.asarray(v.take_back) >= 0) & (np.asarray(v.take_back) <= 1),
            "in [0, 1]",
        )

    def for_rule(self, rule: str) -> LearnParams:
        """These parameters with the shift scheme resolved for ``rule``: shift_method "auto" becomes the
        rule's default (RULE_SHIFT_DEFAULTS; the thesis's loop with penalty_lambda or for other rules),
        an unset shift_early_stop that default's (or False beside an explicit shift_method)."""
        method, early = self.shift_method, self.shift_early_stop
        if method == "auto":
            default = RULE_SHIFT_DEFAULTS.get(check_rule(rule), ("loop", False))
            method, auto_early = ("loop", False) if self.penalty_lambda is not None else default
            early = auto_early if early is None else early
        early = bool(early) if early is not None else False
        if (method, early) == (self.shift_method, self.shift_early_stop):
            return self
        return replace(self, shift_method=method, shift_early_stop=early)

    def replicas(self) -> int | None:
        """The R the array fields imply (None if all are scalars); ValueError if they disagree."""
        sizes = {
            f.name: getattr(self, f.name).shape[0]
            for f in fields(self)
            if isinstance(getattr(self, f.name), np.ndarray)
        }
        if len(set(sizes.values())) > 1:
            raise ValueError(f"array parameters must all have the same length R, got {sizes}")
        return next(iter(sizes.values()), None)

    def pack(self, R: int) -> np.ndarray:
        """The (R, N_PARAMS) float64 table the kernels read (columns P_*); arrays must have length R."""
        n = self.replicas()
        if n is not None and n != R:
            raise ValueError(f"array parameters have length {n} but the network has R = {R} replicas")
        table = np.zeros((R, N_PARAMS), dtype=np.float64)  # the state columns start at 0
        table[:, P_ETA] = self.eta
        table[:, P_GAMMA] = self.gamma
        table[:, P_EPS0] = self.eps0
        table[:, P_EPS_MIN] = self.eps_min
        table[:, P_EPS_MAX] = self.eps_max
        table[:, P_MU] = self.mu
        table[:, P_TAU] = self.tau
        table[:, P_LAMBDA] = -1.0 if self.penalty_lambda is None else self.penalty_lambda
        table[:, P_MOMENTUM] = self.momentum
        table[:, P_DECAY] = self.weight_decay
        table[:, P_DAMPING] = self.damping
        table[:, P_FLAT] = self.flat_spot
        table[:, P_TAKE_BACK] = self.take_back
        table[:, P_MAX_ITER] = self.max_iter
        if self.shift_method == "auto":
            raise ValueError("shift_method 'auto' must be resolved for a rule first (LearnParams.for_rule)")
        table[:, P_SHIFT_METHOD] = SHIFT_METHODS.index(self.shift_method)
        table[:, P_EARLY_STOP] = float(bool(self.shift_early_stop))
        table[:, P_WARM_START] = float(self.shift_warm_start)
        return table
