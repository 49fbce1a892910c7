"""Records that cross the boundaries of the loop: a run's per-step trace and its per-replica summary.

Shapes: S steps, R replicas. Traces are float32 (the figures and summaries need no more, and a
125-replica, 20,000-step batch stays at ~80 MB); the summary statistics are computed in float64.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any, NamedTuple

import numpy as np

TRACE_FIELDS: tuple[str, ...] = ("det", "forward", "turn", "shift_norm", "active", "threshold", "error")


@dataclass
class Trace:
    """Per-step values of a run, each ``(S, R)``; step t is the step that sent command ``y[t]``.

    det        det W of the model after learning at step t (linear model, eq. 6.3), or det of the
               model's motor Jacobian d x_hat / d y at the command y[t] (MLP); for a body whose sensors
               and motors do not pair up, the product of its singular values (agents.model.motor_det).
    forward    forward speed ``(x1 + x2) / 2`` of the observation x_{t+1} that y[t] produced (robots with
               wheels, ``World.wheels``; None otherwise).
    turn       turning speed ``(x2 - x1) / 2`` of x_{t+1} (positive: turning left, counter-clockwise,
               the sign of Turni-v0's ``info["turning_speed"]``); None without wheels.
    shift_norm |v_t|, the shift found for the pair (y[t-1], x_t) (0 at t = 0).
    active     whether the strategy used the virtual value at step t.
    threshold  the threshold |v_t| was compared with (NaN for passive and middle).
    error      prediction error E = |x_t - W y[t-1]|^2 before learning (NaN at t = 0).
    y          ``(S, R, n)`` the motor commands sent (n motors, in [-1, 1]).
    pose       ``(S, R, 3)`` robot pose (x, y, theta) after the step, for Turni-v0; None otherwise.
    contact    ``(S, R)`` whether the robot touched a wall or obstacle after the step (physical envs);
               None otherwise.
    sensors    ``(S, R, n_obs)`` the sensor values x_{t+1} that y[t] produced, if recorded (Rerun).
    predicted  ``(S, R, n_obs)`` the model's prediction of x_{t+1} made at step t, if recorded.
    done       ``(S, R)`` whether replica r's episode ended with step t (terminated or truncated; the
               world reset it and the model kept learning); None for worlds without episodes.
    """

    det: np.ndarray
    forward: np.ndarray | None
    turn: np.ndarray | None
    shift_norm: np.ndarray
    active: np.ndarray
    threshold: np.ndarray
    error: np.ndarray
    y: np.ndarray
    pose: np.ndarray | None = None
    contact: np.ndarray | None = None
    sensors: np.ndarray | None = None
    predicted: np.ndarray | None = None
    done: np.ndarray | None = None

    @classmethod
    def empty(
        cls,
        steps: int,
        replicas: int,
        pose: bool = False,
        contact: bool = False,
        sensors: int = 0,
        motors: int = 2,
        wheels: bool = True,
        done: bool = False,
    ) -> Trace:
        """Preallocated arrays for ``steps`` steps of ``replicas`` replicas of a body with ``motors``
        motors (``wheels``: forward and turning speed recorded; ``done``: episode ends recorded)."""
        f = np.float32
        S, R = steps, replicas
        return cls(
            det=np.empty((S, R), f), forward=np.empty((S, R), f) if wheels else None,
            turn=np.empty((S, R), f) if wheels else None,
            shift_norm=np.empty((S, R), f), active=np.empty((S, R), bool), threshold=np.empty((S, R), f),
            error=np.empty((S, R), f), y=np.empty((S, R, motors), f),
            pose=np.empty((S, R, 3), f) if pose else None,
            contact=np.empty((S, R), bool) if contact else None,
            sensors=np.empty((S, R, sensors), f) if sensors else None,
            predicted=np.empty((S, R, sensors), f) if sensors else None,
            done=np.zeros((S, R), bool) if done else None,
        )  # fmt: skip

    @property
    def steps(self) -> int:
        return int(self.det.shape[0])

    @property
    def replicas(self) -> int:
        return int(self.det.shape[1])

    @property
    def motors(self) -> int:
        return int(self.y.shape[2])

    def select(self, replicas: slice | np.ndarray | list[int]) -> Trace:
        """The trace of a subset of replicas (a view for a slice)."""
        parts: dict[str, Any] = {f.name: None if (a := getattr(self, f.name)) is None else a[:, replicas]
                                 for f in fields(self)}  # fmt: skip
        return Trace(**parts)

    def head(self, steps: int) -> Trace:
        """The first ``steps`` steps (a view)."""
        parts: dict[str, Any] = {f.name: None if (a := getattr(self, f.name)) is None else a[:steps]
                                 for f in fields(self)}  # fmt: skip
        return Trace(**parts)

    def arrays(self) -> dict[str, np.ndarray]:
        """The arrays by name (for ``np.savez``); a missing optional field is left out."""
        return {f.name: getattr(self, f.name) for f in fields(self) if getattr(self, f.name) is not None}

    @classmethod
    def concat(cls, parts: list[Trace]) -> Trace:
        """Traces of consecutive segments of the same replicas, joined along the step axis."""
        out: dict[str, Any] = {}  # field name -> array (None for a missing optional field)
        for f in fields(cls):
            vals = [getattr(p, f.name) for p in parts]
            out[f.name] = None if any(v is None for v in vals) else np.concatenate(vals, axis=0)
        return cls(**out)


class RunSummary(NamedTuple):
    """Per-replica statistics of a run, each ``(R,)``; time averages over the second half of the steps.

    A diverged replica (any non-finite weight, shift or trace value) is flagged in ``diverged``; its
    averages are NaN rather than dropped, and :func:`agents.summary.aggregate` counts it.
    """

    det_mean: np.ndarray
    abs_det_mean: np.ndarray
    abs_forward_mean: np.ndarray
    abs_turn_mean: np.ndarray
    shift_mean: np.ndarray
    error_mean: np.ndarray
    active_fraction: np.ndarray
    mean_active_run: np.ndarray
    diverged: np.ndarray
