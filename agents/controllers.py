"""Controllers K of the sensorimotor loop (thesis §6.2, Fig. 6.2): y_K = K(t, x).

The thesis's restricted controllers are open-loop sines:

* Turni, "rotate in place with periodic turning speed": ``y1 = -y2 = sin(omega t)`` (§6.2);
* Straight, "going straight all the time": ``y1 = y2 = sin(omega t)`` (before eq. 6.14);
* the sine family they belong to: ``y_i = a_i sin(2 pi t / T_i + phi_i)`` per motor (amplitude a_i,
  period T_i in control steps, phase phi_i), for any number n of motors;

On a body with n motors (agents.world), Turni alternates the signs, ``y_i = (-1)^i sin(omega t)``
(i = 0 .. n-1; two motors: the thesis's ``y1 = -y2``), Straight drives every motor with the same sine,
and the sine family takes one value per motor (a list whose values are all equal, like the default
"1,1", applies to every motor).

a closed-loop controller for TurniIR-v0 (Fig. 6.1's robot):

* Braitenberg, an obstacle-avoiding wanderer on the eight IR values (:class:`BraitenbergController`);

and any callable or policy object (``obs -> action``; a stable-baselines3 policy's ``predict``) plugs in
through :func:`make_controller` as the restricted controller (:class:`PolicyController`).

Default omega (docs/interpretation/loop.md, "Controller frequency"): the thesis gives none. We use
``omega = 0.1`` rad per control step (period ~63 steps, about 6 s at the Khepera-like 0.1 s control
step): slow compared with the model's learning time scale (1/eta = 10 steps) so the model sees each
phase of the rotation, fast compared with the damping time scale (1/0.001 = 1000 steps) so the
degeneration of §6.2 happens many rotations into a run.

A controller is called as ``controller(t, obs)`` with the step index ``t`` (int) and the latest
observations ``obs: (R, n_obs)`` of R replicas and returns ``y_K: (R, n)`` in the loop's units [-1, 1]
(agents.world scales them onto the env's action bounds). Its only state is ``t``, which the loop owns
(the "controller phase" of a checkpoint).
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

CONTROLLERS: tuple[str, ...] = ("turni", "straight", "sine", "braitenberg")
DEFAULT_OMEGA = 0.1  # rad per control step; the thesis gives no value (see module docstring)


@dataclass(frozen=True)
class ControllerParams:
    """Parameters of the sine controllers; ``turni`` and ``straight`` use ``omega`` only."""

    omega: float = field(
        default=DEFAULT_OMEGA,
        metadata={
            "help": "angular frequency of the Turni/Straight controller, rad per control step.",
            "range": "(0, inf)",
        },
    )
    amplitude: str = field(
        default="1,1",
        metadata={
            "help": "sine controller: amplitudes a1,a2,... one per motor (all equal: every motor).",
            "range": "[-1, 1] each",
        },
    )
    period: str = field(
        default="62.83,62.83",
        metadata={
            "help": "sine controller: periods T1,T2,... in control steps, one per motor (all equal: "
            "every motor).",
            "range": "(0, inf) each",
        },
    )
    phase: str = field(
        default="0,0",
        metadata={"help": "sine controller: phases phi1,phi2,... in rad, one per motor.", "range": "finite"},
    )
    cruise: float = field(
        default=0.6,
        metadata={"help": "braitenberg: forward command with nothing in sight.", "range": "[0, 1]"},
    )
    avoid: float = field(
        default=1.5,
        metadata={"help": "braitenberg: gain of the IR readings on the commands.", "range": "[0, 10]"},
    )

    def __post_init__(self) -> None:
        if not isinstance(self.omega, (int, float)) or not math.isfinite(self.omega) or self.omega <= 0:
            raise ValueError(f"omega must be a finite number > 0, got {self.omega}")
        a, T, phi = (_values(n, getattr(self, n)) for n in ("amplitude", "period", "phase"))
        if not all(-1.0 <= v <= 1.0 for v in a):
            raise ValueError(f"amplitude must be values in [-1, 1], got {self.amplitude!r}")
        if not all(v > 0 for v in T):
            raise ValueError(f"period must be values > 0 (control steps), got {self.period!r}")
        del phi
        if not isinstance(self.cruise, (int, float)) or not 0.0 <= self.cruise <= 1.0:
            raise ValueError(f"cruise must be a number in [0, 1], got {self.cruise!r}")
        if not isinstance(self.avoid, (int, float)) or not 0.0 <= self.avoid <= 10.0:
            raise ValueError(f"avoid must be a number in [0, 10], got {self.avoid!r}")


def _values(name: str, value: Any) -> tuple[float, ...]:
    """Finite floats from "a,b,...", a number or a sequence."""
    raw = value
    parts: list[Any]  # strings, numbers or a sequence's items, all converted by float() below
    if isinstance(value, str):
        parts = [p for p in value.replace(";", ",").split(",") if p.strip()]
    elif isinstance(value, (int, float)):
        parts = [value]
    else:
        parts = list(value)
    try:
        out = tuple(float(p) for p in parts)
    except (TypeError, ValueError) as err:
        raise ValueError(f"{name} must be comma-separated numbers, got {raw!r}") from err
    if not out or not all(math.isfinite(v) for v in out):
        raise ValueError(f"{name} must be finite comma-separated numbers, got {raw!r}")
    return out


def per_motor(name: str, value: Any, n: int) -> np.ndarray:
    """(n,) one value per motor: n values, or values that are all equal (one value) for every motor."""
    vals = _values(name, value)
    if len(vals) == n:
        return np.array(vals)
    if len(set(vals)) == 1:
        return np.full(n, vals[0])
    raise ValueError(f"{name} must be {n} values (one per motor) or one value for all, got {value!r}")


def _pair(name: str, value: Any) -> tuple[float, float]:
    """Two values, one per wheel (the two-motor robots)."""
    a, b = per_motor(name, value, 2)
    return float(a), float(b)


class SineController:
    """``y_i(t) = a_i sin(omega_i t + phi_i)`` for each of n motors, the same for all R replicas.

    amplitude, omega, phase: (n,) per motor. ``__call__(t, obs) -> (R, n)`` with R = ``len(obs)``.
    recipe: ``n -> (amplitude, omega, phase)``, how :meth:`for_motors` builds it for another body (set
    for turni, straight and sines whose values apply to every motor).
    """

    def __init__(
        self,
        amplitude=(1.0, 1.0),
        omega=(DEFAULT_OMEGA, DEFAULT_OMEGA),
        phase=(0.0, 0.0),
        name: str = "sine",
        recipe: Callable[[int], tuple[Any, Any, Any]] | None = None,
    ) -> None:  # noqa: ANN001 (per-motor sequences)
        self.amplitude = np.atleast_1d(np.asarray(amplitude, dtype=np.float64)).ravel()
        n = self.amplitude.shape[0]
        self.omega = np.broadcast_to(np.asarray(omega, dtype=np.float64), (n,)).copy()
        self.phase = np.broadcast_to(np.asarray(phase, dtype=np.float64), (n,)).copy()
        self.name = name
        self.recipe = recipe

    @property
    def n_motors(self) -> int:
        return int(self.amplitude.shape[0])

    def for_motors(self, n: int) -> SineController:
        """This controller for a body with ``n`` motors; ValueError if its values are per motor."""
        if n == self.n_motors:
            return self
        if self.recipe is None:
            raise ValueError(
                f"controller {self.name} has {self.n_motors} per-motor values, the body has {n} motors"
            )
        a, w, p = self.recipe(n)
        return SineController(a, w, p, name=self.name, recipe=self.recipe)

    def __call__(self, t: int, obs: np.ndarray) -> np.ndarray:
        y = self.amplitude * np.sin(self.omega * t + self.phase)
        return np.broadcast_to(y, (len(obs), self.n_motors))

    def sequence(self, t0: int, steps: int) -> np.ndarray:
        """``(steps, n)`` the values at t0 .. t0 + steps - 1, equal to calling it step by step."""
        t = np.arange(t0, t0 + steps, dtype=np.float64)[:, None]
        return self.amplitude * np.sin(self.omega * t + self.phase)


def _turni_recipe(omega: float) -> Callable[[int], tuple[Any, Any, Any]]:
    return lambda n: ((-1.0) ** np.arange(n), np.full(n, omega), np.zeros(n))


def _straight_recipe(omega: float) -> Callable[[int], tuple[Any, Any, Any]]:
    return lambda n: (np.ones(n), np.full(n, omega), np.zeros(n))


def turni(omega: float = DEFAULT_OMEGA, n_motors: int = 2) -> SineController:
    """The thesis's Turni controller, ``y1 = -y2 = sin(omega t)``: rotate in place (§6.2); n motors:
    alternating signs."""
    return SineController(*_turni_recipe(omega)(n_motors), name="turni", recipe=_turni_recipe(omega))


def straight(omega: float = DEFAULT_OMEGA, n_motors: int = 2) -> SineController:
    """The Straight controller, ``y1 = y2 = sin(omega t)``: forward and backward (before eq. 6.14)."""
    return SineController(*_straight_recipe(omega)(n_motors), name="straight", recipe=_straight_recipe(omega))


# Braitenberg weights on the IR sensors 0..7 (left, front-left, front-l, front-r, front-right, right,
# rear-right, rear-left; turni_env.ir): the turning signal w (positive: turn right, away from the left)
# and the braking signal b (positive: slow down; rear sensors push forward).
BRAITENBERG_TURN = (0.5, 1.0, 1.0, -0.6, -1.0, -0.5, 0.0, 0.0)
BRAITENBERG_BRAKE = (0.0, 0.5, 1.0, 1.0, 0.5, 0.0, -0.5, -0.5)
BRAITENBERG_REVERSE = -0.5  # the braked forward command stops here, so the turn is not lost to saturation


def ir_readings(controller: str, obs: np.ndarray) -> np.ndarray:
    """The eight IR readings ``obs[:, 2:10]`` (R, 8) of TurniIR-v0's observations (2 wheels, 8 IR), or a
    ValueError naming ``controller`` for observations without them."""
    if obs.ndim != 2 or obs.shape[1] < 10:
        raise ValueError(
            f"the {controller} controller needs TurniIR-v0's 10 sensor values (2 wheels, 8 IR), "
            f"got observations of shape {obs.shape}"
        )
    return np.asarray(obs[:, 2:10], dtype=np.float64)


class BraitenbergController:
    """An obstacle-avoiding wanderer on TurniIR-v0's IR values (a Braitenberg vehicle, linear map):

    ``w = avoid * BRAITENBERG_TURN . s``, ``f = max(cruise - avoid * BRAITENBERG_BRAKE . s, -0.5)``,
    ``y_left = clip(f + w)``, ``y_right = clip(f - w)``, with ``s = obs[:, 2:10]`` the IR readings.

    Nothing in sight: straight ahead at ``cruise``. An obstacle on the left (sensors 0-2) speeds up the
    left wheel and slows the right one: it turns right, away; on the right, the mirror image. The front
    sensors brake (and, at high readings, back off at up to half speed, never so fast that both wheels
    saturate and the turn is lost); the turn weights of sensors 2 and 3 are unequal
    (1.0 vs -0.6) so a head-on obstacle, which reads alike on both, makes it turn right instead of
    stalling. Rear readings push forward.
    """

    name = "braitenberg"

    def __init__(self, cruise: float = 0.6, avoid: float = 1.5) -> None:
        self.cruise = float(cruise)
        self.avoid = float(avoid)
        self._turn = self.avoid * np.asarray(BRAITENBERG_TURN)
        self._brake = self.avoid * np.asarray(BRAITENBERG_BRAKE)

    def __call__(self, t: int, obs: np.ndarray) -> np.ndarray:
        s = ir_readings(self.name, obs)
        w = s @ self._turn
        f = np.maximum(self.cruise - s @ self._brake, BRAITENBERG_REVERSE)
        return np.clip(np.stack((f + w, f - w), axis=1), -1.0, 1.0)


class PolicyController:
    """Any ``obs -> action`` callable, or an object with ``predict(obs, deterministic=True)``
    (stable-baselines3 policies and models), as the restricted controller: ``y_K = policy(x_t)`` for R
    replicas, n motors.

    The policy sees the latest observation ``x_t`` ``(R, n_obs)`` and returns ``(R, n)`` (or ``(n,)``
    for R = 1); the time index is ignored. env_units: the policy answers in the env's action units (an
    SB3 policy trained on the env does), mapped back to the loop's [-1, 1] with the bounds the loop
    binds (:meth:`bind`); None: True for objects with ``predict``, False for plain callables.
    """

    def __init__(self, policy: Any, env_units: bool | None = None) -> None:
        if hasattr(policy, "predict"):
            self._fn: Callable[[np.ndarray], Any] = lambda obs: policy.predict(obs, deterministic=True)[0]
        elif callable(policy):
            self._fn = policy
        else:
            raise ValueError(f"policy must be callable or have predict(), got {type(policy).__name__}")
        self.name = getattr(policy, "__name__", type(policy).__name__)
        self.env_units = hasattr(policy, "predict") if env_units is None else bool(env_units)
        self.n_motors: int | None = None  # set by bind (the world's)
        self._low: np.ndarray | None = None
        self._high: np.ndarray | None = None

    def bind(self, world: Any) -> None:
        """Take the world's motor count and action bounds (where it declares them)."""
        self.n_motors = int(world.n_motors)
        low, high = getattr(world, "action_low", None), getattr(world, "action_high", None)
        if low is not None and high is not None:
            self._low, self._high = np.asarray(low, np.float64), np.asarray(high, np.float64)

    def __call__(self, t: int, obs: np.ndarray) -> np.ndarray:
        n = self.n_motors if self.n_motors is not None else 2
        y = np.asarray(self._fn(obs), dtype=np.float64)
        y = y.reshape(len(obs), n) if y.size == n * len(obs) else y
        if y.shape != (len(obs), n):
            raise ValueError(
                f"policy must return actions of shape ({len(obs)}, {n}), got {y.shape} ({self.name})"
            )
        if self.env_units and self._low is not None and self._high is not None:
            y = 2.0 * (y - self._low) / (self._high - self._low) - 1.0  # the inverse of GymWorld.to_action
        return y


