"""The world-model benchmark (issue 19): which way of choosing commands buys the best world model for
the share of the controller's behaviour given up? One instrument for every env of the loop.

A *setting* is an env with its restricted controller and its world model (:data:`SETTINGS`). A *method*
chooses the commands: a presentation strategy of agents.strategies at one parameter value (``far@rho=0.2``;
``passive`` is the controller alone), ``eps_random@<eps>`` (the controller's command replaced by a
uniform one on an eps fraction of the steps, drawn per step), ``random`` (uniform commands on every
step) or ``ppo`` / ``ppo@error`` (SB3's PPO on a curiosity reward alone, :func:`ppo_run`). Each method
runs on the reporting seeds, its model learning online from its own data. Any body of the loop: n
motors and m sensors (Reacher-v5: 2 and 10, episodes of 50 steps); nothing assumes two motors.

Test sets (:func:`test_sets`), all from env seeds the runs did not use (``TEST_SEED + seed``), noise-free
(the true next sensor values), ``n`` transitions each:

* ``on_policy``: the restricted controller's own run (after ``WARMUP`` steps);
* ``off_policy``: states of a real run of the controller, from which every ``OFF_EVERY``-th step a
  uniform command is applied (the next steps are the controller's again, so each start state is one
  the controller reaches);
* ``jacobian``: where the truth is known, the relative error ``|J_hat - J|_F / |J|_F`` of the model's
  motor Jacobian ``d x_hat_wheels / d y`` at the off-policy inputs, against TurniLinear-v0's ``A`` or
  TurniIR-v0's wheel block ``diag(g) (1 - m) / (1 - d)`` (gains g, the motor lag's share m of the old
  speed in a step's mean, dead band d) on steps without contact and outside the dead band.

Predictors on every table, per seed: ``zero``, ``no_change`` (x_hat_{t+1} = x_t), the offline ridge
fit and the offline fit of the model's own architecture (:func:`offline_fit`, many full-batch epochs)
on *the run's own data* (the ceiling of what those data allow), beside the online learner; and a
diagnostic, ``ridge_history``: the ridge fit on (u_t, u_{t-1}), the ceiling of a model that also saw
the step before (the loop's model sees u_t only).
The thesis's det is the determinant of the motor Jacobian at the loop's own input: a functional of (c)
on the on-policy inputs.
"""

from __future__ import annotations

import functools
import math
from typing import Any, NamedTuple

import numpy as np

TEST_SETS = ("on_policy", "off_policy", "jacobian")
PREDICTORS = ("online", "ridge", "offline", "zero", "no_change")
TEST_SEED = 10_000  # env seeds of the test sets: TEST_SEED + seed (on-policy), 2 TEST_SEED + seed (off)
WARMUP = 50  # steps before the first test transition
OFF_EVERY = 5  # off-policy: a uniform command every OFF_EVERY-th step
RIDGE = 1e-6  # ridge penalty per pattern
OFFLINE_ITER = 300  # full-batch L-BFGS iterations (at most) of the offline fit
OFFLINE_INIT = 0.1  # uniform init scale, as the online model's (ModelParams.init)
FD_STEP = 1e-4  # central differences of the Jacobian


class Setting(NamedTuple):
    """An env, its restricted controller and its world model (hidden 0: the linear model of eq. 6.3);
    n_obs sensors, n_motors motors."""

    env: str
    controller: str
    hidden: int
    model_inputs: str
    n_obs: int
    n_motors: int = 2


SHORT_LIST = ("TurniIR-v0/turni-avoid", "Reacher-v5")  # settings with the short method list (time budget)
SETTINGS: dict[str, Setting] = {
    "TurniIR-v0": Setting("TurniIR-v0", "braitenberg", 8, "action+obs", 10),
    "TurniIR-v0/turni-avoid": Setting("TurniIR-v0", "turni-avoid", 8, "action+obs", 10),
    "TurniLinear-v0": Setting("TurniLinear-v0", "turni", 0, "action", 2),
    # a body beyond ours (issue 18's GymWorld; the mujoco extra): 2 motors, 10 sensors, each divided by
    # its std under random actions (issue 18's "scaled" sensors, calibration seed 1000), 50-step episodes
    # (the loop resets the replica and the model keeps learning); the truth is unknown
    "Reacher-v5": Setting("Reacher-v5", "turni", 10, "action+obs", 10),
}
SCALED = ("Reacher-v5",)  # envs whose sensors are scaled (turni_lab.experiments.bodies.sensor_scale)
MUJOCO = ("Reacher-v5",)  # settings that need the mujoco extra


def available(setting: str) -> bool:
    """Whether the setting's env can run here (the MuJoCo bodies need the mujoco extra)."""
    import importlib.util

    return SETTINGS[setting].env not in MUJOCO or importlib.util.find_spec("mujoco") is not None


