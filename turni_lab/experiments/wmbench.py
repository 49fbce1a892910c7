"""The world-model benchmark (issue 19): which way of choosing commands buys the best world model for
the share of the controller's behaviour given up? One instrument for every env of the loop.

A *setting* is an env with its restricted controller and its world model (:data:`SETTINGS`). A *method*
chooses the commands: a presentation strategy of agents.strategies at one parameter value (``far@rho=0.2``;
``passive`` is the controller alone), ``eps_random@<eps>`` (the controller's command replaced by a
uniform one on an eps fraction of the steps, drawn per step) or ``random`` (uniform commands on every
step). Each method runs on the reporting seeds, its model learning online from its own data.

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
on *the run's own data* (the ceiling of what those data allow), beside the online learner.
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
    """An env, its restricted controller and its world model (hidden 0: the linear model of eq. 6.3)."""

    env: str
    controller: str
    hidden: int
    model_inputs: str
    n_obs: int


SHORT_LIST = ("TurniIR-v0/turni-avoid",)  # settings run with the short method list (the time budget)
SETTINGS: dict[str, Setting] = {
    "TurniIR-v0": Setting("TurniIR-v0", "braitenberg", 8, "action+obs", 10),
    "TurniIR-v0/turni-avoid": Setting("TurniIR-v0", "turni-avoid", 8, "action+obs", 10),
    "TurniLinear-v0": Setting("TurniLinear-v0", "turni", 0, "action", 2),
}


def make_controller(name: str) -> Any:
    from agents import controllers

    if name == "turni-avoid":
        return controllers.TurniAvoidController()
    return controllers.make_controller(name)


class EpsRandom:
    """The controller's command, replaced on an ``eps`` fraction of the steps (drawn per step and replica,
    Generator ``SeedSequence((seed, 4))``) by a uniform command in [-1, 1]^2. ``replaced`` (steps, R)
    records which steps were not the controller's."""

    def __init__(self, controller: Any, eps: float, seeds: list[int], steps: int) -> None:
        self.controller, self.eps = controller, float(eps)
        self.rngs = [np.random.default_rng([int(s), 4]) for s in seeds]
        self.replaced = np.zeros((steps, len(seeds)), bool)
        self.name = f"eps_random@{eps:g}"

    def __call__(self, t: int, obs: np.ndarray) -> np.ndarray:
        y = np.array(self.controller(t, obs), dtype=np.float64)
        for r, rng in enumerate(self.rngs):
            u, cmd = rng.random(), rng.uniform(-1.0, 1.0, 2)
            if u < self.eps:
                y[r] = cmd
                self.replaced[t, r] = True
        return y


# -- test sets --------------------------------------------------------------------------------------------
class TestSet(NamedTuple):
    """n noise-free transitions: commands y_t (n, 2), sensors x_t (n, n_obs), x_{t+1} (n, n_obs), and
    ``free`` (n,): no contact and every |y| outside the dead band (the Jacobian's truth holds)."""

    y: np.ndarray
    x: np.ndarray
    x_next: np.ndarray
    free: np.ndarray

    def inputs(self, model_inputs: str) -> np.ndarray:
        return self.y if model_inputs == "action" else np.concatenate((self.y, self.x), axis=1)


def _world(env: str) -> Any:
    from agents.params import WorldParams
    from agents.world import make_world

    extra = {"ir_sigma": 0.0} if env == "TurniIR-v0" else {}
    return make_world(env, 1, WorldParams(sigma=0.0), **extra)


