"""Parameter dataclasses of the loop's world model and world (the CLI builds its flags from them).

Strategy parameters live in :mod:`agents.strategies` (``StrategyParams``), controller parameters in
:mod:`agents.controllers` (``ControllerParams``). Defaults and their reasons: docs/interpretation/loop.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

NOISE_COLOURS = ("white", "coloured")
MODEL_INPUTS = ("action", "action+obs")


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
            "help": "0: the linear 2x2 model without bias of eq. 6.3; n > 0: an MLP 2-n-2 "
            "(tanh hidden layer with bias, linear output) for the nonlinear Turni-v0.",
            "range": "[0, 1000]",
        },
    )
    eta: float = field(
        default=0.1, metadata={"help": "learning rate of the world model.", "range": "[0, inf)"}
    )
    gamma: float = field(
        default=0.5,
        metadata={"help": "partial shift ratio of the shift calculation (eq. 4.7).", "range": "(0, 1]"},
    )
    damping: float = field(
        default=0.001,
        metadata={
            "help": "weight damping per step, w *= 1 - damping (§6.2.1, Fig. 6.3: 0.001).",
            "range": "[0, 1)",
        },
    )
    max_iter: int = field(
        default=100, metadata={"help": "maximal shift iterations per step (Alg. 3).", "range": ">= 1"}
    )
    model_inputs: str = field(
        default="action",
        metadata={
            "help": "model inputs: 'action' (eq. 6.3, x_{t+1} = psi(y_t)) or 'action+obs' (§6.1, "
            "x_{t+1} = psi(y_t, x_t): 'the controller and sensor values').",
            "range": "action, action+obs",
        },
    )

    def __post_init__(self) -> None:
        init_scale(self.init)  # validates
        if self.model_inputs not in MODEL_INPUTS:
            import difflib

            close = difflib.get_close_matches(str(self.model_inputs), MODEL_INPUTS, n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise ValueError(
                f"model_inputs must be one of action, action+obs, got {self.model_inputs!r}{hint}"
            )
        if isinstance(self.hidden, bool) or not isinstance(self.hidden, int) or not 0 <= self.hidden <= 1000:
            raise ValueError(f"hidden must be an integer in [0, 1000], got {self.hidden}")
        if not _finite(self.eta) or self.eta < 0:
            raise ValueError(f"eta must be a finite number >= 0, got {self.eta}")
        if not _finite(self.gamma) or not 0 < self.gamma <= 1:
            raise ValueError(f"gamma must be in (0, 1], got {self.gamma}")
        if not _finite(self.damping) or not 0 <= self.damping < 1:
            raise ValueError(f"damping must be in [0, 1), got {self.damping}")
        if isinstance(self.max_iter, bool) or not isinstance(self.max_iter, int) or self.max_iter < 1:
            raise ValueError(f"max_iter must be an integer >= 1, got {self.max_iter}")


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


@dataclass(frozen=True)
class WorldParams:
    """The sensor noise xi of eq. 6.1 as the loop's CLI names it (mapped onto the env's parameters)."""

    noise: str = field(
        default="white",
        metadata={
            "help": "white noise, or coloured (first-order low-pass with time constant tau).",
            "range": "white, coloured",
        },
    )
    sigma: float = field(default=0.05, metadata={"help": "noise standard deviation.", "range": "[0, inf)"})
    tau: float = field(
        default=10.0,
        metadata={
            "help": "time constant of coloured noise in control steps (ignored for white).",
            "range": "(1, inf)",
        },
    )
    distribution: str = field(
        default="gaussian",
        metadata={"help": "noise innovations: gaussian or uniform.", "range": "gaussian, uniform"},
    )

    def __post_init__(self) -> None:
        if self.noise not in NOISE_COLOURS:
            import difflib

            close = difflib.get_close_matches(str(self.noise), NOISE_COLOURS, n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise ValueError(f"noise must be one of white, coloured, got {self.noise!r}{hint}")
        if not _finite(self.sigma) or self.sigma < 0:
            raise ValueError(f"sigma must be a finite number >= 0, got {self.sigma}")
        if not _finite(self.tau) or self.tau <= 1:
            raise ValueError(f"tau must be a finite number > 1, got {self.tau}")
        if self.distribution not in ("gaussian", "uniform"):
            raise ValueError(f"distribution must be gaussian or uniform, got {self.distribution!r}")

    def env_kwargs(self) -> dict[str, object]:
        """Keyword arguments of the Turni envs' noise (turni_env.NoiseParams: noise, sigma, tau)."""
        return {
            "noise": self.distribution,
            "sigma": float(self.sigma),
            "tau": 1.0 if self.noise == "white" else float(self.tau),
        }


def _finite(value: object) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
