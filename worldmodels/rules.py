"""The learners: one object per (rule, network, parameters), stepping R replicas online.

``make_learner(rule, net, params)`` returns a ``Learner`` that updates ``net.W`` in place. ``learn(x,
target)`` presents one pattern per replica (Alg. 1, 3, 4 or §4.5.2); ``learn_sequence(X, T)`` presents
S patterns per replica in one call (the same as S calls of ``learn``, bit for bit). Rules: ``RULES``.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from worldmodels.kernels import learn_kernel
from worldmodels.network import Network
from worldmodels.params import N_PARAMS, N_PARAMS_V1, N_PARAMS_V2, P_FORWARDS, RULES, LearnParams, check_rule


class LearnInfo(NamedTuple):
    """What one learning step reports, per replica (fresh arrays on every call).

    learn: v (R, n_in), iterations (R,), error (R,), hit_max (R,); learn_sequence: a leading S axis.
    """

    v: np.ndarray  # input shift found before learning; x_virtual = x + v (0 for backprop)
    iterations: np.ndarray  # int64 shift iterations used (summed over sub-networks for backmodel*)
    error: np.ndarray  # squared output error E (eq. 3.4) before learning, at the real input; nan if inactive
    hit_max: np.ndarray  # bool: max_iter reached without meeting eq. 4.7 (any sub-network)

    @property
    def shift_norm(self) -> np.ndarray:
        """|v| per replica: (R,) (or (S, R))."""
        return np.sqrt(np.sum(self.v * self.v, axis=-1))


class KernelArgs(NamedTuple):
    """The leading arguments of ``learn_kernel`` for one learner, for callers that step it from their own
    numba code (agents/fast.py): ``learn_kernel(*learner.kernel_args(), X, T, active, V, ITER, ERR, HIT)``
    is ``learner.learn_sequence(X, T, active)`` without the checks. The arrays are the learner's own
    (the kernel updates W and M in place)."""

    rule: int  # the kernel's rule code (index in RULES; may be a shorter equivalent path)
    W: np.ndarray  # (R, P) weights of the network
    M: np.ndarray  # (R, P) momentum state
    table: np.ndarray  # (L + 1, 5) int64 layout table (NetworkSpec.table)
    bias_value: float  # output of the bias units
    params: np.ndarray  # (R, N_PARAMS) float64 parameter table (LearnParams.pack)


class Learner:
    """Applies ``rule`` to the R replicas of ``net`` (whose weights it changes in place)."""

    def __init__(self, rule: str, net: Network, params: LearnParams) -> None:
        self.rule = check_rule(rule)
        if rule == "backmodelsim" and (np.any(params.momentum) or np.any(params.weight_decay)):
            raise ValueError(
                f"backmodelsim takes plain weight steps: momentum and weight_decay must be 0, "
                f"got momentum={params.momentum}, weight_decay={params.weight_decay}"
            )
        if rule == "backmodelsim" and params.penalty_lambda is not None:
            raise ValueError(
                "backmodelsim stops by eq. 4.7 (gamma); penalty_lambda must be None, "
                f"got {params.penalty_lambda}"
            )
        self.net = net
        self.params = params
        self._code = RULES.index(rule)
        if rule == "backmodel-fullbp" and len(net.spec.sizes) == 2:
            # one sub-network: Alg. 4 + BACKPROP is Alg. 3 step for step (tested), so use its shorter path
            self._code = RULES.index("backmodelgiant")
        self._prm = params.for_rule(rule).pack(net.R)  # shift_method "auto": the rule's default scheme
        self.M = np.zeros_like(net.W)  # momentum state: the last weight change (eq. 3.7)
        self._all = np.ones(net.R, dtype=np.bool_)
        self._n_in, self._n_out = net.spec.n_in, net.spec.n_out

    def kernel_args(self) -> KernelArgs:
        """The arguments ``learn_kernel`` takes before the patterns (see ``KernelArgs``)."""
        net = self.net
        return KernelArgs(self._code, net.W, self.M, net.table, float(net.spec.bias_value), self._prm)

    def forward_passes(self) -> np.ndarray:
        """(R,) feed-forward passes the shift loops have computed so far, per replica (a diagnostic of
        cost: ``LearnInfo.iterations`` also counts the iterations skipped once eps is stuck at eps_min)."""
        return self._prm[:, P_FORWARDS].copy()

    def _active(self, active: np.ndarray | None) -> np.ndarray:
        if active is None:
            return self._all
        active = np.asarray(active)
        if active.shape != (self.net.R,) or active.dtype != np.bool_:
            raise ValueError(
                f"active must be a ({self.net.R},) bool array, got {active.dtype} {active.shape}"
            )
        return active

    def learn_sequence(self, X: np.ndarray, T: np.ndarray, active: np.ndarray | None = None) -> LearnInfo:
        """S online steps per replica: X (S, R, n_in), T (S, R, n_out); active (R,) bool leaves the
        inactive replicas untouched. Returns LearnInfo with arrays (S, R, ...)."""
        net = self.net
        X = np.ascontiguousarray(X, dtype=np.float64)
        T = np.ascontiguousarray(T, dtype=np.float64)
        R = net.R
        if X.ndim != 3 or X.shape[1:] != (R, self._n_in):
            raise ValueError(f"X must have shape (S, {R}, {self._n_in}), got {X.shape}")
        if T.shape != (X.shape[0], R, self._n_out):
            raise ValueError(f"T must have shape ({X.shape[0]}, {R}, {self._n_out}), got {T.shape}")
        S = X.shape[0]
        V = np.empty((S, R, self._n_in))
        ITER = np.empty((S, R), dtype=np.int64)
        ERR = np.empty((S, R))
        HIT = np.empty((S, R), dtype=np.bool_)
        learn_kernel(
            self._code,
            net.W,
            self.M,
            net.table,
            net.spec.bias_value,
            self._prm,
            X,
            T,
            self._active(active),
            V,
            ITER,
            ERR,
            HIT,
        )
        return LearnInfo(V, ITER, ERR, HIT)

    def learn(self, x: np.ndarray, target: np.ndarray, active: np.ndarray | None = None) -> LearnInfo:
        """One online step per replica: x (R, n_in), target (R, n_out). Returns LearnInfo (R, ...)."""
        R = self.net.R
        x = np.ascontiguousarray(x, dtype=np.float64)
        target = np.ascontiguousarray(target, dtype=np.float64)
        if x.shape != (R, self._n_in) or target.shape != (R, self._n_out):
            raise ValueError(
                f"x and target must have shapes ({R}, {self._n_in}) and ({R}, {self._n_out}), "
                f"got {x.shape} and {target.shape}"
            )
        V = np.empty((1, R, self._n_in))
        ITER = np.empty((1, R), dtype=np.int64)
        ERR = np.empty((1, R))
        HIT = np.empty((1, R), dtype=np.bool_)
        net, act = self.net, self._active(active)
        bv = net.spec.bias_value
        learn_kernel(
            self._code, net.W, self.M, net.table, bv, self._prm, x[None], target[None], act, V, ITER, ERR, HIT
        )
        return LearnInfo(V[0], ITER[0], ERR[0], HIT[0])

    # -- checkpoints: plain numpy arrays and scalars, no pickle ----------------------------------------
    def state_dict(self) -> dict[str, np.ndarray | str | float]:
        spec = self.net.spec
        return {
            "rule": self.rule,
            "W": self.net.W.copy(),
            "M": self.M.copy(),
            "params": self._prm.copy(),
            "sizes": np.array(spec.sizes, dtype=np.int64),
            "activations": np.array(spec.activations),
            "bias": np.array(spec.bias, dtype=np.bool_),
            "bias_value": spec.bias_value,
        }

    def load_state_dict(self, state: dict) -> None:
        """Restore weights, momentum state and parameter table saved by ``state_dict``."""
        spec = self.net.spec
        if str(state["rule"]) != self.rule:
            raise ValueError(f"state is of rule {str(state['rule'])!r}, this learner is {self.rule!r}")
        if tuple(int(s) for s in state["sizes"]) != spec.sizes:
            raise ValueError(f"state has sizes {tuple(state['sizes'])}, the network {spec.sizes}")
        params = np.asarray(state["params"], dtype=np.float64)
        if params.shape in ((self.net.R, N_PARAMS_V1), (self.net.R, N_PARAMS_V2)):
            # saved before the shift options or the warm start: their defaults and empty state (0)
            pad = np.zeros((self.net.R, N_PARAMS - params.shape[1]))
            params = np.concatenate([params, pad], axis=1)
        state = {**state, "params": params}
        for key, shape in (("W", self.net.W.shape), ("M", self.M.shape), ("params", (self.net.R, N_PARAMS))):
            if np.shape(state[key]) != shape:
                raise ValueError(f"state[{key!r}] must have shape {shape}, got {np.shape(state[key])}")
        self.net.W[...] = state["W"]
        self.M[...] = state["M"]
        self._prm[...] = state["params"]


def make_learner(rule: str, net: Network, params: LearnParams | None = None) -> Learner:
    """A learner of ``rule`` (one of RULES; unknown names get a did-you-mean) for ``net``."""
    return Learner(rule, net, LearnParams() if params is None else params)
