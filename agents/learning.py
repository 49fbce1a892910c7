"""Controllers that learn with a model of the world: the loop of Fig. 6.2 that §6.1 sets up and leaves out.

The controller is the one-layer network of homeokinesis (Der), batched over R replicas, m motors and
n sensors (nothing here assumes m = 2)::

    y_t = g(C u_t + h),  g = tanh,  u_t = x_{t-d}

with C ``(R, m, n)``, h ``(R, m)``. **Timing** (``ctrl_delay``): d = 0 is LpzRobots' Sox (the reading
of Fig. 6.2 the field uses): the command of step t is computed from x_t, and the controller learns on
(x_{t-1}, y_{t-1}, x_t); d = 1 is the literal "the controller receives the delayed sensor values
x_{t-1}" (issue 11's reading). **Initialisation** (``ctrl_init``): ``uniform:s`` (tabula rasa, C
uniform in [-s, s] from each replica's own Generator ``SeedSequence((seed, 2))``) or ``identity:c``
(Sox's C_0 = c I, on the first min(m, n) sensors), h = 0.

**The controller's model** (``ctrl_model``), whose prediction error and Jacobian make the learning
signal: ``own`` is Sox's x_{t+1} = A y_t + S x_t + b, the controller's own (linear, learnt online,
A = I, S = 0.05 I, b = 0 at start, as Sox); ``own-a`` the same without b and S (x = A y); ``world``
the loop's world model psi (eq. 6.3's x = W y, or the MLP; with ``model_inputs = 'action+obs'``
psi(y, x): the MLP with its biases is the nonlinear analogue of A y + S x + b). The loop's world model
(the one active learning acts on) is not changed by this choice.

After the world model has learnt on (y_{t-1}, x_t), the loop calls :meth:`LearningController.learn`
with the world model, x_t and the command y_{t-1} it sent; the controller takes one gradient step on
the pattern of its own last command (u_{t-1}, x_t):

* ``prediction`` (§6.1): ``E = |xi|^2``, ``xi = x_t - psi(g(C u + h), x_{t-1})``;
* ``homeokinesis`` (Der's time-loop error): with the loop Jacobian ``L = M G' C + S`` (M = d psi / d y,
  S = d psi / d x, G' = diag(g'(z)); S only with d = 0, where x_{t-1} is the controller's input),
  ``E = xi^T (L L^T + lambda I)^-1 xi`` (Tikhonov lambda = ``ctrl_reg``: finite where L is singular).

Then the own model learns as Sox's: ``A += clip(eps_A xi y^T)``, ``S += clip(eps_A xi x^T)``,
``b += clip(eps_A xi)`` with xi = x_t - (A y_{t-1} + S x_{t-1} + b) of the command that was sent.
Both gradients are exact (also the MLP's curvature) and derived in docs/interpretation/controller.md;
tests/agents/test_learning_controller.py checks them against finite differences. A step is
``C -= clip(eps * dE/dC)`` elementwise (LpzRobots' "squash size"), the same for h.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from typing import Any, NamedTuple

import numpy as np

LEARNING_RULES: tuple[str, ...] = ("prediction", "homeokinesis")
CTRL_MODELS: tuple[str, ...] = ("own", "own-a", "world")
INIT_KINDS: tuple[str, ...] = ("uniform", "identity")
SOX_S0 = 0.05  # Sox::init: S = 0.05 I
MODEL_CLIP = 0.1  # Sox::learn: the model's steps are clipped to +-0.1 (mapP(0.1, clip))


def parse_init(text: object) -> tuple[str, float]:
    """``uniform:s`` / ``identity:c`` (a bare number: uniform) -> (kind, scale); ValueError naming it."""
    raw = str(text).strip().lower()
    kind, _, num = raw.rpartition(":") if ":" in raw else ("uniform", "", raw)
    try:
        scale = float(num)
    except ValueError:
        scale = float("nan")
    if kind not in INIT_KINDS or not math.isfinite(scale) or not 0 <= scale <= 10:
        raise ValueError(f"ctrl_init must be uniform:s or identity:c with a number in [0, 10], got {text!r}")
    return kind, scale


@dataclass(frozen=True)
class LearningParams:
    """Parameters of the learnt controller y = tanh(C x_{t-d} + h), its model and its learning rule."""

    ctrl_eps: float = field(
        default=0.1, metadata={"help": "learnt controller: learning rate of C.", "range": "[0, 10]"}
    )
    ctrl_eps_h: float = field(
        default=0.01, metadata={"help": "learnt controller: learning rate of h.", "range": "[0, 10]"}
    )
    ctrl_reg: float = field(
        default=0.01,
        metadata={
            "help": "homeokinesis: lambda of E = xi^T (L L^T + lambda I)^-1 xi (near-singular L).",
            "range": "(0, inf)",
        },
    )
    ctrl_gradient: str = field(
        default="der",
        metadata={
            "help": "homeokinesis: der (the gradient through L, xi held fixed, as Der and Martius) or "
            "exact (also through xi = x - psi(y)).",
            "range": "der, exact",
        },
    )
    ctrl_init: str = field(
        default="identity:0.1",
        metadata={
            "help": "learnt controller: C at start, uniform:s (tabula rasa, uniform in [-s, s]) or "
            "identity:c (Sox's C = c I).",
            "range": "uniform:s, identity:c, s and c in [0, 10]",
        },
    )
    ctrl_delay: int = field(
        default=0,
        metadata={
            "help": "learnt controller: input x_{t-d}; 0 = Sox's timing (y_t from x_t), "
            "1 = 'lives in the past' (Fig. 6.2 read literally).",
            "range": "0, 1",
        },
    )
    ctrl_model: str = field(
        default="own",
        metadata={
            "help": "the model of the controller's learning signal: own (Sox's x' = A y + S x + b), "
            "own-a (x' = A y) or world (the loop's world model).",
            "range": "own, own-a, world",
        },
    )
    ctrl_eps_a: float = field(
        default=0.1,
        metadata={"help": "learnt controller: learning rate of its own model A, S, b.", "range": "[0, 10]"},
    )
    ctrl_clip: float = field(
        default=0.01,
        metadata={
            "help": "learnt controller: largest change of an entry of C or h per step.",
            "range": "(0, inf)",
        },
    )
    ctrl_record: int = field(
        default=100,
        metadata={"help": "learnt controller: record C, h and the gains every k steps.", "range": ">= 1"},
    )

    def __post_init__(self) -> None:
        for name in ("ctrl_eps", "ctrl_eps_h", "ctrl_eps_a"):
            value = getattr(self, name)
            if not _number(value) or not 0 <= value <= 10:
                raise ValueError(f"{name} must be a number in [0, 10], got {value!r}")
        for name in ("ctrl_reg", "ctrl_clip"):
            value = getattr(self, name)
            if not _number(value) or value <= 0:
                raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
        if self.ctrl_gradient not in ("der", "exact"):
            raise ValueError(f"ctrl_gradient must be der or exact, got {self.ctrl_gradient!r}")
        kind, scale = parse_init(self.ctrl_init)  # a float of an old checkpoint: uniform
        object.__setattr__(self, "ctrl_init", f"{kind}:{scale:g}")
        if self.ctrl_model not in CTRL_MODELS:
            close = difflib.get_close_matches(str(self.ctrl_model), CTRL_MODELS, n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise ValueError(
                f"ctrl_model must be one of {', '.join(CTRL_MODELS)}, got {self.ctrl_model!r}{hint}"
            )
        if self.ctrl_delay not in (0, 1) or isinstance(self.ctrl_delay, bool):
            raise ValueError(f"ctrl_delay must be 0 or 1, got {self.ctrl_delay!r}")
        if (
            isinstance(self.ctrl_record, bool)
            or not isinstance(self.ctrl_record, int)
            or self.ctrl_record < 1
        ):
            raise ValueError(f"ctrl_record must be an integer >= 1, got {self.ctrl_record!r}")


def _number(value: object) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def check_learning_rule(name: str) -> str:
    """The canonical rule name, or a ValueError with a did-you-mean."""
    key = str(name).strip().lower()
    if key not in LEARNING_RULES:
        close = difflib.get_close_matches(key, LEARNING_RULES, n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise ValueError(f"unknown learning rule {name!r}, expected one of {', '.join(LEARNING_RULES)}{hint}")
    return key


def motors(model: Any, default: int = 2) -> int:
    """The number m of motor values a world model takes (its input minus the sensor part)."""
    n_act = getattr(model, "n_motors", None)
    if n_act is not None:
        return int(n_act)
    n_in = getattr(model, "n_in", None)
    if n_in is None:
        return default
    return int(n_in) - (int(model.n_obs) if getattr(model, "inputs", "action") == "action+obs" else 0)


# -- the controller's own model: Sox's x_{t+1} = A y_t + S x_t + b -------------------------------------------
class OwnModel:
    """R replicas of the controller's linear model ``x' = A y + S x + b`` (``extended``: with S and b;
    without, x' = A y). Start as Sox's: A = I (n x m), S = 0.05 I, b = 0."""

    linear = True

    def __init__(self, R: int, m: int, n: int, extended: bool = True) -> None:
        self.extended = extended
        self.A = np.tile(np.eye(n, m), (R, 1, 1))
        self.S = np.tile(np.eye(n) * (SOX_S0 if extended else 0.0), (R, 1, 1))
        self.b = np.zeros((R, n))

    def predict(self, y: np.ndarray, xm: np.ndarray) -> np.ndarray:
        return np.einsum("rji,ri->rj", self.A, y) + np.einsum("rjk,rk->rj", self.S, xm) + self.b

    def learn(self, y: np.ndarray, xm: np.ndarray, x: np.ndarray, eps: float) -> None:
        """Sox's model step on the pattern (y_{t-1}, x_{t-1}) -> x_t (the numpy twin of the kernel)."""
        xi = x - self.predict(y, xm)
        self.A += np.clip(eps * xi[:, :, None] * y[:, None, :], -MODEL_CLIP, MODEL_CLIP)
        if self.extended:
            self.S += np.clip(eps * xi[:, :, None] * xm[:, None, :], -MODEL_CLIP, MODEL_CLIP)
            self.b += np.clip(eps * xi, -MODEL_CLIP, MODEL_CLIP)

    def state_dict(self) -> dict[str, np.ndarray]:
        return {"A": self.A.copy(), "S": self.S.copy(), "b": self.b.copy()}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        for key in ("A", "S", "b"):
            setattr(self, key, np.asarray(state[key], dtype=np.float64).copy())


# -- the model seen from the controller: psi(y, x), M = d psi / d y, S = d psi / d x, the curvature --------
class ModelTerms(NamedTuple):
    """A model at commands y (R, m) and sensor input x (R, n): ``psi (R, n)``, ``M (R, n, m)``,
    ``Mx (R, n, n)`` (None: psi does not depend on x); for the MLP also ``W1 (R, m, H)`` (the motor
    rows of the first layer), ``W1x (R, n, H)`` (the sensor rows, or None), ``W2 (R, H, n)`` and the
    hidden outputs ``a (R, H)`` (curvature terms)."""

    psi: np.ndarray
    M: np.ndarray
    Mx: np.ndarray | None = None
    W1: np.ndarray | None = None
    W1x: np.ndarray | None = None
    W2: np.ndarray | None = None
    a: np.ndarray | None = None


def model_terms(model: Any, y: np.ndarray, xm: np.ndarray | None = None) -> ModelTerms:
    """psi(y, xm) and its Jacobians for an :class:`OwnModel` or an :class:`agents.model.WorldModel`
    (linear or MLP, inputs y or (y, x)); xm is needed where psi depends on x."""
    if isinstance(model, OwnModel):
        assert xm is not None, "the own model x' = A y + S x + b needs the sensor input"
        return ModelTerms(model.predict(y, xm), model.A, model.S if model.extended else None)
    R, spec = model.R, model.spec
    m = y.shape[1]
    n_in, n = spec.sizes[0], spec.sizes[-1]
    with_x = n_in > m
    if with_x:
        assert xm is not None, "a world model of (y, x) needs the sensor input"
        inp = np.concatenate((y, xm), axis=1)
    else:
        inp = y
    Wf = model.weights()  # (R, P)
    if model.linear:
        Wl = Wf.reshape(R, n_in, n)  # x_j = sum_i u_i Wl[i, j]
        Wt = Wl.transpose(0, 2, 1)
        return ModelTerms(np.einsum("ri,rij->rj", inp, Wl), Wt[:, :, :m], Wt[:, :, m:] if with_x else None)
    H = spec.sizes[1]
    bias = spec.bias_value
    k = (n_in + 1) * H
    W1, b1 = Wf[:, : n_in * H].reshape(R, n_in, H), Wf[:, n_in * H : k]
    W2, b2 = Wf[:, k : k + H * n].reshape(R, H, n), Wf[:, k + H * n :]
    a = np.tanh(np.einsum("ri,rik->rk", inp, W1) + bias * b1)
    psi = np.einsum("rk,rkj->rj", a, W2) + bias * b2
    M = np.einsum("rkj,rk,rik->rji", W2, 1.0 - a * a, W1[:, :m])
    if not with_x:
        return ModelTerms(psi, M, None, W1, None, W2, a)
    Mx = np.einsum("rkj,rk,rik->rji", W2, 1.0 - a * a, W1[:, m:])
    return ModelTerms(psi, M, Mx, W1[:, :m], W1[:, m:], W2, a)


def prediction_gradient(
    C: np.ndarray, h: np.ndarray, u: np.ndarray, x: np.ndarray, model: Any, xm: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``E = |x - psi(tanh(C u + h), xm)|^2`` and ``(dE/dC (R, m, n), dE/dh (R, m))``; returns (E, gC, gh).

    xm: the model's sensor input (default u). Derivation: docs/interpretation/controller.md, "prediction".
    """
    xm = u if xm is None else xm
    y = np.tanh(np.einsum("rij,rj->ri", C, u) + h)
    t = model_terms(model, y, xm)
    xi = x - t.psi
    gz = -2.0 * (1.0 - y * y) * np.einsum("rji,rj->ri", t.M, xi)  # dE/dz
    return np.einsum("rj,rj->r", xi, xi), gz[:, :, None] * u[:, None, :], gz


def homeokinesis_gradient(
    C: np.ndarray,
    h: np.ndarray,
    u: np.ndarray,
    x: np.ndarray,
    model: Any,
    reg: float,
    xi_fixed: bool = False,
    xm: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The time-loop error ``E = xi^T Q^-1 xi``, ``Q = L L^T + reg I``, ``L = M G' C (+ S)`` and its gradient.

    u: (R, n) controller inputs; x: (R, n) the sensor values that followed; xm: the model's sensor
    input (default u: Sox's timing, and then L includes S = d psi / d x; given separately, the delay-1
    reading, where psi's x is not the controller's input and L = M G' C). Returns
    ``(E (R,), dE/dC (R, m, n), dE/dh (R, m), L (R, n, n))``. Derivation (exact, also the MLP model's
    curvature): docs/interpretation/controller.md, "homeokinesis". ``xi_fixed``: the gradient through
    L only, xi held as a given error (Der and Martius' update, "der"), not through psi(y).
    """
    s_loop = xm is None
    xm = u if xm is None else xm
    R, n = u.shape
    y = np.tanh(np.einsum("rij,rj->ri", C, u) + h)
    gp = 1.0 - y * y  # g'(z)
    t = model_terms(model, y, xm)
    xi = x - t.psi
    L = t.M * gp[:, None, :] @ C  # (R, n, n): M diag(g') C
    if s_loop and t.Mx is not None:
        L = L + t.Mx
    Q = L @ L.transpose(0, 2, 1) + reg * np.eye(n)
    v = np.linalg.solve(Q, xi[:, :, None])[:, :, 0]  # Q^-1 xi
    w = np.einsum("rji,rj->ri", L, v)  # L^T v
    a = np.einsum("rji,rj->ri", t.M, v)  # M^T v (R, m)
    cw = np.einsum("rij,rj->ri", C, w)  # C w (R, m)
    inner = -2.0 * y * a * cw if xi_fixed else a - 2.0 * y * a * cw  # xi_fixed: Der's gradient
    if t.W1 is not None:  # d M / d y and d S / d y (the MLP's curvature), contracted: W1 p
        assert t.W2 is not None and t.a is not None, "model_terms sets W1, W2 and a together (MLP model)"
        q = np.einsum("rik,ri->rk", t.W1, gp * cw)  # W1^T (g' C w)
        if s_loop and t.W1x is not None:
            q = q + np.einsum("rik,ri->rk", t.W1x, w)  # W1x^T w: S's share of L w
        p = np.einsum("rkj,rj->rk", t.W2, v) * (-2.0 * t.a * (1.0 - t.a * t.a)) * q
        inner = inner + np.einsum("rik,rk->ri", t.W1, p)
    gz = -2.0 * gp * inner
    gC = gz[:, :, None] * u[:, None, :] - 2.0 * (gp * a)[:, :, None] * w[:, None, :]
    return np.einsum("rj,rj->r", xi, v), gC, gz, L


def largest_singular(A: np.ndarray) -> np.ndarray:
    """(R,) the largest singular value of each matrix of A (R, p, q)."""
    return np.linalg.svd(A, compute_uv=False)[:, 0]


def initial_c(seeds: Sequence[int], m: int, n: int, init: str) -> np.ndarray:
    """(R, m, n) C at start: ``uniform:s`` from each replica's Generator ``SeedSequence((seed, 2))``,
    or ``identity:c`` = c I (m x n: motor i reads sensor i, Sox's C.toId() * initFeedbackStrength)."""
    kind, s = parse_init(init)
    if kind == "identity":
        return np.tile(np.eye(m, n) * s, (len(seeds), 1, 1))
    return np.stack([np.random.default_rng([int(k), 2]).uniform(-s, s, (m, n)) for k in seeds])


class ControllerRecord(NamedTuple):
    """What the controller recorded every ``ctrl_record`` steps: steps (K,), C (K, R, m, n),
    h (K, R, m), its model's M = d psi / d y (K, R, n, m) (the own model's A; the world model's W of
    eq. 6.3 or the MLP's Jacobian at the command; NaN before the first step), the loop gain |L| (K, R)
    and |C| (K, R) (largest singular values), the error E (K, R)."""

    steps: np.ndarray
    C: np.ndarray
    h: np.ndarray
    W: np.ndarray
    loop_gain: np.ndarray
    c_gain: np.ndarray
    error: np.ndarray


class LearningController:
    """R replicas of ``y = tanh(C u + h)`` learnt by ``rule`` (prediction or homeokinesis).

    The loop calls ``reset(seeds, x_0, model)`` once, ``learn(model, x_t, y_{t-1})`` after the world
    model's step at every t > 0, and ``controller(t, x_t) -> y_K,t (R, m)``.
    """

    def __init__(self, rule: str, params: LearningParams | None = None) -> None:
        self.rule = check_learning_rule(rule)
        self.params = LearningParams() if params is None else params
        self.name = self.rule
        self.R = 0
        self._kernels: Any = None  # agents.learning_kernel, imported on first use (numba)

    # -- the loop's hooks --------------------------------------------------------------------------------
    def reset(
        self, seeds: Sequence[int], obs: np.ndarray, model: Any = None, n_motors: int | None = None
    ) -> None:
        """C_0 (``ctrl_init``) for R = len(seeds) replicas, n = obs.shape[1] sensors and m motors
        (``n_motors``, else the world model's motor inputs, else 2); the own model at Sox's start."""
        obs = np.asarray(obs, dtype=np.float64)
        self.R, self.n = len(seeds), obs.shape[1]
        self.m = int(n_motors) if n_motors is not None else motors(model) if model is not None else 2
        p = self.params
        self.C = initial_c(seeds, self.m, self.n, p.ctrl_init)
        self.h = np.zeros((self.R, self.m))
        self.own = (
            OwnModel(self.R, self.m, self.n, p.ctrl_model == "own") if p.ctrl_model != "world" else None
        )
        self.x_prev = obs.copy()  # x_{t-1} for delay 1 (x_0 at t = 0: there is no x_{-1})
        self.u = obs.copy()  # the input of the last command
        self.xm = obs.copy()  # the sensor values the last command was computed at (the model's x)
        self.y = np.zeros((self.R, self.m))  # the last command
        self.last_error = np.full(self.R, np.nan)
        self._rec: dict[str, list[np.ndarray]] = {k: [] for k in ControllerRecord._fields}
        self._model: Any = None  # the model of the last learn() (for the recorded loop gain)

    def __call__(self, t: int, obs: np.ndarray) -> np.ndarray:
        if self.R == 0:
            raise RuntimeError("LearningController: reset(seeds, obs) first (the loop does it)")
        x = np.asarray(obs, dtype=np.float64)
        self.u = self.x_prev if self.params.ctrl_delay == 1 else x
        self.x_prev = self.xm = x
        if t % self.params.ctrl_record == 0:
            self._record(t)
        y = self.y = np.empty((self.R, self.m))
        self._kernel().command(self.C, self.h, np.ascontiguousarray(self.u), y)  # tanh(C u + h), compiled
        return y

    def _kernel(self) -> Any:
        if self._kernels is None:
            from agents import learning_kernel

            self._kernels = learning_kernel
        return self._kernels

    def _xm(self) -> np.ndarray:
        """The model's sensor input x_{t-1}: the controller's own input u with Sox's timing."""
        return self.u if self.params.ctrl_delay == 0 else self.xm

    def signal_model(self, world_model: Any) -> Any:
        """The model of the learning signal: the own model, or the loop's world model (``world``)."""
        return self.own if self.own is not None else world_model

    def learn(self, model: Any, x: np.ndarray, y_sent: np.ndarray | None = None) -> None:
        """One gradient step on the last command's pattern (u_{t-1}, x_t); then the own model's step on
        (y_sent, x_{t-1}) -> x_t (y_sent: the command the world got, default the controller's own)."""
        p = self.params
        x = np.asarray(x, dtype=np.float64)
        sig = self._model = self.signal_model(model)
        terms = _linear_terms(sig, self.m, self.R)
        if terms is None:  # the MLP world model: numpy
            self._gradient_step_numpy(sig, x)
        else:
            A, S, b = terms
            E = self.last_error = np.empty(self.R)
            homeo, der, s_loop = self.rule == "homeokinesis", p.ctrl_gradient == "der", p.ctrl_delay == 0
            self._kernel().step_linear(homeo, der, s_loop, self.C, self.h, self.u, self._xm(), A, S, b, x,
                                       p.ctrl_reg, p.ctrl_eps, p.ctrl_eps_h, p.ctrl_clip, E)  # fmt: skip
        self._learn_own(x, y_sent)

    def learn_numpy(self, model: Any, x: np.ndarray, y_sent: np.ndarray | None = None) -> None:
        """The same step with the numpy gradient functions (the compiled kernel's twin; the MLP model)."""
        x = np.asarray(x, dtype=np.float64)
        sig = self._model = self.signal_model(model)
        self._gradient_step_numpy(sig, x)
        if self.own is not None:
            y = self.y if y_sent is None else np.asarray(y_sent, dtype=np.float64)
            self.own.learn(y, self._xm(), x, self.params.ctrl_eps_a)

    def _gradient_step_numpy(self, sig: Any, x: np.ndarray) -> None:
        p = self.params
        xm = None if p.ctrl_delay == 0 else self.xm  # None: the model's x is the controller's input u
        if self.rule == "prediction":
            E, gC, gh = prediction_gradient(self.C, self.h, self.u, x, sig, self._xm())
        else:
            E, gC, gh, _ = homeokinesis_gradient(
                self.C, self.h, self.u, x, sig, p.ctrl_reg, p.ctrl_gradient == "der", xm
            )
        self.C -= np.clip(p.ctrl_eps * gC, -p.ctrl_clip, p.ctrl_clip)
        self.h -= np.clip(p.ctrl_eps_h * gh, -p.ctrl_clip, p.ctrl_clip)
        self.last_error = E

    def _learn_own(self, x: np.ndarray, y_sent: np.ndarray | None) -> None:
        if self.own is None:
            return
        y = self.y if y_sent is None else np.asarray(y_sent, dtype=np.float64)
        o = self.own
        y = np.ascontiguousarray(y)
        eps = self.params.ctrl_eps_a
        self._kernel().learn_model(o.A, o.S, o.b, y, self._xm(), x, eps, MODEL_CLIP, o.extended)

    # -- records, matrices, state --------------------------------------------------------------------------
    def loop_jacobian(self, model: Any, u: np.ndarray | None = None) -> np.ndarray:
        """(R, n, n) L = M G' C (+ S with Sox's timing) at input u (default: the last command's input)."""
        u = self.u if u is None else u
        sig = self.signal_model(model)
        y = np.tanh(np.einsum("rij,rj->ri", self.C, u) + self.h)
        t = model_terms(sig, y, self._xm())
        L = t.M * (1.0 - y * y)[:, None, :] @ self.C
        return L + t.Mx if t.Mx is not None and self.params.ctrl_delay == 0 else L

    def _record(self, t: int) -> None:
        r = self._rec
        r["steps"].append(np.array(t))
        r["C"].append(self.C.copy())
        r["h"].append(self.h.copy())
        gain = np.full(self.R, np.nan)  # |L| at the new command (NaN before the first learning step)
        W = np.full((self.R, self.n, self.m), np.nan)
        if self._model is not None:
            y = np.tanh(np.einsum("rij,rj->ri", self.C, self.u) + self.h)
            terms = model_terms(self._model, y, self._xm())
            W = terms.M
            L = W * (1.0 - y * y)[:, None, :] @ self.C
            if terms.Mx is not None and self.params.ctrl_delay == 0:
                L = L + terms.Mx
            finite = np.isfinite(L).all(axis=(1, 2))
            gain[finite] = largest_singular(L[finite])
        r["W"].append(np.array(W))
        r["loop_gain"].append(gain)
        r["c_gain"].append(largest_singular(self.C))
        r["error"].append(np.array(self.last_error, dtype=np.float64))

    def record(self) -> ControllerRecord:
        """Everything recorded so far, as arrays."""
        if not self._rec["steps"]:
            e = np.empty
            R, n, m = self.R, self.n, self.m
            return ControllerRecord(
                e(0, int), e((0, R, m, n)), e((0, R, m)), e((0, R, n, m)), e((0, R)), e((0, R)), e((0, R))
            )
        return ControllerRecord(*(np.stack(self._rec[k]) for k in ControllerRecord._fields))

    def config(self) -> dict[str, Any]:
        """JSON-able: what agents.checkpoint needs to rebuild this controller."""
        return {"name": self.rule, "learning": asdict(self.params)}

    def state_dict(self) -> dict[str, Any]:
        state = {"C": self.C.copy(), "h": self.h.copy(), "x_prev": self.x_prev.copy(), "u": self.u.copy(),
                 "xm": self.xm.copy(), "y": self.y.copy()}  # fmt: skip
        if self.own is not None:
            state.update({f"own_{k}": v for k, v in self.own.state_dict().items()})
        return state

    def load_state_dict(self, state: dict[str, Any]) -> None:
        C = np.asarray(state["C"], dtype=np.float64)
        if C.shape != self.C.shape:
            raise ValueError(f"controller state C has shape {C.shape}, this controller {self.C.shape}")
        self.C = C.copy()
        for key in ("h", "x_prev", "u", "xm", "y"):
            if key in state:  # xm, y: not in checkpoints before issue 21
                setattr(self, key, np.asarray(state[key], dtype=np.float64).copy())
        if self.own is not None:
            if "own_A" not in state:
                raise ValueError("checkpoint holds no own model (A, S, b) of the controller")
            self.own.load_state_dict({k: state[f"own_{k}"] for k in ("A", "S", "b")})


def _linear_terms(model: Any, m: int, R: int) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """(A (R, n, m), S (R, n, n), b (R, n)) of a linear model for the compiled kernel, or None (MLP)."""
    if isinstance(model, OwnModel):
        return model.A, model.S, model.b
    if not model.linear:
        return None
    n_in, n = model.spec.sizes[0], model.spec.sizes[-1]
    Wl = model.groups[0][2].W if len(model.groups) == 1 else model.weights()
    Wt = np.asarray(Wl).reshape(R, n_in, n).transpose(0, 2, 1)  # (R, n, n_in): x_j = sum_i Wt[j, i] u_i
    S = np.ascontiguousarray(Wt[:, :, m:]) if n_in > m else np.zeros((R, n, n))
    return np.ascontiguousarray(Wt[:, :, :m]), S, np.zeros((R, n))


def make_learning_controller(name: str, params: LearningParams | None = None) -> LearningController:
    """``prediction`` or ``homeokinesis`` (ValueError with a did-you-mean otherwise)."""
    return LearningController(name, params)


def make_any_controller(name: Any, params: Any = None, learning: LearningParams | None = None) -> Any:
    """A learnt controller (``prediction``, ``homeokinesis``) or any controller of
    :func:`agents.controllers.make_controller` (``params``: its ControllerParams)."""
    from agents.controllers import make_controller

    if isinstance(name, str) and name.strip().lower() in LEARNING_RULES:
        return LearningController(name, learning)
    try:
        return make_controller(name, params)
    except ValueError as err:
        if not str(err).startswith("unknown controller"):  # a known controller's bad values: as they are
            raise
        close = difflib.get_close_matches(str(name).strip().lower(), LEARNING_RULES, n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise ValueError(f"{err} (or a learnt controller: {', '.join(LEARNING_RULES)}){hint}") from None
