"""Controllers that learn with the world model: the loop of Fig. 6.2 that §6.1 sets up and leaves out.

The controller is the one-layer network of homeokinesis (Der), batched over R replicas::

    y_t = g(C u_t + h),  g = tanh,  u_t = x_{t-d}  (d = delay: 1 "lives in the past", Fig. 6.2)

with C ``(R, 2, n)`` for n sensors and h ``(R, 2)``; tabula rasa: C uniform in [-c, c] from each
replica's own Generator (``SeedSequence((seed, 2))``), h = 0. After the world model has learnt on the
pattern (y_{t-1}, x_t), the loop calls :meth:`LearningController.learn` with the model and x_t; the
controller then takes one gradient step on the pattern of its own last command, ``(u_{t-1}, x_t)``:

* ``prediction`` (§6.1, "we learn the world model and the controller using the error between the
  predicted sensor values and the actual sensor values"): ``E = |xi|^2``, ``xi = x_t - psi(g(C u + h))``,
  the error propagated through the model psi into C and h;
* ``homeokinesis`` (Der's time-loop error): with the loop Jacobian ``L = M G' C`` (M = d psi / d y at the
  command, G' = diag(g'(z))), ``E = xi^T (L L^T + lambda I)^-1 xi`` — the squared reconstruction error
  of the controller's input from x_t through the inverted loop, with the Tikhonov term lambda
  (``ctrl_reg``) that keeps E finite where L is (near) singular (tabula rasa, C ~ 0; more sensors
  than motors, where L L^T has rank 2).

Both gradients are exact (also the model's curvature for the MLP model) and derived in
docs/interpretation/controller.md; tests/agents/test_learning_controller.py checks them against
finite differences. A step is ``C -= clip(eps * dE/dC)`` elementwise (LpzRobots' "squash size"), the
same for h, so one noisy step cannot throw the loop into saturation.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from typing import Any, NamedTuple

import numpy as np

LEARNING_RULES: tuple[str, ...] = ("prediction", "homeokinesis")


@dataclass(frozen=True)
class LearningParams:
    """Parameters of the learnt controller y = tanh(C x_{t-d} + h) and its learning rule."""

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
    ctrl_init: float = field(
        default=0.1,
        metadata={
            "help": "learnt controller: C uniform in [-s, s] at start (tabula rasa).",
            "range": "[0, 10]",
        },
    )
    ctrl_delay: int = field(
        default=1,
        metadata={
            "help": "learnt controller: input x_{t-d}; 1 = 'lives in the past' (Fig. 6.2), 0 = x_t.",
            "range": "0, 1",
        },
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
        for name in ("ctrl_eps", "ctrl_eps_h", "ctrl_init"):
            value = getattr(self, name)
            if not _number(value) or not 0 <= value <= 10:
                raise ValueError(f"{name} must be a number in [0, 10], got {value!r}")
        for name in ("ctrl_reg", "ctrl_clip"):
            value = getattr(self, name)
            if not _number(value) or value <= 0:
                raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
        if self.ctrl_gradient not in ("der", "exact"):
            raise ValueError(f"ctrl_gradient must be der or exact, got {self.ctrl_gradient!r}")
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


# -- the model seen from the controller: psi(y), M = d psi / d y and its curvature ----------------------
class ModelTerms(NamedTuple):
    """The world model at commands y of R replicas: ``psi (R, n)``, ``M (R, n, 2)``; for the MLP model
    also ``W1 (R, 2, H)``, ``W2 (R, H, n)`` and the hidden outputs ``a (R, H)`` (curvature term)."""

    psi: np.ndarray
    M: np.ndarray
    W1: np.ndarray | None = None
    W2: np.ndarray | None = None
    a: np.ndarray | None = None


def model_terms(model: Any, y: np.ndarray) -> ModelTerms:
    """psi(y) and its Jacobian for an :class:`agents.model.WorldModel` (linear or 2-H-n MLP)."""
    R, spec = model.R, model.spec
    n_in, n = spec.sizes[0], spec.sizes[-1]
    if n_in != 2:  # a model of (y, x) -> x would add its d psi / d x to L (not derived here)
        raise ValueError(
            f"the learnt controller needs a world model of the two motor values y only, got {n_in} inputs"
        )
    Wf = model.weights()  # (R, P)
    if model.linear:
        Wl = Wf.reshape(R, n_in, n)  # x_j = sum_i y_i Wl[i, j]
        return ModelTerms(np.einsum("ri,rij->rj", y, Wl), Wl.transpose(0, 2, 1))
    H = spec.sizes[1]
    b = spec.bias_value
    k = (n_in + 1) * H
    W1, b1 = Wf[:, : n_in * H].reshape(R, n_in, H), Wf[:, n_in * H : k]
    W2, b2 = Wf[:, k : k + H * n].reshape(R, H, n), Wf[:, k + H * n :]
    a = np.tanh(np.einsum("ri,rik->rk", y, W1) + b * b1)
    psi = np.einsum("rk,rkj->rj", a, W2) + b * b2
    M = np.einsum("rkj,rk,rik->rji", W2, 1.0 - a * a, W1)
    return ModelTerms(psi, M, W1, W2, a)


def prediction_gradient(
    C: np.ndarray, h: np.ndarray, u: np.ndarray, x: np.ndarray, model: Any
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``E = |x - psi(tanh(C u + h))|^2`` and ``(dE/dC (R, 2, n), dE/dh (R, 2))``; returns (E, gC, gh).

    Derivation: docs/interpretation/controller.md, "prediction".
    """
    y = np.tanh(np.einsum("rij,rj->ri", C, u) + h)
    m = model_terms(model, y)
    xi = x - m.psi
    gz = -2.0 * (1.0 - y * y) * np.einsum("rji,rj->ri", m.M, xi)  # dE/dz
    return np.einsum("rj,rj->r", xi, xi), gz[:, :, None] * u[:, None, :], gz


