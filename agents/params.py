"""Parameter dataclasses of the loop's world model and world (the CLI builds its flags from them).

Strategy parameters live in :mod:`agents.strategies` (``StrategyParams``), controller parameters in
:mod:`agents.controllers` (``ControllerParams``). Defaults and their reasons: docs/interpretation/loop.md.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

from turni_env.noise import NoiseParams
from worldmodels.params import LearnParams

MODEL_INPUTS = ("action", "action+obs")


def _learn_field(name: str, default: Any = None) -> Any:
    """The field ``name`` of :class:`worldmodels.LearnParams` (its help and range; the loop's default
    where given, else LearnParams')."""
    f = next(f for f in dataclasses.fields(LearnParams) if f.name == name)
    return field(default=f.default if default is None else default, metadata=dict(f.metadata))


@dataclass(frozen=True)
class ModelParams:
    """The online world model x_{t+1} = psi(y_t) (eq. 6.3) and its learning rule's parameters."""

    init: str = field(
        default="0.1",
        metadata={
            "help": "initial weights: a scale s (uniform in [-s, s], tabula rasa) or 'identity' "
            "(W = I, the correct model).",
            "range": "(0, 10] or identity",
        },
    )
    hidden: int = field(
        default=0,
        metadata={
            "help": "0: the linear model without bias of eq. 6.3 (the 2x2 W on our robots); k > 0: an "
            "MLP in-k-m (tanh hidden layer with bias, linear output), e.g. for the nonlinear Turni-v0. "
            "in: the n motors (n + m with action+obs), m: the sensors.",
            "range": "[0, 1000]",
        },
    )
    # the learning rule's parameters: declared (help, range, checks) once, in worldmodels.LearnParams
    eta: float = _learn_field("eta")
    gamma: float = _learn_field("gamma")
    damping: float = _learn_field("damping", default=0.001)  # §6.2.1, Fig. 6.3: 0.001
    max_iter: int = _learn_field("max_iter")
    model_inputs: str = field(
        default="action",
        metadata={
            "help": "model inputs: 'action' (eq. 6.3, x_{t+1} = psi(y_t)) or 'action+obs' (§6.1, "
            "x_{t+1} = psi(y_t, x_t): 'the controller and sensor values').",
            "range": "action, action+obs",
        },
    )

    residual: bool = field(
        default=False,
        metadata={
            "help": "action+obs only: predict the change, x_hat_{t+1} = x_t + psi(y_t, x_t), a linear "
            "(identity) skip path from the sensor inputs for sensors that persist (issue 19).",
            "range": "true or false",
        },
    )

    def __post_init__(self) -> None:
        init_scale(self.init)  # validates
        if not isinstance(self.residual, bool):
            raise ValueError(f"residual must be true or false, got {self.residual!r}")
        if self.residual and self.model_inputs != "action+obs":
            raise ValueError(f"residual needs model_inputs 'action+obs', got {self.model_inputs!r}")
        if self.model_inputs not in MODEL_INPUTS:
            import difflib

            close = difflib.get_close_matches(str(self.model_inputs), MODEL_INPUTS, n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise ValueError(
                f"model_inputs must be one of action, action+obs, got {self.model_inputs!r}{hint}"
            )
        if isinstance(self.hidden, bool) or not isinstance(self.hidden, int) or not 0 <= self.hidden <= 1000:
            raise ValueError(f"hidden must be an integer in [0, 1000], got {self.hidden}")
        for name in ("eta", "gamma", "damping"):
            if not _finite(getattr(self, name)):  # a scalar here; LearnParams also takes (R,) arrays
                raise ValueError(f"{name} must be a finite number, got {getattr(self, name)!r}")
        self.learn_params()  # validates eta, gamma, damping, max_iter with LearnParams' own messages

    def learn_params(self) -> LearnParams:
        """The learning rule's parameters (worldmodels.LearnParams) of these model parameters."""
        return LearnParams(eta=self.eta, gamma=self.gamma, damping=self.damping, max_iter=self.max_iter)


def init_scale(init: str | float) -> float | None:
    """The uniform init scale of ``init``, or None for 'identity'; ValueError otherwise."""
    if isinstance(init, str) and init.strip().lower() == "identity":
        return None
    try:
        scale = float(init)
    except (TypeError, ValueError) as err:
        raise ValueError(f"init must be a number in (0, 10] or 'identity', got {init!r}") from err
    if not (math.isfinite(scale) and 0 < scale <= 10):
        raise ValueError(f"init must be a number in (0, 10] or 'identity', got {init!r}")
    return scale


def _noise_field(name: str) -> Any:
    """The field ``name`` of :class:`turni_env.noise.NoiseParams`, default and help as declared there."""
    f = next(f for f in dataclasses.fields(NoiseParams) if f.name == name)
    return field(default=f.default, metadata=f.metadata)


@dataclass(frozen=True)
class WorldParams:
    """The sensor noise xi of eq. 6.1, in the envs' own vocabulary and defaults (declared once, in
    :class:`turni_env.noise.NoiseParams`): ``noise`` the distribution of the innovations (gaussian,
    uniform), ``sigma`` the standard deviation, ``tau`` the low-pass time constant (1 = white noise,
    > 1 coloured). The CLI's ``--noise --sigma --tau`` are these fields."""

    noise: str = _noise_field("noise")
    sigma: float = _noise_field("sigma")
    tau: float = _noise_field("tau")

    def __post_init__(self) -> None:
        NoiseParams(noise=self.noise, sigma=self.sigma, tau=self.tau)  # validates, messages name the field
        object.__setattr__(self, "sigma", float(self.sigma))
        object.__setattr__(self, "tau", float(self.tau))

    def env_kwargs(self) -> dict[str, object]:
        """Keyword arguments of the Turni envs' noise (turni_env.NoiseParams: noise, sigma, tau)."""
        return {"noise": self.noise, "sigma": self.sigma, "tau": self.tau}


def _finite(value: object) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
