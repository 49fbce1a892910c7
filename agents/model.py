"""The loop's online world model: ``x_{t+1} = psi(y_t)`` for R replicas, possibly with different rules.

Thesis §6.2: the linear 2x2 model ``x = W y`` without bias (eq. 6.3), learnt online by a
``worldmodels`` rule (BACKPROP or a backward-modelling rule) with weight damping (§6.2.1). For Turni-v0
an MLP 2-n-2 is offered (tanh hidden units with bias, linear outputs), since walls make that world
nonlinear. Any body: n motors and m sensors give the linear n x m model or the MLP n-H-m (n + m inputs
for ``action+obs``); nothing here assumes two motors.

Replicas are grouped by learning rule (one ``worldmodels`` learner per group, so a batch may hold
``passive/backprop`` next to ``middle/backmodel``); each replica draws its initial weights from its own
Generator, so a replica's run does not depend on the batch it is in.

The virtual controller value is the model's shifted input ``y + v`` (§4.2, eq. 4.3); ``learn`` returns
the shift ``v`` found for the pair (y, x) before the weights change, and the error E at the real input.
For a single-layer net the layer-wise BACKMODEL shift is the whole-network shift.

Model inputs (``ModelParams.model_inputs``): ``action`` is eq. 6.3's ``x_{t+1} = psi(y_t)``; ``action+obs``
is §6.1's "the inputs for the world model are the controller and sensor values", ``x_{t+1} = psi(y_t,
x_t)``, input ``u_t = (y_t, x_t)`` (controller values first). Backward modelling then shifts both parts
(Fig. 6.2): ``v = (v_y, v_x)``, the virtual controller value ``y + v_y`` and the virtual sensor value
``x + v_x``; the strategies act on the controller part.

det (:func:`motor_det`, docs/interpretation/loop.md "det for n motors"): J = d x_hat / d y, the model's
motor Jacobian (m sensors x n motors, the controller columns of d psi / d u). Where the world names the
n sensors that measure the motors' response (``motor_sensors``: the Turni robots' two wheel speeds), or
m = n, det is the determinant of that square block, which is det W of eq. 6.3 for the 2x2 model. Else
it is the product of J's singular values, ``sqrt(det(J^T J))`` (m > n) or ``sqrt(det(J J^T))`` (m < n):
the factor by which the model stretches a motor volume, >= 0 (the sign, the basin, is not defined).

``ModelParams.residual`` (``action+obs`` only): the net learns the change, ``x_hat_{t+1} = x_t +
psi(y_t, x_t)``, the sensor inputs reaching the outputs through an identity skip path (sensors that
persist: wheel speeds with a motor lag, IR readings). The net's target is ``x_{t+1} - x_t`` and its
shift is the shift of its input; the skip path does not depend on y, so the det metric is unchanged.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numba
import numpy as np

from agents.params import ModelParams, init_scale
from worldmodels import RULES, LearnParams, Network, NetworkSpec, make_learner
from worldmodels.rules import Learner


def check_rule(name: str) -> str:
    """The canonical learning-rule name, or a ValueError with a did-you-mean."""
    key = str(name).strip().lower()
    if key not in RULES:
        import difflib

        close = difflib.get_close_matches(key, RULES, n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise ValueError(f"unknown learner {name!r}, expected one of {', '.join(RULES)}{hint}")
    return key


def network_spec(params: ModelParams, n_in: int = 2, n_out: int = 2) -> NetworkSpec:
    """The NetworkSpec: linear n_in x n_out without bias (eq. 6.3: 2x2), or n_in-n-n_out with a tanh
    hidden layer (with bias) and linear outputs."""
    if params.hidden == 0:
        return NetworkSpec(sizes=(n_in, n_out), activations=("linear",), bias=(False,))
    return NetworkSpec(sizes=(n_in, params.hidden, n_out), activations=("tanh", "linear"), bias=(True, True))


def learn_params(params: ModelParams) -> LearnParams:
    """The learning rule's parameters (worldmodels.LearnParams) of the model parameters."""
    return params.learn_params()


def initial_network(params: ModelParams, spec: NetworkSpec, rngs: Sequence[np.random.Generator]) -> Network:
    """R = len(rngs) networks: uniform in [-init, init] from each replica's Generator (tabula rasa), or
    W = I for ``init = 'identity'`` (the correct model of the identity world; linear square models only)."""
    scale = init_scale(params.init)
    if scale is not None:
        return Network.init(spec, list(rngs), init=scale)
    n_in, n_out = spec.sizes[0], spec.sizes[-1]
    if params.hidden != 0 or n_in != n_out:
        raise ValueError(
            f"init 'identity' is only defined for the linear square model (hidden = 0), "
            f"got hidden = {params.hidden}, {n_in} inputs, {n_out} outputs"
        )
    return Network.from_weights(spec, [np.tile(np.eye(n_in), (len(rngs), 1, 1))])