def homeokinesis_gradient(
    C: np.ndarray,
    h: np.ndarray,
    u: np.ndarray,
    x: np.ndarray,
    model: Any,
    reg: float,
    xi_fixed: bool = False,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The time-loop error ``E = xi^T Q^-1 xi``, ``Q = L L^T + reg I``, ``L = M G' C`` and its gradient.

    u: (R, n) controller inputs; x: (R, n) the sensor values that followed. Returns
    ``(E (R,), dE/dC (R, 2, n), dE/dh (R, 2), L (R, n, n))``. Derivation (exact, also the MLP model's
    curvature): docs/interpretation/controller.md, "homeokinesis". ``xi_fixed``: the gradient through
    L only, xi held as a given error (Der and Martius' update, "der"), not through psi(y).
    """
    R, n = u.shape
    y = np.tanh(np.einsum("rij,rj->ri", C, u) + h)
    gp = 1.0 - y * y  # g'(z)
    m = model_terms(model, y)
    xi = x - m.psi
    L = m.M * gp[:, None, :] @ C  # (R, n, n): M diag(g') C
    Q = L @ L.transpose(0, 2, 1) + reg * np.eye(n)
    v = np.linalg.solve(Q, xi[:, :, None])[:, :, 0]  # Q^-1 xi
    w = np.einsum("rji,rj->ri", L, v)  # L^T v
    a = np.einsum("rji,rj->ri", m.M, v)  # M^T v (R, 2)
    cw = np.einsum("rij,rj->ri", C, w)  # C w (R, 2)
    inner = -2.0 * y * a * cw if xi_fixed else a - 2.0 * y * a * cw  # xi_fixed: Der's gradient
    if m.W1 is not None:  # d M / d y (the MLP's curvature), contracted: W1 p
        assert m.W2 is not None and m.a is not None, "model_terms sets W1, W2 and a together (MLP model)"
        q = gp * cw
        p = (
            np.einsum("rkj,rj->rk", m.W2, v)
            * (-2.0 * m.a * (1.0 - m.a * m.a))
            * np.einsum("rik,ri->rk", m.W1, q)
        )
        inner = inner + np.einsum("rik,rk->ri", m.W1, p)
    gz = -2.0 * gp * inner
    gC = gz[:, :, None] * u[:, None, :] - 2.0 * (gp * a)[:, :, None] * w[:, None, :]
    return np.einsum("rj,rj->r", xi, v), gC, gz, L


def largest_singular(A: np.ndarray) -> np.ndarray:
    """(R,) the largest singular value of each matrix of A (R, p, q)."""
    return np.linalg.svd(A, compute_uv=False)[:, 0]


class ControllerRecord(NamedTuple):
    """What the controller recorded every ``ctrl_record`` steps: steps (K,), C (K, R, 2, n),
    h (K, R, 2), the model's W (K, R, n, 2) (x = W y of eq. 6.3; the MLP's Jacobian d psi / d y at the
    command; NaN before the model's first step), the loop gain |L| (K, R) and |C| (K, R) (largest
    singular values), the error E (K, R)."""

    steps: np.ndarray
    C: np.ndarray
    h: np.ndarray
    W: np.ndarray
    loop_gain: np.ndarray
    c_gain: np.ndarray
    error: np.ndarray


class LearningController:
    """R replicas of ``y = tanh(C u + h)`` learnt by ``rule`` (prediction or homeokinesis).

    The loop calls ``reset(seeds, x_0)`` once, ``learn(model, x_t)`` after the model's step at every
    t > 0, and ``controller(t, x_t) -> y_K,t (R, 2)``.
    """

    def __init__(self, rule: str, params: LearningParams | None = None) -> None:
        self.rule = check_learning_rule(rule)
        self.params = LearningParams() if params is None else params
        self.name = self.rule
        self.R = 0
        self._kernels: Any = None  # agents.learning_kernel, imported on first use (numba)

    # -- the loop's hooks --------------------------------------------------------------------------------
    def reset(self, seeds: Sequence[int], obs: np.ndarray, model: Any = None) -> None:
        """Tabula rasa for R = len(seeds) replicas with n = obs.shape[1] sensors; ``model`` (the loop's
        world model) is checked: its input must be the motor values y only."""
        n_in = getattr(model, "n_in", 2)
        if n_in != 2:
            raise ValueError(
                f"the learnt controller needs a world model of the two motor values y only "
                f"(model_inputs = 'action'), got {n_in} inputs ({getattr(model, 'inputs', '?')!r})"
            )
        obs = np.asarray(obs, dtype=np.float64)
        self.R, self.n = len(seeds), obs.shape[1]
        s = self.params.ctrl_init
        self.C = np.stack([np.random.default_rng([int(k), 2]).uniform(-s, s, (2, self.n)) for k in seeds])
        self.h = np.zeros((self.R, 2))
        self.x_prev = obs.copy()  # x_{t-1} for delay 1 (x_0 at t = 0: there is no x_{-1})
        self.u = np.zeros((self.R, self.n))  # the input of the last command
        self.last_error = np.full(self.R, np.nan)
        self._rec: dict[str, list[np.ndarray]] = {k: [] for k in ControllerRecord._fields}
        self._model: Any = None  # the world model of the last learn() (for the recorded loop gain)

    def __call__(self, t: int, obs: np.ndarray) -> np.ndarray:
        if self.R == 0:
            raise RuntimeError("LearningController: reset(seeds, obs) first (the loop does it)")
        x = np.asarray(obs, dtype=np.float64)
        self.u = self.x_prev if self.params.ctrl_delay == 1 else x
        self.x_prev = x
        if t % self.params.ctrl_record == 0:
            self._record(t)
        if self._kernels is None:
            from agents import learning_kernel

            self._kernels = learning_kernel
        y = np.empty((self.R, 2))
        self._kernels.command(self.C, self.h, np.ascontiguousarray(self.u), y)  # tanh(C u + h), compiled
        return y

    def learn(self, model: Any, x: np.ndarray) -> None:
        """One gradient step on the last command's pattern (u_{t-1}, x_t), with the model after its step."""
        p = self.params
        x = np.asarray(x, dtype=np.float64)
        self._model = model
        if self.n == 2 and tuple(model.spec.sizes) == (2, 2):  # compiled (agents/learning_kernel.py)
            if self._kernels is None:
                from agents import learning_kernel

                self._kernels = learning_kernel
            W = model.groups[0][2].W if len(model.groups) == 1 else model.weights()
            E = self.last_error = np.empty(self.R)
            homeo, der = self.rule == "homeokinesis", p.ctrl_gradient == "der"
            self._kernels.step_linear2(homeo, der, self.C, self.h, self.u, x, W, p.ctrl_reg, p.ctrl_eps,
                                       p.ctrl_eps_h, p.ctrl_clip, E)  # fmt: skip
            return
        self.learn_numpy(model, x)

    def learn_numpy(self, model: Any, x: np.ndarray) -> None:
        """The same step with the numpy gradient functions (any sensor dimension, the MLP model)."""
        p = self.params
        x = np.asarray(x, dtype=np.float64)
        self._model = model
        if self.rule == "prediction":
            E, gC, gh = prediction_gradient(self.C, self.h, self.u, x, model)
        else:
            E, gC, gh, _ = homeokinesis_gradient(
                self.C, self.h, self.u, x, model, p.ctrl_reg, p.ctrl_gradient == "der"
            )
        self.C -= np.clip(p.ctrl_eps * gC, -p.ctrl_clip, p.ctrl_clip)
        self.h -= np.clip(p.ctrl_eps_h * gh, -p.ctrl_clip, p.ctrl_clip)
        self.last_error = E

    # -- records, matrices, state --------------------------------------------------------------------------
    def loop_jacobian(self, model: Any, u: np.ndarray | None = None) -> np.ndarray:
        """(R, n, n) L = M G' C at input u (default: the last command's input)."""
        u = self.u if u is None else u
        y = np.tanh(np.einsum("rij,rj->ri", self.C, u) + self.h)
        return model_terms(model, y).M * (1.0 - y * y)[:, None, :] @ self.C

    def _record(self, t: int) -> None:
        r = self._rec
        r["steps"].append(np.array(t))
        r["C"].append(self.C.copy())
        r["h"].append(self.h.copy())
        gain = np.full(self.R, np.nan)  # |L| at the new command (NaN before the model's first step)
        W = np.full((self.R, self.n, 2), np.nan)
        if self._model is not None:
            y = np.tanh(np.einsum("rij,rj->ri", self.C, self.u) + self.h)
            W = model_terms(self._model, y).M
            L = W * (1.0 - y * y)[:, None, :] @ self.C
            finite = np.isfinite(L).all(axis=(1, 2))
            gain[finite] = largest_singular(L[finite])
        r["W"].append(W)
        r["loop_gain"].append(gain)
        r["c_gain"].append(largest_singular(self.C))
        r["error"].append(np.array(self.last_error, dtype=np.float64))

    def record(self) -> ControllerRecord:
        """Everything recorded so far, as arrays."""
        if not self._rec["steps"]:
            e = np.empty
            R, n = self.R, self.n
            return ControllerRecord(
                e(0, int), e((0, R, 2, n)), e((0, R, 2)), e((0, R, n, 2)), e((0, R)), e((0, R)), e((0, R))
            )
        return ControllerRecord(*(np.stack(self._rec[k]) for k in ControllerRecord._fields))

    def config(self) -> dict[str, Any]:
        """JSON-able: what agents.checkpoint needs to rebuild this controller."""
        return {"name": self.rule, "learning": asdict(self.params)}

    def state_dict(self) -> dict[str, Any]:
        return {"C": self.C.copy(), "h": self.h.copy(), "x_prev": self.x_prev.copy(), "u": self.u.copy()}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        C = np.asarray(state["C"], dtype=np.float64)
        if C.shape != self.C.shape:
            raise ValueError(f"controller state C has shape {C.shape}, this controller {self.C.shape}")
        self.C = C.copy()
        self.h = np.asarray(state["h"], dtype=np.float64).copy()
        self.x_prev = np.asarray(state["x_prev"], dtype=np.float64).copy()
        self.u = np.asarray(state["u"], dtype=np.float64).copy()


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
        close = difflib.get_close_matches(str(name).strip().lower(), LEARNING_RULES, n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise ValueError(f"{err} (or a learnt controller: {', '.join(LEARNING_RULES)}){hint}") from None