@functools.lru_cache(maxsize=8)
def env_source(env: str) -> Any:
    """What the loop is built on: our ids as they are, a SCALED body as an env factory with its sensors
    divided by their std under random actions (issue 18's calibration, a seed no run uses)."""
    if env not in SCALED:
        return env
    from turni_lab.experiments import bodies

    return bodies.scaled_body(env, bodies.sensor_scale(env))


def make_controller(name: str, n_motors: int = 2) -> Any:
    from agents import controllers

    if name == "turni-avoid":
        return controllers.TurniAvoidController()
    return controllers.make_controller(name, n_motors=n_motors)


class EpsRandom:
    """The controller's command, replaced on an ``eps`` fraction of the steps (drawn per step and replica,
    Generator ``SeedSequence((seed, 4))``) by a uniform command in [-1, 1]^n (n = ``n_motors``).
    ``replaced`` (steps, R) records which steps were not the controller's."""

    def __init__(self, controller: Any, eps: float, seeds: list[int], steps: int, n_motors: int = 2) -> None:
        self.controller, self.eps, self.n_motors = controller, float(eps), int(n_motors)
        self.rngs = [np.random.default_rng([int(s), 4]) for s in seeds]
        self.replaced = np.zeros((steps, len(seeds)), bool)
        self.name = f"eps_random@{eps:g}"

    def __call__(self, t: int, obs: np.ndarray) -> np.ndarray:
        y = np.array(self.controller(t, obs), dtype=np.float64)
        for r, rng in enumerate(self.rngs):
            u, cmd = rng.random(), rng.uniform(-1.0, 1.0, self.n_motors)
            if u < self.eps:
                y[r] = cmd
                self.replaced[t, r] = True
        return y


# -- test sets --------------------------------------------------------------------------------------------
class TestSet(NamedTuple):
    """n noise-free transitions: commands y_t (n, n_motors), sensors x_t (n, n_obs), x_{t+1} (n, n_obs),
    and ``free`` (n,): no contact and every |y| outside the dead band (the Jacobian's truth holds);
    ``y_prev``, ``x_prev``: the step before (zeros and x_t at an episode's first step), for the history
    diagnostic (:func:`history_inputs`)."""

    y: np.ndarray
    x: np.ndarray
    x_next: np.ndarray
    free: np.ndarray
    y_prev: np.ndarray
    x_prev: np.ndarray

    def inputs(self, model_inputs: str) -> np.ndarray:
        return self.y if model_inputs == "action" else np.concatenate((self.y, self.x), axis=1)

    def history(self, model_inputs: str) -> np.ndarray:
        """(n, 2 n_in): the model's inputs u_t and the step before's u_{t-1}."""
        prev = self.y_prev if model_inputs == "action" else np.concatenate((self.y_prev, self.x_prev), axis=1)
        return np.concatenate((self.inputs(model_inputs), prev), axis=1)


def _world(env: str) -> Any:
    from agents.params import WorldParams
    from agents.world import make_world

    if env not in ("TurniIR-v0", "TurniLinear-v0"):  # a foreign body: its own (noise-free) observations
        return make_world(env_source(env), 1)
    extra = {"ir_sigma": 0.0} if env == "TurniIR-v0" else {}
    return make_world(env, 1, WorldParams(sigma=0.0), **extra)


@functools.lru_cache(maxsize=64)
def test_sets(setting: str, seed: int, n: int) -> dict[str, TestSet]:
    """The seed's ``on_policy`` and ``off_policy`` test sets of ``setting`` (module docstring). In a world
    with episodes a transition whose x_{t+1} ends one is kept (its last observation); the next x_t is the
    next episode's start."""
    s = SETTINGS[setting]
    out = {}
    for name, world_seed, every in (
        ("on_policy", TEST_SEED + seed, 0),
        ("off_policy", 2 * TEST_SEED + seed, OFF_EVERY),
    ):
        world, controller = _world(s.env), make_controller(s.controller, s.n_motors)
        rng = np.random.default_rng([int(seed), 5])
        dead = world.envs[0].params.dead_band if s.env == "TurniIR-v0" else 0.0
        x = world.reset([world_seed]).astype(np.float64)
        contact = bool(getattr(world, "contact", [False])[0])
        Y: list[np.ndarray] = []
        X: list[np.ndarray] = []
        XN: list[np.ndarray] = []
        F: list[bool] = []
        YP: list[np.ndarray] = []
        XP: list[np.ndarray] = []
        y_prev, x_prev = np.zeros((1, s.n_motors)), x
        t = 0
        while len(Y) < n:
            y = np.clip(np.asarray(controller(t, x.astype(np.float32)), np.float64), -1.0, 1.0)
            take = t >= WARMUP and (every == 0 or (t - WARMUP) % every == 0)
            if take and every:
                y = rng.uniform(-1.0, 1.0, (1, s.n_motors))
            obs, _ = world.step(y)
            x_next = np.asarray(obs, np.float64)
            after = bool(getattr(world, "contact", [False])[0])
            if take:
                Y.append(y[0])
                X.append(x[0])
                XN.append(x_next[0])
                F.append(not contact and not after and bool(np.all(np.abs(y[0]) > dead + 0.01)))
                YP.append(y_prev[0])
                XP.append(x_prev[0])
            y_prev, x_prev = y, x
            if bool(getattr(world, "done", [False])[0]):  # the next episode starts
                x_next = np.asarray(world.reset_obs, np.float64)
                y_prev, x_prev = np.zeros((1, s.n_motors)), x_next
            x, contact, t = x_next, after, t + 1
        out[name] = TestSet(*(np.array(v) for v in (Y, X, XN, F, YP, XP)))
    return out