@functools.lru_cache(maxsize=64)
def test_sets(setting: str, seed: int, n: int) -> dict[str, TestSet]:
    """The seed's ``on_policy`` and ``off_policy`` test sets of ``setting`` (module docstring)."""
    s = SETTINGS[setting]
    out = {}
    for name, world_seed, every in (
        ("on_policy", TEST_SEED + seed, 0),
        ("off_policy", 2 * TEST_SEED + seed, OFF_EVERY),
    ):
        world, controller = _world(s.env), make_controller(s.controller)
        rng = np.random.default_rng([int(seed), 5])
        dead = world.envs[0].params.dead_band if s.env == "TurniIR-v0" else 0.0
        x = world.reset([world_seed]).astype(np.float64)
        contact = bool(getattr(world, "contact", [False])[0])
        Y: list[np.ndarray] = []
        X: list[np.ndarray] = []
        XN: list[np.ndarray] = []
        F: list[bool] = []
        t = 0
        while len(Y) < n:
            y = np.clip(np.asarray(controller(t, x.astype(np.float32)), np.float64), -1.0, 1.0)
            take = t >= WARMUP and (every == 0 or (t - WARMUP) % every == 0)
            if take and every:
                y = rng.uniform(-1.0, 1.0, (1, 2))
            obs, _ = world.step(y)
            x_next = obs.astype(np.float64)
            after = bool(getattr(world, "contact", [False])[0])
            if take:
                Y.append(y[0])
                X.append(x[0])
                XN.append(x_next[0])
                F.append(not contact and not after and bool(np.all(np.abs(y[0]) > dead + 0.01)))
            x, contact, t = x_next, after, t + 1
        out[name] = TestSet(np.array(Y), np.array(X), np.array(XN), np.array(F))
    return out