@numba.njit(cache=True)
def _det_lu(A: np.ndarray) -> float:
    """det of a square matrix by Gaussian elimination with partial pivoting (one code path, called by the
    reference loop and the compiled one, so both give the same bits)."""
    n = A.shape[0]
    M = A.copy()
    d = 1.0
    for k in range(n):
        p = k
        for i in range(k + 1, n):
            if abs(M[i, k]) > abs(M[p, k]):
                p = i
        if M[p, k] == 0.0:
            return 0.0
        if p != k:
            for j in range(n):
                M[k, j], M[p, j] = M[p, j], M[k, j]
            d = -d
        d *= M[k, k]
        for i in range(k + 1, n):
            f = M[i, k] / M[k, k]
            for j in range(k, n):
                M[i, j] -= f * M[k, j]
    return d


@numba.njit(cache=True)
def motor_det_kernel(J: np.ndarray, rows: np.ndarray, out: np.ndarray) -> None:
    """out (R,): det of the square block ``J[:, rows, :]`` if ``rows`` is not empty or J is square, else
    the product of J's singular values via its Gram matrix. J: (R, m, n) motor Jacobians."""
    R, m, n = J.shape
    for r in range(R):
        if rows.shape[0] > 0:
            B = np.empty((n, n))
            for i in range(n):
                for j in range(n):
                    B[i, j] = J[r, rows[i], j]
            out[r] = _det_lu(B)
        elif m == n:
            out[r] = _det_lu(J[r])
        else:
            k = min(m, n)
            G = np.zeros((k, k))
            for i in range(k):
                for j in range(k):
                    acc = 0.0
                    if m > n:  # J^T J
                        for o in range(m):
                            acc += J[r, o, i] * J[r, o, j]
                    else:  # J J^T
                        for o in range(n):
                            acc += J[r, i, o] * J[r, j, o]
                    G[i, j] = acc
            out[r] = math.sqrt(max(_det_lu(G), 0.0))


def motor_det(J: np.ndarray, rows: Sequence[int] | None = None) -> np.ndarray:
    """(R,) det of the motor Jacobians ``J (R, m, n)`` (module docstring): of the block of sensors ``rows``
    (n of them), of J itself when m = n, else the product of its singular values. 1 and 2 motors with a
    square block in numpy (det W of eq. 6.3 as the thesis writes it), the rest compiled."""
    J = np.asarray(J, dtype=np.float64)
    R, m, n = J.shape
    idx = np.arange(n) if rows is None and m == n else np.asarray(rows if rows is not None else [], np.int64)
    if idx.size == n and n <= 2:
        B = J[:, idx, :]
        if n == 1:
            return B[:, 0, 0].copy()
        return B[:, 0, 0] * B[:, 1, 1] - B[:, 0, 1] * B[:, 1, 0]
    out = np.empty(R)
    motor_det_kernel(np.ascontiguousarray(J), idx, out)
    return out


