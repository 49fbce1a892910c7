"""The sensorimotor loop with a world model and backward modelling (thesis Fig. 6.2, §6.1-6.2).

R replicas (seeds x configurations) run in one batched loop over a vectorised world. Step t:

1. The world has answered the previous command y_{t-1} with the sensor values x_t.
2. The model learns online on the pattern (input y_{t-1}, target x_t); backward modelling gives the
   shift v_t of that input, found before the weights change, and the virtual controller value
   ``y_virtual = y_{t-1} + v_t`` (§4.2). "The controller lives in the past" (§6.1): the virtual value
   belongs to time t-1 and is mixed into the next command.
   A controller that learns (agents.learning) then takes its own step on (its last input, x_t),
   with the model after its step.
3. The controller gives y_K,t (sine controllers: a function of t; policies: of the latest x_t; the
   learnt controller: of x_{t-1}, "living in the past").
4. The strategy mixes: ``y_t, active_t = strategy.mix(y_K,t, y_virtual, |v_t|)`` (§5.2.2, §6.2.1).
5. The world steps with y_t and returns x_{t+1}.

With ``model_inputs = 'action+obs'`` (§6.1) the pattern is (input u_{t-1} = (y_{t-1}, x_{t-1}), target x_t),
the shift is ``v = (v_y, v_x)`` and the strategy sees the controller part: ``y_virtual = y_{t-1} + v_y``,
compared by its norm ``|v_y|`` (docs/interpretation/robot.md).

At t = 0 there is no previous pattern: nothing is learnt, the shift is 0 and ``y_0 = y_K,0``.
A replica depends only on its own seed, rule and parameters, so its trace equals the same seed run
alone (tests/agents/test_loop.py). Everything is preallocated; the per-step work is a fixed handful of
numpy calls plus one numba call per learning-rule group (agents/benchmark.py measures it); by default
steps 2-4 and det run compiled (:mod:`agents.fast`, the same bits), this file's numpy steps being
their specification.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import asdict
from typing import Any

import numpy as np

from agents.controllers import SineController
from agents.model import WorldModel
from agents.params import ModelParams, WorldParams
from agents.strategies import Strategy, StrategyParams, combine, make_strategy
from agents.types import Trace
from agents.world import check_world, make_world, world_name


def replica_rngs(seeds: Sequence[int]) -> list[np.random.Generator]:
    """The model-initialisation Generators: ``SeedSequence((seed, 1))`` per replica, independent of the
    env's noise stream, which is seeded with ``seed`` itself."""
    return [np.random.default_rng([int(s), 1]) for s in seeds]