def true_jacobian(setting: str) -> np.ndarray | None:
    """The true motor Jacobian d x_wheels,t+1 / d y_t (2, 2) where it is known (module docstring)."""
    s = SETTINGS[setting]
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
    U: np.ndarray, T: np.ndarray, hidden: int, residual: bool, seed: int, iters: int = OFFLINE_ITER
) -> Any:
    """The online model's architecture fitted offline: a tanh MLP n_in-hidden-n_out with biases (or the
    linear model without bias for hidden 0), plus the identity skip path with ``residual``; full-batch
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
    skip = u[:, 2 : 2 + n_out] if residual else 0.0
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
            return (net(v) + (v[:, 2 : 2 + n_out] if residual else 0.0)).numpy()

    return predict


def jacobian_error(f: Any, U: np.ndarray, free: np.ndarray, J: np.ndarray) -> float:
    """Mean over the ``free`` inputs of |J_hat - J|_F / |J|_F, J_hat = d f_wheels / d y by central
    differences (FD_STEP); f: (N, n_in) -> (N, n_out)."""
    V = U[free]
    if len(V) == 0:
        return float("nan")
    Jh = np.empty((len(V), 2, 2))
    for i in range(2):
        e = np.zeros(V.shape[1])
        e[i] = FD_STEP
        Jh[:, :, i] = (f(V + e)[:, :2] - f(V - e)[:, :2]) / (2 * FD_STEP)
    return float(np.mean(np.linalg.norm(Jh - J, axis=(1, 2)) / np.linalg.norm(J)))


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


def no_change_predictor(sets: dict[str, TestSet], model_inputs: str) -> dict[str, float]:
    """no_change needs x_t, which the action-only model has no input for: evaluated on the test sets."""
    return {
        "on_policy": float(np.mean((sets["on_policy"].x - sets["on_policy"].x_next) ** 2)),
        "off_policy": float(np.mean((sets["off_policy"].x - sets["off_policy"].x_next) ** 2)),
        "jacobian": 1.0,  # d x_t / d y_t = 0: the relative error of a zero Jacobian
    }


# -- methods ----------------------------------------------------------------------------------------------
STRATEGY_SWEEPS: dict[str, tuple[str, tuple[float, ...]]] = {  # each strategy's parameter, swept
    "middle": ("alpha", (0.1, 0.5)),
    "far": ("rho", (0.05, 0.1, 0.2, 0.4)),
    "farlimit": ("limit", (2, 10)),
    "faradapt": ("beta", (0.01, 0.1)),
}
EPS_SWEEP = (0.05, 0.1, 0.2, 0.5)
MATCH_STEP = 0.02  # eps at matched behaviour: the active fraction rounded to this grid
DEFAULTS = {"alpha": 0.1, "rho": 0.1, "limit": 10, "beta": 0.01}  # StrategyParams' (the thesis's)


def method_name(kind: str, value: float | None = None) -> str:
    """``passive``, ``random``, ``eps_random@0.1``, ``far`` (the default parameter) or ``far@rho=0.2``."""
    if kind in ("passive", "random"):
        return kind
    if kind == "eps_random":
        return f"eps_random@{value:g}"
    param = STRATEGY_SWEEPS[kind][0]
    return kind if value == DEFAULTS[param] else f"{kind}@{param}={value:g}"


def parse_method(name: str) -> tuple[str, float | None]:
    """(kind, value) of a method name; ValueError naming the method otherwise."""
    import difflib

    kinds = ("passive", "random", "eps_random", *STRATEGY_SWEEPS)
    kind, _, rest = name.partition("@")
    if kind not in kinds:
        close = difflib.get_close_matches(kind, kinds, n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise ValueError(f"unknown method {name!r}{hint}; known: {', '.join(kinds)} (e.g. far@rho=0.2)")
    if kind in ("passive", "random"):
        if rest:
            raise ValueError(f"method {kind!r} takes no parameter, got {name!r}")
        return kind, None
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


def run_config(task: dict[str, Any]) -> list[dict[str, Any]]:
    """One method on one setting over ``task['seeds']`` in one batched loop; one row per seed with every
    predictor's error on every test set and the behaviour measures."""
    from agents.loop import build_loop
    from agents.params import ModelParams
    from agents.strategies import StrategyParams

    s = SETTINGS[task["setting"]]
    seeds, steps, n = [int(x) for x in task["seeds"]], int(task["steps"]), int(task["n_probe"])
    kind, value = parse_method(task["method"])
    controller = make_controller(s.controller)
    eps = 1.0 if kind == "random" else value if kind == "eps_random" else None
    if eps is not None:
        controller = EpsRandom(controller, eps, seeds, steps)
    strategy = "passive" if eps is not None else kind
    sp = (
        StrategyParams(**{STRATEGY_SWEEPS[kind][0]: type(DEFAULTS[STRATEGY_SWEEPS[kind][0]])(value)})  # type: ignore[arg-type]
        if (kind in STRATEGY_SWEEPS)
        else StrategyParams()
    )
    m = task["model"]
    mp = ModelParams(
        hidden=s.hidden,
        model_inputs=s.model_inputs,
        eta=float(m["eta"]),
        damping=float(m["damping"]),
        residual=bool(m["residual"]),
    )
    loop = build_loop(
        s.env,
        controller,
        [strategy] * len(seeds),
        ["backmodel"] * len(seeds),
        seeds,
        strategy_params=sp,
        model_params=mp,
    )
    loop.record_sensors = True
    x0 = loop.obs.copy()
    trace = loop.run(steps, fast=False)
    X_next = np.asarray(trace.sensors, np.float64)  # (S, R, n_obs): x_{t+1}
    X = np.concatenate((x0[None], X_next[:-1]), axis=0)  # x_t
    Y = np.asarray(trace.y, np.float64)
    J = true_jacobian(task["setting"])
    own = 1.0 - (
        controller.replaced.mean(axis=0) if eps is not None else np.asarray(trace.active).mean(axis=0)
    )
    rows = []
    for r, seed in enumerate(seeds):
        sets = test_sets(task["setting"], seed, n)
        U = Y[:, r] if s.model_inputs == "action" else np.concatenate((Y[:, r], X[:, r]), axis=1)
        preds = {
            "online": lambda V, r=r: loop.model.predict(np.broadcast_to(V, (len(seeds), *V.shape)))[r],
            "ridge": ridge_fit(U, X_next[:, r]),
            "offline": offline_fit(
                U, X_next[:, r], s.hidden, mp.residual, seed, int(task.get("offline_iter", OFFLINE_ITER))
            ),
            "zero": zero_predictor(s.n_obs),
        }
        row: dict[str, Any] = {
            "seed": seed,
            "own_steps": float(own[r]),
            "finite": bool(loop.model.finite()[r]),
        }
        for p, f in preds.items():
            for test, v in evaluate(f, sets, s.model_inputs, J).items():
                row[f"{p}_{test}"] = v
        for test, v in no_change_predictor(sets, s.model_inputs).items():
            row[f"no_change_{test}"] = v
        row.update(behaviour(trace, r))
        rows.append(row)
    return rows