def make_controller(name: Any, params: ControllerParams | None = None, n_motors: int = 2) -> Any:
    """A controller by name (``turni``, ``straight``, ``sine``, ``braitenberg``) for ``n_motors`` motors,
    or from a callable/policy object. A sine controller can be rebuilt for another body's motor count
    (:meth:`SineController.for_motors`) unless its values are per motor."""
    params = ControllerParams() if params is None else params
    if not isinstance(name, str):
        return PolicyController(name)
    key = name.strip().lower()
    if key == "turni":
        return turni(params.omega, n_motors)
    if key == "straight":
        return straight(params.omega, n_motors)
    if key == "braitenberg":
        return BraitenbergController(params.cruise, params.avoid)
    if key == "sine":
        raw = {f: _values(f, getattr(params, f)) for f in ("amplitude", "period", "phase")}
        lens = {len(v) for v in raw.values() if len(set(v)) > 1}  # per-motor lists fix the motor count
        if len(lens) > 1:
            raise ValueError(
                f"amplitude, period and phase must have the same number of motors, got "
                f"{params.amplitude!r}, {params.period!r}, {params.phase!r}"
            )

        def recipe(n: int) -> tuple[Any, Any, Any]:
            a, T, phi = (per_motor(f, getattr(params, f), n) for f in ("amplitude", "period", "phase"))
            return a, 2 * math.pi / T, phi

        if lens:  # per-motor values: this many motors, no other
            return SineController(*recipe(lens.pop()), name="sine")
        return SineController(*recipe(n_motors), name="sine", recipe=recipe)
    close = difflib.get_close_matches(key, CONTROLLERS, n=1)
    hint = f"; did you mean {close[0]!r}?" if close else ""
    raise ValueError(f"unknown controller {name!r}, expected one of {', '.join(CONTROLLERS)}{hint}")