def jacobian_known(setting: str) -> bool:
    """Whether :func:`true_jacobian` knows the setting's motor Jacobian."""
    return SETTINGS[setting].env in ("TurniIR-v0", "TurniLinear-v0")


def true_jacobian(setting: str) -> np.ndarray | None:
    """The true motor Jacobian d x_wheels,t+1 / d y_t (2, 2) where it is known (module docstring)."""
    s = SETTINGS[setting]
    if not jacobian_known(setting):
        return None  # a foreign body: its truth is not known here
    world = _world(s.env)
    if s.env == "TurniLinear-v0":
        return np.array(world.env.params.A, dtype=np.float64).reshape(2, 2)  # x = A y (eq. 6.1)
    p = world.envs[0].params
    m = p.motor_tau / p.dt * (1.0 - math.exp(-p.dt / p.motor_tau)) if p.motor_tau > 0 else 0.0
    return np.diag(np.asarray(p.wheel_gains, dtype=np.float64)) * (1.0 - m) / (1.0 - p.dead_band)


# -- predictors -------------------------------------------------------------------------------------------
def ridge_fit(U: np.ndarray, T: np.ndarray) -> Any:
    """Least squares with a bias and a small ridge penalty: U (N, n_in) -> T (N, n_out); returns f(U)."""
    A = np.concatenate((U, np.ones((len(U), 1))), axis=1)
    W = np.linalg.solve(A.T @ A + RIDGE * len(U) * np.eye(A.shape[1]), A.T @ T)
    return lambda V: np.concatenate((V, np.ones((len(V), 1))), axis=1) @ W