def behaviour(trace: Any, r: int) -> dict[str, float | None]:
    """Contact onsets and contact-free distance (m) per 1000 steps of replica r (None without a body)."""
    if trace.pose is None:
        return {"contacts_per_1000": None, "distance_free_per_1000": None}
    S = trace.steps
    contact = np.asarray(trace.contact[:, r], bool)
    xy = np.asarray(trace.pose[:, r, :2], dtype=np.float64)
    step = np.sqrt(np.sum(np.diff(xy, axis=0) ** 2, axis=-1))
    free = ~contact[1:] & ~contact[:-1]
    onsets = int((contact[1:] & ~contact[:-1]).sum() + contact[0])
    return {
        "contacts_per_1000": onsets * 1000.0 / S,
        "distance_free_per_1000": float((step * free).sum() * 1000.0 / S),
    }


# -- the plan: tuning (passive only, its own seeds), the methods, eps-random at matched behaviour -----------
TUNE_SEEDS = (100, 101, 102)  # the model's learning rate, damping and class are chosen here, passive only
TUNE_SETTING = {"TurniIR-v0": "TurniIR-v0", "TurniIR-v0/turni-avoid": "TurniIR-v0",
                "TurniLinear-v0": "TurniLinear-v0"}  # fmt: skip  # where each setting's model is tuned
TUNE_ETA = (0.01, 0.03, 0.1)
TUNE_DAMPING = (0.0, 0.001)  # 0.001: the thesis's (§6.2.1), the loop's default
THESIS_MODEL = {"eta": 0.1, "damping": 0.001, "residual": False}  # the loop's defaults (issue 10's run)


def tuning_grid(setting: str) -> list[dict[str, Any]]:
    residual = (False, True) if SETTINGS[setting].model_inputs == "action+obs" else (False,)
    return [{"eta": e, "damping": d, "residual": r} for r in residual for d in TUNE_DAMPING for e in TUNE_ETA]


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
        "version": 1,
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


def methods_of(names: list[str] | None, short: bool = False) -> list[str]:
    """The methods of a run: ``names`` (checked) or every strategy's sweep (``short``: FAR's sweep and
    the others' defaults), the eps sweep and random."""
    if names is not None:
        return [method_name(*parse_method(n)) for n in names]
    out = ["passive"]
    for kind, (param, values) in STRATEGY_SWEEPS.items():
        swept = values if kind in SHORT or not short else (DEFAULTS[param],)
        out += [method_name(kind, v) for v in swept if not (kind == "middle" and short)]
    return out + [method_name("eps_random", e) for e in EPS_SWEEP] + ["random"]


def choose_model(rows: list[dict[str, Any]]) -> tuple[dict[str, Any], list[tuple[dict[str, Any], float]]]:
    """The tuning grid's configuration with the lowest mean online on-policy MSE of passive runs."""
    by: dict[str, list[float]] = {}
    models: dict[str, dict[str, Any]] = {}
    for r in rows:
        key = repr(sorted(r["model"].items()))
        by.setdefault(key, []).append(r["online_on_policy"])
        models[key] = r["model"]
    table = sorted(((models[k], float(np.mean(v))) for k, v in by.items()), key=lambda mv: mv[1])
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
    """The eps of eps-random at the behaviour of a method keeping ``own_steps``."""
    return round(round((1.0 - own_steps) / MATCH_STEP) * MATCH_STEP, 4)


MEASURES = ("own_steps", "contacts_per_1000", "distance_free_per_1000") + tuple(
    f"{p}_{t}" for p in PREDICTORS for t in TEST_SETS
)


def summarise(rows: list[dict[str, Any]]) -> dict[str, dict[str, float]]:
    """method -> measure -> mean over seeds (``<measure>_std`` the std; None where not measured)."""
    out: dict[str, dict[str, Any]] = {}
    for m in dict.fromkeys(r["method"] for r in rows):
        sel = [r for r in rows if r["method"] == m]
        s: dict[str, Any] = {"seeds": len(sel)}
        for k in MEASURES:
            vals = [r[k] for r in sel if r.get(k) is not None and np.isfinite(r[k])]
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
                }
        out[setting] = entries
    return out