class SensorimotorLoop:
    """R replicas of controller + world model + strategy in a batched world.

    world: a batched world (:mod:`agents.world`); controller: ``controller(t, obs (R, 2)) -> (R, 2)``;
    model: :class:`agents.model.WorldModel`; strategy: :class:`agents.strategies.Strategy`; seeds (R,).
    """

    def __init__(
        self,
        world: Any,
        controller: Callable[[int, np.ndarray], np.ndarray],
        model: WorldModel,
        strategy: Strategy,
        seeds: Sequence[int],
    ) -> None:
        check_world(world)
        R = model.R
        if strategy.replicas != R or world.R != R or len(seeds) != R:
            raise ValueError(
                f"world ({world.R}), model ({R}), strategy ({strategy.replicas}) and seeds "
                f"({len(seeds)}) must have the same number of replicas"
            )
        if (model.n_motors, model.n_obs) != (world.n_motors, world.n_obs):
            raise ValueError(
                f"the model has {model.n_motors} motors and {model.n_obs} sensors, the world "
                f"{world_name(world)} {world.n_motors} and {world.n_obs}"
            )
        self.world, self.controller, self.model, self.strategy = world, controller, model, strategy
        self.seeds = [int(s) for s in seeds]
        self.R = R
        self.n_motors = int(world.n_motors)
        self.config: dict[str, Any] = {}  # set by build_loop (agents.checkpoint rebuilds from it)
        self.record_sensors = False  # also trace x_{t+1} and the model's prediction of it (Rerun)
        self.t = 0
        self.obs = np.asarray(world.reset(self.seeds), dtype=np.float64)  # x_t
        if self.obs.shape != (R, world.n_obs):
            raise ValueError(
                f"world {world_name(world)}: reset returned observations of shape {self.obs.shape}, "
                f"expected ({R}, {world.n_obs})"
            )
        # the model's next target x_t: the observation, but an ended episode's last one where x_t is the
        # next episode's start (worlds with ``done``)
        self.x_target = self.obs
        self.diverged: np.ndarray = ~np.asarray(np.isfinite(self.obs).all(axis=1))  # (R,) non-finite x came
        self.y_prev = np.zeros((R, self.n_motors))  # y_{t-1}
        self.x_prev = np.zeros_like(self.obs)  # x_{t-1} (the model's input for 'action+obs')
        reset = getattr(controller, "reset", None)
        if callable(reset):  # a learning controller: tabula rasa per replica
            reset(self.seeds, self.obs, model)

    def det(self) -> np.ndarray:
        """(R,) det of each replica's model at its current input (u_{t-1}: y_{t-1}, and x_{t-1} for
        'action+obs' models), as the trace's ``det`` is taken; before the first step, the initial model's."""
        return self.model.det(self.model.model_input(self.y_prev, self.x_prev))

    def empty_trace(self, steps: int) -> Trace:
        """A Trace of ``steps`` rows with every field this loop records (pose and contacts on the physics
        robots, wheel speeds on the wheeled ones, episode ends where the world has episodes, sensors
        and predictions when ``record_sensors``)."""
        world = self.world
        n_rec = world.n_obs if self.record_sensors else 0
        return Trace.empty(
            steps, self.R, pose=bool(world.has_pose), contact=hasattr(world, "contact"), sensors=n_rec,
            motors=self.n_motors, wheels=bool(getattr(world, "wheels", False)), done=hasattr(world, "done"),
        )  # fmt: skip

    def run(
        self,
        steps: int,
        trace: Trace | None = None,
        offset: int = 0,
        progress: Callable[[int], None] | None = None,
        fast: bool | None = None,
        threads: int = 1,
    ) -> Trace:
        """Run ``steps`` steps; write them into ``trace`` rows ``offset..`` (a new Trace if None).

        progress: called with the number of steps done (every 1000 steps, or per chunk).
        fast: use the compiled path of :mod:`agents.fast` (None: wherever it applies: TurniLinear-v0's
        chunk kernel, else the per-step kernel on any body, with any model, for every controller but the
        learnt one); both paths give bit-identical traces.
        threads: the chunk kernel runs parts of the batch's replicas in this many threads (same trace
        bit for bit; 1 inside a process pool's workers, which already use the cores); the per-step
        kernel runs in the calling thread.
        """
        if isinstance(threads, bool) or not isinstance(threads, (int, np.integer)) or threads < 1:
            raise ValueError(f"threads must be an integer >= 1, got {threads!r}")
        from agents.fast import compile_notice

        with compile_notice():  # "compiling (once) ..." when a kernel compiles in this process
            return self._run(steps, trace, offset, progress, fast, int(threads))

    # a diverging model's det and error overflow float32 in the trace's stores: they are kept as inf (the
    # replica's values say it), without a RuntimeWarning per step and replica (the compiled paths are silent)
    @np.errstate(over="ignore")
    def _run(
        self,
        steps: int,
        trace: Trace | None,
        offset: int,
        progress: Callable[[int], None] | None,
        fast: bool | None,
        threads: int,
    ) -> Trace:
        if trace is None:
            trace = self.empty_trace(steps)
            offset = 0
        from agents import fast as fast_path
        from agents import fast_step

        chunk = fast_path.eligible(self)  # TurniLinear-v0: whole chunks compiled, the world too
        stepwise = not chunk and fast_step.step_eligible(self)  # any other world: per step, compiled
        if fast is None:
            fast = (chunk or stepwise) and fast_path.usable("chunk" if chunk else "step")
        elif fast and not (chunk or stepwise):
            raise ValueError(
                "the fast path needs a controller that does not learn inside the step (not "
                f"agents.learning's) and at most {fast_step.MAX_MOTORS} motors"
            )
        elif fast and not fast_path.usable("chunk" if chunk else "step"):
            raise RuntimeError("the fast path is disabled in this process (see the warning); use fast=False")
        if fast and chunk:
            fast_path.run_fast(self, steps, trace, offset, progress, int(threads))
            return trace
        return self._steps(steps, trace, offset, progress, fast_step.StepAgent(self) if fast else None)

    def _steps(
        self,
        steps: int,
        trace: Trace,
        offset: int,
        progress: Callable[[int], None] | None,
        agent: Callable[..., np.ndarray] | None = None,
    ) -> Trace:
        """The reference loop, one batched numpy step per time step; with ``agent``
        (:class:`agents.fast_step.StepAgent`) steps 2-4 and det of every step t > 0 are its compiled ones."""
        R, n = self.R, self.n_motors
        model, strategy, world = self.model, self.strategy, self.world
        sine = self.controller if isinstance(self.controller, SineController) else None
        yk_seq = sine.sequence(self.t, steps) if sine is not None else None
        learn = getattr(self.controller, "learn", None)
        controller_learn = learn if callable(learn) else None
        det, shift, act, thr, err = trace.det, trace.shift_norm, trace.active, trace.threshold, trace.error
        ys, pose_tr = trace.y, trace.pose
        contact_tr, sensors_tr, predicted_tr, done_tr = (
            trace.contact,
            trace.sensors,
            trace.predicted,
            trace.done,
        )
        wheels = trace.forward is not None and trace.turn is not None
        obs_tr = np.empty((steps, R, 2), np.float32) if wheels else None  # wheels of x_{t+1}
        x, y_prev, x_prev, x_target = self.obs, self.y_prev, self.x_prev, self.x_target
        diverged = self.diverged
        model_input = model.model_input
        for k in range(steps):
            t = self.t
            i = offset + k
            if agent is not None and t > 0:  # steps 2-4 and det compiled (agents.fast), the same bits
                y_K = yk_seq[k : k + 1] if yk_seq is not None else self._command(k, t, x, None)
                y = agent(i, y_K, y_prev, x_prev, x_target, x, diverged, trace)
            else:
                thr[i] = strategy.threshold
                if t == 0:
                    y_K = self._command(k, t, x, yk_seq)
                    y = np.clip(y_K, -1.0, 1.0)
                    shift[i] = 0.0
                    act[i] = False
                    err[i] = np.nan
                else:
                    v, e = model.learn(
                        model_input(y_prev, x_prev), x_target
                    )  # the pattern (u_{t-1}, x_t), step 2
                    if controller_learn is not None:
                        controller_learn(model, x, y_prev)  # its step on its last command (y_prev: sent)
                    y_K = self._command(k, t, x, yk_seq)  # step 3
                    vy = v[:, :n]  # the controller part
                    norm = (
                        np.sqrt(vy[:, 0] * vy[:, 0] + vy[:, 1] * vy[:, 1])
                        if n == 2
                        else np.sqrt((vy * vy).sum(1))
                    )
                    y, active = strategy.mix(y_K, y_prev + vy, norm)  # step 4
                    shift[i] = norm
                    act[i] = active
                    err[i] = e
                if diverged.any():  # a replica whose world gave a non-finite value: finite commands go on
                    y = np.where(diverged[:, None], 0.0, y)
                det[i] = model.det(model_input(y, x))
                ys[i] = y
            if predicted_tr is not None:
                predicted_tr[i] = model.predict(model_input(y, x))
            answer = world.step(y)
            if k == 0:  # a user's world: its answer checked once per run
                check_step_answer(world, answer, R)
            obs, pose = answer
            if sensors_tr is not None:
                sensors_tr[i] = obs
            if obs_tr is not None:
                obs_tr[k] = obs[:, :2]
            if pose_tr is not None:
                pose_tr[i] = pose
            if contact_tr is not None:
                contact_tr[i] = world.contact
            x_prev = x
            x_target = np.asarray(obs, dtype=np.float64)  # x_{t+1}: the consequence of y_t
            x = x_target
            if done_tr is not None:
                ended = np.asarray(world.done, dtype=bool)
                done_tr[i] = ended
                if ended.any():  # the controller and the model's input see the next episode's start
                    x = np.where(ended[:, None], np.asarray(world.reset_obs, dtype=np.float64), x_target)
            bad = ~np.isfinite(x).all(axis=1)
            if bad.any():
                diverged |= bad
            y_prev = y
            self.t = t + 1
            if progress is not None and (k + 1) % 1000 == 0:
                progress(1000)
        if progress is not None and steps % 1000:
            progress(steps % 1000)
        self.obs, self.y_prev, self.x_prev = x, np.array(y_prev, dtype=np.float64), x_prev
        self.x_target = x_target
        if obs_tr is not None:
            assert trace.forward is not None and trace.turn is not None, "wheels: both speeds are traced"
            rows = slice(offset, offset + steps)
            trace.forward[rows] = 0.5 * (obs_tr[:, :, 0] + obs_tr[:, :, 1])
            trace.turn[rows] = 0.5 * (
                obs_tr[:, :, 1] - obs_tr[:, :, 0]
            )  # (x2 - x1) / 2: + = left, as the env
        return trace

    def _command(self, k: int, t: int, x: np.ndarray, yk_seq: np.ndarray | None) -> np.ndarray:
        """y_K,t: row k of a sine controller's sequence, else ``controller(t, x_t)``; its shape is checked
        at a run's first step."""
        if yk_seq is not None:
            return np.broadcast_to(yk_seq[k], (self.R, self.n_motors))
        if callable(getattr(self.controller, "learn", None)):
            y = self.controller(t, x)  # float64: the learnt controller's gradients need no rounding
        else:
            y = self.controller(t, x.astype(np.float32))
        if k == 0:
            shape = np.shape(y)
            if shape != (self.R, self.n_motors):
                raise ValueError(
                    f"controller {getattr(self.controller, 'name', type(self.controller).__name__)} returned "
                    f"commands of shape {shape}, the world {world_name(self.world)} needs "
                    f"({self.R}, {self.n_motors}) ({self.n_motors} motors)"
                )
        return y

    # -- checkpoint -------------------------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        """Everything needed to continue identically: step t (the controller's phase), the last command
        and observation, model weights and learner state, strategy state, the world's RNG states."""
        return {
            "t": self.t, "seeds": list(self.seeds), "obs": self.obs.copy(), "y_prev": self.y_prev.copy(),
            "x_prev": self.x_prev.copy(),
            "model": self.model.state_dict(), "strategy": self.strategy.state_dict(),
            "world": self.world.state_dict(),
            **({"controller": self.controller.state_dict()} if hasattr(self.controller, "state_dict")
               else {}),  # a learning controller's C, h and delayed input
        }  # fmt: skip

    def load_state_dict(self, state: dict[str, Any]) -> None:
        if list(state["seeds"]) != self.seeds:
            raise ValueError(f"checkpoint is of seeds {list(state['seeds'])}, this loop has {self.seeds}")
        self.t = int(state["t"])
        self.obs = np.asarray(state["obs"], dtype=np.float64).copy()
        self.x_target = self.obs  # worlds with episodes have no checkpoints
        self.y_prev = np.asarray(state["y_prev"], dtype=np.float64).copy()
        if "x_prev" in state:  # checkpoints before model_inputs had none (their models used y only)
            self.x_prev = np.asarray(state["x_prev"], dtype=np.float64).copy()
        self.model.load_state_dict(state["model"])
        self.strategy.load_state_dict(state["strategy"])
        self.world.load_state_dict(state["world"])
        if hasattr(self.controller, "load_state_dict"):
            if "controller" not in state:
                raise ValueError("checkpoint holds no controller state, but this loop's controller learns")
            self.controller.load_state_dict(state["controller"])


