"""The online world model the RL wrappers keep: one ``worldmodels`` learner, R = 1, one transition a step.

Thesis §6.1: "The inputs for the world model are the controller and sensor values. The world model is
learnt with supervised learning to predict the sensor values for the next time step." §6.2 (eq. 6.3)
uses the controller values alone, ``x_{t+1} = W y_t``. Both are offered (``inputs``):

* ``"action"``      — model input ``y_t`` (the action actually sent, after clipping), eq. 6.3;
* ``"action+obs"``  — model input ``(y_t, x_t)``, §6.1.

The target is the next observation ``x_{t+1}`` (optionally only the components ``target_index``).
Each :meth:`OnlineWorldModel.learn` call is one online learning step of the learner; the backward-modelling
shift ``v`` found before learning (worldmodels' ``LearnInfo.v``) gives the *virtual controller value*
``y_hat = y_t + v[:n_action]`` (§6.1, Fig. 6.2) and the information-gain measure ``||v||`` (§5.1).
"""

from __future__ import annotations

import difflib
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np

from agents.model import initial_network, learn_params, network_spec
from agents.params import ModelParams, init_scale

INPUTS = ("action", "action+obs")


@dataclass(frozen=True)
class WorldModelParams(ModelParams):
    """The world model of the RL wrappers: the loop's model parameters (agents.params.ModelParams:
    init, hidden, eta, gamma, damping, max_iter, with the loop's defaults) plus the rule and the inputs."""

    rule: str = field(
        default="backmodel",
        metadata={"help": "learning rule of the world model (worldmodels.RULES), e.g. backmodel, backprop."},
    )
    inputs: str = field(
        default="action",
        metadata={"help": "model inputs: 'action' (eq. 6.3, y_t) or 'action+obs' (§6.1, y_t and x_t)."},
    )

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.inputs not in INPUTS:
            close = difflib.get_close_matches(str(self.inputs), INPUTS, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise ValueError(f"inputs must be one of {INPUTS}, got {self.inputs!r}{hint}")
        if init_scale(self.init) is None and (self.hidden != 0 or self.inputs != "action"):
            raise ValueError(
                "init 'identity' (W = I) needs the linear model of the action, hidden = 0 and inputs = "
                f"'action', got hidden = {self.hidden}, inputs = {self.inputs!r}"
            )


class Transition(NamedTuple):
    """What one learning step of the world model reports (all before the weights change).

    shift: (n_in,) backward-modelling shift v of the model input; zeros for plain backprop.
    shift_norm: ||v||, the information-gain measure of §5.1.
    error: squared prediction error E at the real input.
    virtual_action: (n_action,) the virtual controller value y + v[:n_action] (§6.1).
    det: det of the action block of the model's Jacobian d x_{t+1} / d y_t after learning (det(W) for
        the linear model of eq. 6.3); NaN unless the target has as many components as the action.
    """

    shift: np.ndarray
    shift_norm: float
    error: float
    virtual_action: np.ndarray
    det: float


class OnlineWorldModel:
    """``x_{t+1} ~ M(y_t [, x_t])`` learnt online, one transition per :meth:`learn` (R = 1 replica).

    n_action: size of the action y; n_obs: size of the observation x; target_index: the observation
    components the model predicts (default all); rng: the Generator of the initial weights.
    """

    def __init__(
        self,
        params: WorldModelParams,
        n_action: int,
        n_obs: int,
        rng: np.random.Generator,
        target_index: tuple[int, ...] | None = None,
    ) -> None:
        from worldmodels import RULES, make_learner

        if params.rule not in RULES:
            close = difflib.get_close_matches(params.rule, list(RULES), n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise ValueError(f"rule must be one of {tuple(RULES)}, got {params.rule!r}{hint}")
        self.params = params
        self.n_action = int(n_action)
        self.n_obs = int(n_obs)
        self.target_index = np.arange(n_obs) if target_index is None else np.asarray(target_index, dtype=int)
        if self.target_index.size == 0 or self.target_index.min() < 0 or self.target_index.max() >= n_obs:
            raise ValueError(f"target_index must name components in [0, {n_obs}), got {target_index}")
        self.n_in = self.n_action + (self.n_obs if params.inputs == "action+obs" else 0)
        self.n_out = int(self.target_index.size)
        spec = network_spec(params, self.n_in, self.n_out)  # hidden 0: eq. 6.3, x = W y without bias
        self.net = initial_network(params, spec, [rng])
        self.learner = make_learner(params.rule, self.net, learn_params(params))
        self.last: Transition | None = None  # what the latest learn() reported

    # -- inputs and targets ------------------------------------------------------------------------
    def model_input(self, action: np.ndarray, obs: np.ndarray | None) -> np.ndarray:
        """(1, n_in) model input: the action (n_action,), then for 'action+obs' the observation (n_obs,)."""
        y = np.asarray(action, dtype=np.float64).reshape(-1)
        if self.params.inputs == "action":
            return y[None, :]
        x = np.asarray(obs, dtype=np.float64).reshape(-1)
        return np.concatenate([y, x])[None, :]

    def target(self, next_obs: np.ndarray) -> np.ndarray:
        """(1, n_out) learning target: the predicted components of the next observation."""
        return np.asarray(next_obs, dtype=np.float64).reshape(-1)[self.target_index][None, :]

    # -- the model ---------------------------------------------------------------------------------
    def predict(self, action: np.ndarray, obs: np.ndarray | None = None) -> np.ndarray:
        """(n_out,) predicted next observation components for one transition."""
        return self.net.forward(self.model_input(action, obs))[0]

    def predict_batch(self, actions: np.ndarray, obs: np.ndarray | None = None) -> np.ndarray:
        """(N, n_out) predictions for N transitions (actions (N, n_action), obs (N, n_obs))."""
        return np.stack([self.predict(a, None if obs is None else o) for a, o in _pairs(actions, obs)])

    def det(self, action: np.ndarray, obs: np.ndarray | None = None) -> float:
        """det of d x_{t+1} / d y_t at this input (det(W) for eq. 6.3); NaN if that block is not square."""
        if self.n_out != self.n_action:
            return float("nan")
        J = self.net.jacobian(self.model_input(action, obs))[0]  # (n_out, n_in)
        return float(np.linalg.det(J[:, : self.n_action]))

    def learn(self, action: np.ndarray, obs: np.ndarray | None, next_obs: np.ndarray) -> Transition:
        """One online learning step on the transition (y_t, x_t) -> x_{t+1}; what the step found."""
        x = self.model_input(action, obs)
        info = self.learner.learn(x, self.target(next_obs))
        v = np.asarray(info.v, dtype=np.float64)[0]
        y_virtual = x[0, : self.n_action] + v[: self.n_action]  # §6.1: virtual controller value
        self.last = Transition(
            shift=v,
            shift_norm=float(np.linalg.norm(v)),  # §5.1: the size of the shift
            error=float(np.asarray(info.error)[0]),
            virtual_action=y_virtual,
            det=self.det(action, obs),
        )
        return self.last

    def state_dict(self) -> dict[str, Any]:
        """The learner's state (numpy arrays and scalars), for copies and checkpoints."""
        return self.learner.state_dict()

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.learner.load_state_dict(state)


def _pairs(actions: np.ndarray, obs: np.ndarray | None) -> list[tuple[np.ndarray, np.ndarray | None]]:
    actions = np.asarray(actions)
    if obs is None:
        return [(a, None) for a in actions]
    return list(zip(actions, np.asarray(obs), strict=True))