class WorldModel:
    """R replicas of the world model; ``rules[r]`` is replica r's learning rule, ``rngs[r]`` its init RNG.

    n_motors, n_obs: the body's motors and sensors; motor_sensors: the sensors whose square block of
    d x_hat / d y is det (None: J itself if square, else the product of its singular values).
    """

    def __init__(
        self,
        rules: Sequence[str],
        params: ModelParams,
        rngs: Sequence[np.random.Generator],
        n_obs: int = 2,
        n_motors: int = 2,
        motor_sensors: Sequence[int] | None = None,
    ) -> None:
        if len(rules) != len(rngs):
            raise ValueError(
                f"need one rule per replica and one rng per replica, got {len(rules)} and {len(rngs)}"
            )
        self.params = params
        self.rules = [check_rule(r) for r in rules]
        self.R = len(self.rules)
        self.n_obs = int(n_obs)
        self.n_motors = int(n_motors)
        if self.n_obs < 1 or self.n_motors < 1:
            raise ValueError(f"the model needs n_motors >= 1 and n_obs >= 1, got {n_motors} and {n_obs}")
        self.motor_sensors = None if motor_sensors is None else tuple(int(i) for i in motor_sensors)
        if self.motor_sensors is not None and (
            len(self.motor_sensors) != self.n_motors
            or not all(0 <= i < self.n_obs for i in self.motor_sensors)
        ):
            raise ValueError(
                f"motor_sensors must be {self.n_motors} sensor indices < {self.n_obs}, got {motor_sensors}"
            )
        self.inputs = params.model_inputs
        self.n_in = self.n_motors + (self.n_obs if self.inputs == "action+obs" else 0)
        self.spec = network_spec(params, self.n_in, n_obs)
        self.linear = params.hidden == 0
        self.residual = bool(params.residual)
        learn = learn_params(params)
        self.groups: list[tuple[str, np.ndarray, Network, Learner]] = []  # (rule, replicas, net, learner)
        for rule in dict.fromkeys(self.rules):
            idx = np.flatnonzero(np.array(self.rules) == rule)
            net = initial_network(params, self.spec, [rngs[int(i)] for i in idx])
            self.groups.append((rule, idx, net, make_learner(rule, net, learn)))
        self._contiguous = [
            slice(int(idx[0]), int(idx[-1]) + 1)
            if np.array_equal(idx, np.arange(idx[0], idx[-1] + 1))
            else idx
            for _, idx, _, _ in self.groups
        ]

    def model_input(self, y: np.ndarray, x: np.ndarray) -> np.ndarray:
        """The model input u (R, n_in) of commands y (R, n_motors) and sensor values x (R, n_obs)."""
        if self.inputs == "action":
            return y
        return np.concatenate((y, x), axis=1)

    def predict(self, u: np.ndarray) -> np.ndarray:
        """x_hat = psi(u): u (R, n_in) -> (R, n_obs), or u (R, N, n_in) -> (R, N, n_obs) (N patterns per
        replica, e.g. a probe set)."""
        u = np.asarray(u, dtype=np.float64)
        if u.ndim == 2:
            return self.predict(u[:, None])[:, 0]
        R, N = u.shape[:2]
        out = np.empty((R, N, self.n_obs))
        for (_, _, net, _), sel in zip(self.groups, self._contiguous, strict=True):
            sub = u[sel]  # (R_g, N, n_in)
            for n in range(N):
                out[sel, n] = net.forward(np.ascontiguousarray(sub[:, n]))
        if self.residual:  # the skip path: x_hat = x_t + psi(u)
            out += u[:, :, self.n_motors : self.n_motors + self.n_obs]
        return out

    def learn(self, y: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """One online step on the pattern (input y_{t-1}, target x_t) for every replica.

        y: (R, n_in) the model input u_{t-1} (the command y_{t-1} for ``action`` inputs), x: (R, n_obs).
        Returns the shift ``v (R, n_in)`` found before learning and the error ``E (R,)``.
        """
        if self.residual:  # the net's target is the change x_t - x_{t-1}
            x = x - y[:, self.n_motors : self.n_motors + self.n_obs]
        if len(self.groups) == 1:
            info = self.groups[0][3].learn(y, x)
            return info.v, info.error
        v = np.empty((self.R, self.n_in))
        err = np.empty(self.R)
        for (_, _, _, learner), sel in zip(self.groups, self._contiguous, strict=True):
            info = learner.learn(y[sel], x[sel])
            v[sel] = info.v
            err[sel] = info.error
        return v, err

    def motor_jacobian(self, u: np.ndarray) -> np.ndarray:
        """(R, n_obs, n_motors) J = d x_hat / d y at the model inputs u (R, n_in) (W of eq. 6.3 for the
        linear model, whatever u)."""
        out = np.empty((self.R, self.n_obs, self.n_motors))
        n = self.n_motors
        for (_, _, net, _), sel in zip(self.groups, self._contiguous, strict=True):
            if self.linear:  # (R_g, n_in * n_out): block (n_in, n_out) row-major, J[o, i] = W[i * n_out + o]
                out[sel] = net.W.reshape(-1, self.n_in, self.n_obs)[:, :n, :].transpose(0, 2, 1)
            else:
                out[sel] = net.jacobian(np.ascontiguousarray(u[sel]))[:, :, :n]
        return out

    def det(self, y: np.ndarray) -> np.ndarray:
        """(R,) det of the motor Jacobian d x_hat / d y (module docstring, :func:`motor_det`): det W
        (linear model), or at the model input y (R, n_in) (MLP)."""
        return motor_det(self.motor_jacobian(y), self.motor_sensors)

    def weights(self) -> np.ndarray:
        """(R, P) flat weights of every replica (a copy)."""
        out = np.empty((self.R, self.spec.n_weights))
        for (_, _, net, _), sel in zip(self.groups, self._contiguous, strict=True):
            out[sel] = net.W
        return out

    def matrix(self) -> np.ndarray:
        """(R, n_obs, n_motors) the matrix W of eq. 6.3 (x = W y) of the linear model."""
        if not self.linear or self.inputs != "action":
            raise ValueError("matrix() is defined for the linear model of y only (hidden = 0, action inputs)")
        return self.weights().reshape(self.R, self.n_motors, self.n_obs).transpose(0, 2, 1)

    def finite(self) -> np.ndarray:
        """(R,) whether all weights of each replica are finite."""
        return np.isfinite(self.weights()).all(axis=1)

    def state_dict(self) -> dict[str, dict[str, object]]:
        """Every group's learner state under ``g<k>`` (numpy arrays and scalars; no pickle)."""
        return {f"g{k}": dict(learner.state_dict()) for k, (_, _, _, learner) in enumerate(self.groups)}

    def load_state_dict(self, state: dict[str, dict[str, object]]) -> None:
        for k, (rule, _, _, learner) in enumerate(self.groups):
            if f"g{k}" not in state:
                raise ValueError(f"model state lacks group {k} ({rule})")
            learner.load_state_dict(state[f"g{k}"])