def build_loop(
    env: Any,
    controller: Any,
    strategies: str | Sequence[str],
    learners: str | Sequence[str],
    seeds: Sequence[int],
    strategy_params: StrategyParams | Sequence[StrategyParams] | None = None,
    model_params: ModelParams | None = None,
    world_params: WorldParams | None = None,
    **env_kwargs: Any,
) -> SensorimotorLoop:
    """A loop of R = len(seeds) replicas; replica r runs ``strategies[r]`` with the rule ``learners[r]``.

    env: one of our robots' ids, any registered Gymnasium id (Box actions and observations), an env
    factory, a ``gymnasium.vector.VectorEnv`` of R sub-envs, or an object following
    :class:`agents.world.World` (:func:`agents.world.make_world`).
    controller: a controller object (``controller(t, x (R, m)) -> (R, n)``), a controller name of
    :func:`agents.controllers.make_controller` (built for the world's n motors), or a policy (an object
    with ``predict(obs)``, an SB3 model: :class:`agents.controllers.PolicyController`, in env units).
    strategies, learners: one name per seed, or one name for all.
    strategy_params: one StrategyParams for all replicas or one per replica.
    """
    R = len(seeds)
    if R == 0:
        raise ValueError("seeds: expected at least one seed (one replica per seed), got none")
    strategies = [strategies] * R if isinstance(strategies, str) else list(strategies)
    learners = [learners] * R if isinstance(learners, str) else list(learners)
    if len(strategies) != R or len(learners) != R:
        raise ValueError(
            f"need one strategy and one learner per seed ({R}), got {len(strategies)} and {len(learners)}"
        )
    sp = strategy_params if isinstance(strategy_params, Sequence) else [strategy_params] * R
    if len(sp) != R:
        raise ValueError(f"need one StrategyParams per replica ({R}), got {len(sp)}")
    strategy = combine([make_strategy(name, p, 1) for name, p in zip(strategies, sp, strict=True)])
    world = make_world(env, R, world_params, **env_kwargs)
    controller = bind_controller(controller, world)
    model = WorldModel(
        learners, model_params or ModelParams(), replica_rngs(seeds), n_obs=world.n_obs,
        n_motors=world.n_motors, motor_sensors=getattr(world, "motor_sensors", None),
    )  # fmt: skip
    loop = SensorimotorLoop(world, controller, model, strategy, seeds)
    sine = controller if isinstance(controller, SineController) else None
    config = getattr(controller, "config", None)
    loop.config = {  # what agents.checkpoint needs to rebuild this loop (JSON-able)
        "env_id": env if isinstance(env, str) else None, "env_name": world_name(world),
        "strategies": list(strategies), "learners": list(learners),
        "seeds": [int(s) for s in seeds], "strategy_params": [asdict(p or StrategyParams()) for p in sp],
        "model_params": asdict(model.params), "world_params": asdict(world_params or WorldParams()),
        "env_kwargs": dict(env_kwargs),
        "controller": config() if callable(config) else None
        if sine is None else {
            "name": sine.name, "amplitude": sine.amplitude.tolist(), "omega": sine.omega.tolist(),
            "phase": sine.phase.tolist(),
        },
    }  # fmt: skip
    return loop