class TurniAvoidController:
    """Turni on TurniIR-v0, with obstacle avoidance (issue 19): rotate in place with periodic turning
    speed, ``y = amplitude * sin(omega t) * (1, -1)``, plus a forward term that backs away from what the
    IR sensors see, ``f = -avoid * BRAITENBERG_BRAKE . s`` (front readings back off, rear ones push
    forward), ``y = clip(y + f (1, 1))``.

    In the open (nothing in sight) its commands are turning-only: the forward direction y1 = y2 is never
    excited, the situation of §6.2 that the thesis's strategies were made for; the avoidance term only
    acts when a strategy has driven the robot towards something.
    """

    name = "turni-avoid"

    def __init__(self, omega: float = DEFAULT_OMEGA, amplitude: float = 1.0, avoid: float = 1.5) -> None:
        if not (math.isfinite(omega) and omega > 0):
            raise ValueError(f"omega must be a finite number > 0, got {omega}")
        self.omega, self.amplitude, self.avoid = float(omega), float(amplitude), float(avoid)
        self._brake = self.avoid * np.asarray(BRAITENBERG_BRAKE)

    def __call__(self, t: int, obs: np.ndarray) -> np.ndarray:
        s = ir_readings(self.name, obs)
        turn = self.amplitude * math.sin(self.omega * t)
        f = -(s @ self._brake)
        return np.clip(np.stack((f + turn, f - turn), axis=1), -1.0, 1.0)