def offline_fit(
    U: np.ndarray,
    T: np.ndarray,
    hidden: int,
    residual: bool,
    seed: int,
    iters: int = OFFLINE_ITER,
    n_motors: int = 2,
) -> Any:
    """The online model's architecture fitted offline: a tanh MLP n_in-hidden-n_out with biases (or the
    linear model without bias for hidden 0), plus the identity skip path with ``residual`` (the sensor
    inputs, after the ``n_motors`` commands, straight to the outputs); full-batch
    L-BFGS (torch.optim.LBFGS, strong Wolfe line search) for at most ``iters`` iterations, on
    U (N, n_in) -> T (N, n_out). Returns f(U)."""
    try:
        import torch
    except ImportError as err:  # pragma: no cover - torch comes with make setup
        raise ImportError("the offline fit needs torch: pip install -e '.[rl]' torch==2.13.0") from err
    torch.set_num_threads(1)
    torch.manual_seed(int(seed))  # the fit's own seed; torch's generator is not numpy's (init only)
    n_in, n_out = U.shape[1], T.shape[1]
    net: Any = (
        torch.nn.Linear(n_in, n_out, bias=False)
        if hidden == 0
        else torch.nn.Sequential(
            torch.nn.Linear(n_in, hidden), torch.nn.Tanh(), torch.nn.Linear(hidden, n_out)
        )
    )
    net = net.double()
    with torch.no_grad():  # the online model's init (ModelParams.init 0.1): unexcited directions stay small
        for w in net.parameters():
            w.uniform_(-OFFLINE_INIT, OFFLINE_INIT)
    u, t = torch.from_numpy(np.ascontiguousarray(U)), torch.from_numpy(np.ascontiguousarray(T))
    n = int(n_motors)
    if residual and U.shape[1] != n + n_out:
        raise ValueError(f"residual: inputs must be {n} commands and {n_out} sensors, got {U.shape[1]}")
    skip = u[:, n : n + n_out] if residual else 0.0
    opt = torch.optim.LBFGS(
        net.parameters(),
        lr=1.0,
        max_iter=int(iters),
        tolerance_grad=1e-10,
        tolerance_change=1e-14,
        history_size=20,
        line_search_fn="strong_wolfe",
    )

    def closure() -> Any:
        opt.zero_grad()
        loss = ((net(u) + skip - t) ** 2).mean()
        loss.backward()
        return loss

    opt.step(closure)

    def predict(V: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            v = torch.from_numpy(np.ascontiguousarray(V, dtype=np.float64))
            return (net(v) + (v[:, n : n + n_out] if residual else 0.0)).numpy()

    return predict


def jacobian_error(f: Any, U: np.ndarray, free: np.ndarray, J: np.ndarray) -> float:
    """Mean over the ``free`` inputs of |J_hat - J|_F / |J|_F, J_hat = d f_k / d y by central differences
    (FD_STEP), J (k, n): the first k outputs (the wheels) against the n commands (the first n inputs);
    f: (N, n_in) -> (N, n_out)."""
    V = U[free]
    if len(V) == 0:
        return float("nan")
    k, n = J.shape
    Jh = np.empty((len(V), k, n))
    for i in range(n):
        e = np.zeros(V.shape[1])
        e[i] = FD_STEP
        Jh[:, :, i] = (f(V + e)[:, :k] - f(V - e)[:, :k]) / (2 * FD_STEP)
    return float(np.mean(np.linalg.norm(Jh - J, axis=(1, 2)) / np.linalg.norm(J)))


@np.errstate(over="ignore", invalid="ignore")  # a diverged candidate's error is inf or nan: it ranks last
def evaluate(f: Any, sets: dict[str, TestSet], model_inputs: str, J: np.ndarray | None) -> dict[str, float]:
    """MSE (mean over the sensor values) on each test set and the Jacobian error of the predictor f."""
    out = {}
    for name in ("on_policy", "off_policy"):
        ts = sets[name]
        out[name] = float(np.mean((f(ts.inputs(model_inputs)) - ts.x_next) ** 2))
    off = sets["off_policy"]
    out["jacobian"] = float("nan") if J is None else jacobian_error(f, off.inputs(model_inputs), off.free, J)
    return out


def zero_predictor(n_obs: int) -> Any:
    return lambda V: np.zeros((len(V), n_obs))


def no_change_predictor(sets: dict[str, TestSet], model_inputs: str, known: bool = True) -> dict[str, float]:
    """no_change needs x_t, which the action-only model has no input for: evaluated on the test sets.
    Its Jacobian d x_t / d y_t = 0 has relative error 1 where the truth is ``known`` (else NaN)."""
    return {
        "on_policy": float(np.mean((sets["on_policy"].x - sets["on_policy"].x_next) ** 2)),
        "off_policy": float(np.mean((sets["off_policy"].x - sets["off_policy"].x_next) ** 2)),
        "jacobian": 1.0 if known else float("nan"),
    }


# -- methods ----------------------------------------------------------------------------------------------
STRATEGY_SWEEPS: dict[str, tuple[str, tuple[float, ...]]] = {  # each strategy's parameter, swept
    "middle": ("alpha", (0.1, 0.5)),
    "far": ("rho", (0.05, 0.1, 0.2, 0.4)),
    "farlimit": ("limit", (2, 10)),
    "faradapt": ("beta", (0.01, 0.1)),
}
EPS_SWEEP = (0.05, 0.1, 0.2, 0.5)
PPO_INTRINSIC = ("shift", "error")  # PPO's curiosity rewards (agents.rl; §5.1: ||v||; the error E)
PPO_N_STEPS = 512  # PPO's rollout length (several updates even in --quick)
MATCH_STEP = 0.02  # eps at matched behaviour: the active fraction rounded to this grid
DEFAULTS = {"alpha": 0.1, "rho": 0.1, "limit": 10, "beta": 0.01}  # StrategyParams' (the thesis's)


def method_name(kind: str, value: float | None = None) -> str:
    """``passive``, ``random``, ``eps_random@0.1``, ``far`` (the default parameter), ``far@rho=0.2``,
    ``ppo`` (the shift reward) or ``ppo@error`` (value: the index in PPO_INTRINSIC)."""
    if kind in ("passive", "random"):
        return kind
    if kind == "ppo":
        return "ppo" if not value else f"ppo@{PPO_INTRINSIC[int(value)]}"
    if kind == "eps_random":
        return f"eps_random@{value:g}"
    param = STRATEGY_SWEEPS[kind][0]
    return kind if value == DEFAULTS[param] else f"{kind}@{param}={value:g}"


def parse_method(name: str) -> tuple[str, float | None]:
    """(kind, value) of a method name; ValueError naming the method otherwise."""
    import difflib

    kinds = ("passive", "random", "eps_random", "ppo", *STRATEGY_SWEEPS)
    kind, _, rest = name.partition("@")
    if kind not in kinds:
        close = difflib.get_close_matches(kind, kinds, n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise ValueError(f"unknown method {name!r}{hint}; known: {', '.join(kinds)} (e.g. far@rho=0.2)")
    if kind in ("passive", "random"):
        if rest:
            raise ValueError(f"method {kind!r} takes no parameter, got {name!r}")
        return kind, None
    if kind == "ppo":
        if rest and rest not in PPO_INTRINSIC:
            raise ValueError(
                f"method {name!r}: PPO's reward is one of {', '.join(PPO_INTRINSIC)}, got {rest!r}"
            )
        return kind, float(PPO_INTRINSIC.index(rest or "shift"))
    if kind == "eps_random":
        eps = _number(name, rest)
        if not 0.0 <= eps <= 1.0:
            raise ValueError(f"eps of {name!r} must be in [0, 1], got {eps:g}")
        return kind, eps
    param = STRATEGY_SWEEPS[kind][0]
    if not rest:
        return kind, float(DEFAULTS[param])
    key, _, value = rest.partition("=")
    if key != param:
        raise ValueError(f"method {name!r}: {kind}'s parameter is {param}, got {key!r}")
    return kind, _number(name, value)


def _number(name: str, text: str) -> float:
    try:
        value = float(text)
    except ValueError as err:
        raise ValueError(f"method {name!r}: expected a number after '@' or '=', got {text!r}") from err
    if not math.isfinite(value):
        raise ValueError(f"method {name!r}: expected a finite number, got {text!r}")
    return value


class RunData(NamedTuple):
    """One method's run on R seeds: commands Y (S, R, n), sensors X = x_t and XN = x_{t+1} (S, R, m) as
    the model saw them, ``valid`` (S, R) where x_t is the state y_t acted on (False at an episode's first
    step of a trace that only has the last observation), ``own`` (R,) the controller's share of the
    commands, ``online`` (R,) predictors f(V) of the online model after the run, ``finite`` (R,), and
    the behaviour measures per replica."""

    Y: np.ndarray
    X: np.ndarray
    XN: np.ndarray
    valid: np.ndarray
    own: np.ndarray
    online: list[Any]
    finite: np.ndarray
    behaviour: list[dict[str, float | None]]


def model_params(s: Setting, m: dict[str, Any]) -> Any:
    """The world model of setting s with the tuned (or thesis) configuration m."""
    from agents.params import ModelParams

    return ModelParams(
        hidden=int(m.get("hidden", s.hidden)),
        init=str(m.get("init", "0.1")),
        model_inputs=s.model_inputs,
        eta=float(m["eta"]),
        damping=float(m["damping"]),
        residual=bool(m["residual"]),
    )


def loop_run(s: Setting, kind: str, value: float | None, seeds: list[int], steps: int, mp: Any) -> RunData:
    """A strategy, passive, eps-random or random: the agents loop, batched over the seeds."""
    from agents.loop import build_loop
    from agents.strategies import StrategyParams

    controller = make_controller(s.controller, s.n_motors)
    eps = 1.0 if kind == "random" else value if kind == "eps_random" else None
    if eps is not None:
        controller = EpsRandom(controller, eps, seeds, steps, s.n_motors)
    strategy = "passive" if eps is not None else kind
    sp = StrategyParams()
    if kind in STRATEGY_SWEEPS:
        param = STRATEGY_SWEEPS[kind][0]
        sp = StrategyParams(**{param: type(DEFAULTS[param])(value)})  # type: ignore[arg-type]
    loop = build_loop(
        env_source(s.env), controller, [strategy] * len(seeds), ["backmodel"] * len(seeds), seeds,
        strategy_params=sp, model_params=mp,
    )  # fmt: skip
    loop.record_sensors = True
    x0 = loop.obs.copy()
    trace = loop.run(steps, fast=False)
    XN = np.asarray(trace.sensors, np.float64)  # (S, R, n_obs): x_{t+1}
    X = np.concatenate((x0[None], XN[:-1]), axis=0)  # x_t (an ended episode's last one after a reset)
    valid = np.ones(XN.shape[:2], bool)
    if trace.done is not None:
        valid[1:] = ~np.asarray(trace.done[:-1], bool)
    own = 1.0 - (
        controller.replaced.mean(axis=0) if eps is not None else np.asarray(trace.active).mean(axis=0)
    )
    R = len(seeds)
    online = [lambda V, r=r: loop.model.predict(np.broadcast_to(V, (R, *V.shape)))[r] for r in range(R)]
    pose, contact = trace.pose, trace.contact
    beh = [
        behaviour(None if pose is None else pose[:, r, :2], None if contact is None else contact[:, r])
        for r in range(R)
    ]
    return RunData(np.asarray(trace.y, np.float64), X, XN, valid, own, online, loop.model.finite(), beh)


def ppo_run(s: Setting, intrinsic: str, seeds: list[int], steps: int, mp: Any) -> RunData:
    """PPO (SB3, MlpPolicy) whose only reward is the curiosity of agents.rl (``intrinsic``: the shift
    ||v|| or the error E of the wrapper's own world model: the setting's MLP, the tuned eta and damping,
    no skip path, which the wrapper's model has not), one env per seed; its first ``steps``
    transitions then train the benchmark's online model in order, as the loop's would have learnt them."""
    import gymnasium as gym
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv

    import turni_env  # noqa: F401  (registers the ids)
    from agents.loop import replica_rngs
    from agents.model import WorldModel
    from agents.params import WorldParams
    from agents.rl.training import set_threads
    from agents.rl.world_model import WorldModelParams
    from agents.rl.wrappers import BackwardModellingCuriosity, CuriosityParams

    set_threads(1)
    kwargs: dict[str, Any] = WorldParams().env_kwargs() if s.env in ("TurniIR-v0", "TurniLinear-v0") else {}
    reward_model = WorldModelParams(
        hidden=mp.hidden, init=mp.init, eta=mp.eta, damping=mp.damping, inputs=s.model_inputs
    )
    Ys, Xs, XNs, own, online, finite, beh = [], [], [], [], [], [], []
    for seed in seeds:
        source = env_source(s.env)
        rec = recorder(source() if callable(source) else gym.make(s.env, **kwargs), steps)
        env = BackwardModellingCuriosity(
            rec, CuriosityParams(intrinsic, task_reward=False), reward_model, seed=seed
        )
        agent = PPO(
            "MlpPolicy", DummyVecEnv([_returns(env)]), n_steps=PPO_N_STEPS, batch_size=64,
            seed=seed, device="cpu", verbose=0,
        )  # fmt: skip
        agent.learn(total_timesteps=steps)
        env.close()
        Y, X, XN = (np.array(v[:steps], np.float64) for v in (rec.y, rec.x, rec.x_next))
        model = WorldModel(["backmodel"], mp, replica_rngs([seed]), n_obs=X.shape[1], n_motors=Y.shape[1])
        for t in range(steps):  # the loop's pattern order: (u_t, x_{t+1})
            model.learn(model.model_input(Y[t : t + 1], X[t : t + 1]), XN[t : t + 1])
        Ys.append(Y)
        Xs.append(X)
        XNs.append(XN)
        own.append(0.0)
        online.append(lambda V, model=model: model.predict(V[None])[0])
        finite.append(bool(model.finite()[0]))
        pose = np.array(rec.xy[:steps]) if rec.xy else None
        beh.append(behaviour(pose, np.array(rec.contact[:steps], bool) if rec.xy else None))
    stack = lambda v: np.stack(v, axis=1)  # noqa: E731
    return RunData(
        stack(Ys), stack(Xs), stack(XNs), np.ones((steps, len(seeds)), bool), np.array(own), online,
        np.array(finite), beh,
    )  # fmt: skip


def _returns(env: Any) -> Any:
    """A thunk returning env (SB3's DummyVecEnv takes env factories)."""
    return lambda: env


def recorder(env: Any, steps: int) -> Any:
    """``env`` wrapped to record its first ``steps`` transitions (command in [-1, 1], x_t, x_{t+1}) and,
    on our robots, the position and wall contact after each step (lists ``y x x_next xy contact``)."""
    import gymnasium as gym

    class _Recorder(gym.Wrapper):  # type: ignore[type-arg]
        def __init__(self, env: Any) -> None:
            super().__init__(env)
            self.y: list[np.ndarray] = []
            self.x: list[np.ndarray] = []
            self.x_next: list[np.ndarray] = []
            self.xy: list[tuple[float, float]] = []
            self.contact: list[bool] = []
            self._obs: np.ndarray | None = None

        def reset(self, **kw: Any) -> Any:
            obs, info = self.env.reset(**kw)
            self._obs = np.asarray(obs, np.float64)
            return obs, info

        def step(self, action: Any) -> Any:
            obs, r, term, trunc, info = self.env.step(action)
            if len(self.y) < steps and self._obs is not None:
                space: Any = self.action_space
                low, high = space.low, space.high
                a = np.clip(np.asarray(action, np.float64), low, high)
                self.y.append(2.0 * (a - low) / (high - low) - 1.0)  # the loop's command units
                self.x.append(self._obs)
                self.x_next.append(np.asarray(obs, np.float64))
                if "x" in info and "wall_contact" in info:
                    self.xy.append((float(info["x"]), float(info["y"])))
                    self.contact.append(bool(info["wall_contact"]))
            self._obs = np.asarray(obs, np.float64)
            return obs, r, term, trunc, info

    return _Recorder(env)


def history_inputs(U: np.ndarray, valid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(u_t, u_{t-1}) of a run's inputs U (S, n_in) and where both are one episode's (t >= 1)."""
    prev = np.concatenate((np.zeros_like(U[:1]), U[:-1]), axis=0)
    ok = valid.copy()
    ok[0] = False
    ok[1:] &= valid[:-1]
    return np.concatenate((U, prev), axis=1), ok


def run_config(task: dict[str, Any]) -> list[dict[str, Any]]:
    """One method on one setting over ``task['seeds']`` (one batched loop, or one PPO run per seed); one
    row per seed with every predictor's error on every test set and the behaviour measures."""
    s = SETTINGS[task["setting"]]
    seeds, steps, n = [int(x) for x in task["seeds"]], int(task["steps"]), int(task["n_probe"])
    kind, value = parse_method(task["method"])
    mp = model_params(s, task["model"])
    if kind == "ppo":
        run = ppo_run(s, PPO_INTRINSIC[int(value or 0)], seeds, steps, mp)
    else:
        run = loop_run(s, kind, value, seeds, steps, mp)
    J = true_jacobian(task["setting"])
    iters = int(task.get("offline_iter", OFFLINE_ITER))
    rows = []
    for r, seed in enumerate(seeds):
        sets = test_sets(task["setting"], seed, n)
        U = run.Y[:, r] if s.model_inputs == "action" else np.concatenate((run.Y[:, r], run.X[:, r]), axis=1)
        ok = run.valid[:, r]
        preds = {
            "online": run.online[r],
            "ridge": ridge_fit(U[ok], run.XN[ok, r]),
            "zero": zero_predictor(s.n_obs),
        }
        if iters > 0:  # 0: no offline fit (the tuning runs, which rank the online model only)
            preds["offline"] = offline_fit(
                U[ok], run.XN[ok, r], mp.hidden, mp.residual, seed, iters, s.n_motors
            )
        row: dict[str, Any] = {"seed": seed, "own_steps": float(run.own[r]), "finite": bool(run.finite[r])}
        for p, f in preds.items():
            for test, v in evaluate(f, sets, s.model_inputs, J).items():
                row[f"{p}_{test}"] = v
        for test, v in no_change_predictor(sets, s.model_inputs, J is not None).items():
            row[f"no_change_{test}"] = v
        H, hok = history_inputs(U, ok)  # a diagnostic: the ceiling of a model that also sees u_{t-1}
        hist = ridge_fit(H[hok], run.XN[hok, r])
        for test in ("on_policy", "off_policy"):
            ts = sets[test]
            row[f"ridge_history_{test}"] = float(np.mean((hist(ts.history(s.model_inputs)) - ts.x_next) ** 2))
        row.update(run.behaviour[r])
        rows.append(row)
    return rows


def behaviour(xy: np.ndarray | None, contact: np.ndarray | None) -> dict[str, float | None]:
    """Contact onsets and contact-free distance (m) per 1000 steps of one run: positions xy (S, 2) and
    contact (S,) after each step (None without a body)."""
    if xy is None or contact is None:
        return {"contacts_per_1000": None, "distance_free_per_1000": None}
    S = len(contact)
    contact = np.asarray(contact, bool)
    xy = np.asarray(xy, dtype=np.float64)
    step = np.sqrt(np.sum(np.diff(xy, axis=0) ** 2, axis=-1))
    free = ~contact[1:] & ~contact[:-1]
    onsets = int((contact[1:] & ~contact[:-1]).sum() + contact[0])
    return {
        "contacts_per_1000": onsets * 1000.0 / S,
        "distance_free_per_1000": float((step * free).sum() * 1000.0 / S),
    }


# -- the plan: tuning (passive only, its own seeds), the methods, eps-random at matched behaviour -----------
TUNE_SEEDS = (100, 101, 102)  # the model's learning rate, damping, init and class: chosen here, passive only
TUNE_SETTING = {"TurniIR-v0": "TurniIR-v0", "TurniIR-v0/turni-avoid": "TurniIR-v0",
                "TurniLinear-v0": "TurniLinear-v0", "Reacher-v5": "Reacher-v5"}  # fmt: skip  # where tuned
# eta 0.1 and the MLP without the skip path ranked 9th-33rd on every setting in the full grid (2026-12-18,
# 48 configurations a robot setting, seeds 100-102; docs/interpretation/robot.md): left out for the time
TUNE_ETA = (0.01, 0.02, 0.03)
TUNE_DAMPING = (0.0, 0.001)  # 0.001: the thesis's (§6.2.1), the loop's default
TUNE_INIT = ("0.1", "0.003")  # the initial weights' scale: the thesis's 0.1 and a small one
THESIS_MODEL = {"eta": 0.1, "damping": 0.001, "residual": False, "init": "0.1"}  # issue 10's run


def tuning_grid(setting: str) -> list[dict[str, Any]]:
    """The tuning grid of ``setting``: eta x damping x init x the model class, the thesis's init first.
    Classes of an action+obs setting: its MLP with the skip path (residual) and the linear model with
    the skip path (hidden 0: x_hat = x_t + W u_t); an action setting: its linear model."""
    s = SETTINGS[setting]
    classes = [(s.hidden, True), (0, True)] if s.model_inputs == "action+obs" else [(s.hidden, False)]
    return [
        {"eta": e, "damping": d, "residual": r, "init": i, "hidden": h}
        for i in TUNE_INIT
        for h, r in classes
        for d in TUNE_DAMPING
        for e in TUNE_ETA
    ]


def task(
    setting: str,
    method: str,
    seeds: list[int],
    steps: int,
    n_probe: int,
    model: dict[str, Any],
    phase: str,
    offline_iter: int = OFFLINE_ITER,
) -> dict[str, Any]:
    return {
        "experiment": "wmbench",
        "version": 2,
        "setting": setting,
        "method": method,
        "seeds": list(seeds),
        "steps": steps,
        "n_probe": n_probe,
        "model": dict(model),
        "phase": phase,
        "offline_iter": offline_iter,
        "label": f"{phase}:{setting}:{method}",
    }


SHORT = ("far",)  # the strategy swept on a setting's short list (the others at their defaults only)


def methods_of(names: list[str] | None, short: bool = False, ppo: bool = False) -> list[str]:
    """The methods of a run: ``names`` (checked) or every strategy's sweep (``short``: FAR's sweep and
    the others' defaults), the eps sweep, random and (``ppo``) PPO on each curiosity reward."""
    if names is not None:
        return [method_name(*parse_method(n)) for n in names]
    out = ["passive"]
    for kind, (param, values) in STRATEGY_SWEEPS.items():
        swept = values if kind in SHORT or not short else (DEFAULTS[param],)
        out += [method_name(kind, v) for v in swept if not (kind == "middle" and short)]
    out += [method_name("eps_random", e) for e in EPS_SWEEP] + ["random"]
    return out + [method_name("ppo", i) for i in range(len(PPO_INTRINSIC))] if ppo else out


def choose_model(rows: list[dict[str, Any]]) -> tuple[dict[str, Any], list[tuple[dict[str, Any], float]]]:
    """The tuning grid's configuration with the lowest mean online on-policy MSE of passive runs."""
    by: dict[str, list[float]] = {}
    models: dict[str, dict[str, Any]] = {}
    for r in rows:
        key = repr(sorted(r["model"].items()))
        v = r["online_on_policy"]  # None (JSON's NaN) or NaN: a diverged model
        by.setdefault(key, []).append(math.inf if v is None or not np.isfinite(v) else float(v))
        models[key] = r["model"]
    mean = {k: float(np.mean(v)) for k, v in by.items()}  # inf: a diverged model ranks last
    table = sorted(((models[k], mean[k]) for k in by), key=lambda mv: mv[1])
    return table[0][0], table


def matched_eps(stats: dict[str, dict[str, float]], done: set[float]) -> list[float]:
    """eps set to each strategy's measured active fraction (1 - own steps, on the MATCH_STEP grid) where
    it keeps at least half the controller's steps, if not run yet."""
    out = []
    for m, s in stats.items():
        kind = m.split("@")[0]
        if kind in STRATEGY_SWEEPS and s["own_steps"] >= 0.5:
            eps = matched(s["own_steps"])
            if eps not in done and eps not in out:
                out.append(eps)
    return sorted(out)


def matched(own_steps: float) -> float:
    """The eps of eps-random at the behaviour of a method keeping ``own_steps``: its active fraction on
    the MATCH_STEP grid, and at least one step of it for a method active at all (eps 0 is passive)."""
    k = round((1.0 - own_steps) / MATCH_STEP)
    return round(max(k, 1 if own_steps < 1.0 else 0) * MATCH_STEP, 4)


MEASURES = (
    ("own_steps", "contacts_per_1000", "distance_free_per_1000")
    + tuple(f"{p}_{t}" for p in PREDICTORS for t in TEST_SETS)
    + ("ridge_history_on_policy", "ridge_history_off_policy")
)


def summarise(rows: list[dict[str, Any]]) -> dict[str, dict[str, float]]:
    """method -> measure -> mean over seeds (``<measure>_std`` the std; None where not measured, and
    every Jacobian measure of a setting whose truth is not known)."""
    out: dict[str, dict[str, Any]] = {}
    for m in dict.fromkeys(r["method"] for r in rows):
        sel = [r for r in rows if r["method"] == m]
        s: dict[str, Any] = {"seeds": len(sel)}
        for k in MEASURES:
            unknown = k.endswith("_jacobian") and not jacobian_known(sel[0]["setting"])
            vals = [r[k] for r in sel if not unknown and r.get(k) is not None and np.isfinite(r[k])]
            s[k] = float(np.mean(vals)) if vals else None
            s[k + "_std"] = float(np.std(vals)) if vals else None
        out[m] = s
    return out


def benchmark_entry(s: dict[str, Any], predictor: str = "online") -> dict[str, Any]:
    """One method's entry of benchmark.json (the issue's schema)."""
    return {
        "on_policy_mse": s[f"{predictor}_on_policy"],
        "off_policy_mse": s[f"{predictor}_off_policy"],
        "jacobian_error": s[f"{predictor}_jacobian"],
        "own_steps": s["own_steps"],
        "contacts_per_1000": s["contacts_per_1000"],
        "distance_free_per_1000": s["distance_free_per_1000"],
        "offline_fit_mse": s["offline_on_policy"],
        "offline_ridge_mse": s["ridge_on_policy"],
        "offline_ridge_history_mse": s["ridge_history_on_policy"],
        "seeds": s["seeds"],
    }


def benchmark(stats: dict[str, dict[str, dict[str, Any]]]) -> dict[str, dict[str, dict[str, Any]]]:
    """{setting: {method: entry}} with ``zero`` and ``no_change`` (from the passive runs' test sets)."""
    out: dict[str, dict[str, dict[str, Any]]] = {}
    for setting, st in stats.items():
        entries = {m: benchmark_entry(s) for m, s in st.items()}
        if "passive" in st:
            p = st["passive"]
            for b in ("zero", "no_change"):
                entries[b] = {
                    **benchmark_entry(p, b),
                    "own_steps": None,
                    "contacts_per_1000": None,
                    "distance_free_per_1000": None,
                    "offline_fit_mse": None,
                    "offline_ridge_mse": None,
                    "offline_ridge_history_mse": None,
                }
        out[setting] = entries
    return out