def check_step_answer(world: Any, answer: Any, R: int) -> None:
    """ValueError unless ``world.step`` answered ``(x (R, n_obs), pose (R, 3) or None)``."""
    name = world_name(world)
    if not (isinstance(answer, tuple) and len(answer) == 2):
        raise ValueError(
            f"world {name}: step must return (observations (R, n_obs), poses (R, 3) or None), got "
            f"{type(answer).__name__}{f' of length {len(answer)}' if isinstance(answer, tuple) else ''}"
        )
    if np.shape(answer[0]) != (R, world.n_obs):
        raise ValueError(
            f"world {name}: step returned observations of shape {np.shape(answer[0])}, "
            f"expected ({R}, {world.n_obs}) (R replicas, n_obs sensors)"
        )


def bind_controller(controller: Any, world: Any) -> Any:
    """The controller for ``world``: a name is built for its n motors, an object with ``bind(world)``
    (a policy: the action bounds it answers in) is bound; a sine controller's motor count is checked."""
    from agents.controllers import make_controller

    if isinstance(controller, str):
        controller = make_controller(controller, n_motors=int(world.n_motors))
    elif not callable(controller) and hasattr(controller, "predict"):  # an SB3 model or policy
        controller = make_controller(controller)
    elif not callable(controller):
        raise ValueError(
            f"controller must be a name, a callable controller(t, x) -> (R, n) or an object with "
            f"predict(obs) (an SB3 policy), got {type(controller).__name__}"
        )
    bind = getattr(controller, "bind", None)
    if callable(bind):
        bind(world)
    if isinstance(controller, SineController) and controller.n_motors != world.n_motors:
        try:
            controller = controller.for_motors(int(world.n_motors))
        except ValueError:
            raise ValueError(
                f"controller {controller.name} drives {controller.n_motors} motors, the world "
                f"{world_name(world)} has {world.n_motors} (give {world.n_motors} amplitudes/periods/phases)"
            ) from None
    return controller
