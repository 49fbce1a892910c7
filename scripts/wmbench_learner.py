"""Why does the robot benchmark's passive online model beat "no change" by so little? (issue 19)

Runs the Braitenberg wanderer alone (passive) on TurniIR-v0 for the tuning seeds 100, 101, 102 (never a
reporting seed) and replays each run's transitions, in their order, through online learners that differ
from the loop's in one thing: an eta schedule eta_t = eta0 / (1 + t / T), the weights averaged over the
run's second half, or the step before (y_{t-1}, x_{t-1}) as more inputs. Passive commands do not depend
on the model, so a replay is the run that learner would have had. Beside them the offline ceilings on
the same data: ridge on (y_t, x_t), ridge on (y_t, x_t, y_{t-1}, x_{t-1}), and the offline MLP fit.
Prints a markdown table: on-policy MSE (the benchmark's test sets) and no change / it, mean over seeds.

    python scripts/wmbench_learner.py [STEPS] [seeds]     # defaults 3000 3 (~1 min on one core)
"""

from __future__ import annotations

import sys
from typing import Any

import numpy as np

from agents.loop import replica_rngs
from agents.model import WorldModel
from turni_lab.experiments import wmbench as wm
from worldmodels.params import P_ETA

SETTING = "TurniIR-v0"
MLP = {"eta": 0.02, "damping": 0.0, "residual": True, "init": "0.003"}  # the MLP's best on these seeds
LINEAR = {"eta": 0.03, "damping": 0.0, "residual": True, "init": "0.003", "hidden": 0}
N_PROBE = 500


def replay(
    run: wm.RunData,
    seeds: list[int],
    model: dict[str, Any],
    schedule: float | None = None,
    average: bool = False,
    history: bool = False,
) -> WorldModel:
    """The run's transitions through a fresh online model; ``schedule`` T: eta0 / (1 + t / T)."""
    s = wm.SETTINGS[SETTING]
    steps, R = run.Y.shape[:2]
    n = s.n_motors + (s.n_motors + s.n_obs if history else 0)  # the step before enters as "commands"
    m = WorldModel(["backmodel"] * R, wm.model_params(s, model), replica_rngs(seeds), s.n_obs, n)
    _, _, net, learner = m.groups[0]
    total = np.zeros_like(net.W)
    for t in range(steps):
        if schedule is not None:  # through the learner's public state (the packed parameter table)
            state: dict[str, Any] = dict(learner.state_dict())
            state["params"] = np.array(state["params"])
            state["params"][:, P_ETA] = model["eta"] / (1.0 + t / schedule)
            learner.load_state_dict(state)
        m.learn(inputs(run.Y[t], run.X[t], prev(run.Y, t), prev(run.X, t), history), run.XN[t])
        if average and t >= steps // 2:
            total += net.W
    if average:
        net.W[...] = total / (steps - steps // 2)
    return m


def prev(A: np.ndarray, t: int) -> np.ndarray:
    return np.zeros_like(A[0]) if t == 0 else A[t - 1]


def inputs(y: np.ndarray, x: np.ndarray, yp: np.ndarray, xp: np.ndarray, history: bool) -> np.ndarray:
    """(y_t, [y_{t-1}, x_{t-1},] x_t): x_t last, where the skip path reads it."""
    return np.concatenate((y, yp, xp, x) if history else (y, x), axis=-1)


def main(steps: int, seeds: list[int]) -> None:
    s = wm.SETTINGS[SETTING]
    sets = [wm.test_sets(SETTING, seed, N_PROBE)["on_policy"] for seed in seeds]
    run = wm.loop_run(s, "passive", None, seeds, steps, wm.model_params(s, MLP))
    rows: dict[str, list[float]] = {}

    def score(name: str, f: Any, history: bool = False) -> None:
        for r, ts in enumerate(sets):
            V = inputs(ts.y, ts.x, ts.y_prev, ts.x_prev, history)
            rows.setdefault(name, []).append(float(np.mean((f(r, V) - ts.x_next) ** 2)))

    def online(m: WorldModel) -> Any:
        return lambda r, V: m.predict(np.broadcast_to(V, (len(seeds), *V.shape)))[r]

    score("no change", lambda r, V: sets[r].x)
    score("MLP + skip, eta 0.02 (the loop's learner)", lambda r, V: run.online[r](V))
    variants: list[tuple[str, dict[str, Any], dict[str, Any]]] = [  # (name, model, replay options)
        ("  eta 0.05 / (1 + t / 1000)", {**MLP, "eta": 0.05}, {"schedule": 1000.0}),
        ("  eta 0.03, weights averaged over the second half", {**MLP, "eta": 0.03}, {"average": True}),
        ("  with the step before as input", MLP, {"history": True}),
        ("linear + skip, eta 0.03", LINEAR, {}),
        ("  with the step before as input, eta 0.01", {**LINEAR, "eta": 0.01}, {"history": True}),
    ]
    for name, model, options in variants:
        score(name, online(replay(run, seeds, model, **options)), bool(options.get("history")))
    ridge, ridge_h = "offline ridge (y_t, x_t)", "offline ridge (y_t, x_t, y_t-1, x_t-1)"
    mlp = "offline MLP fit"
    fits: dict[str, list[Any]] = {ridge: [], ridge_h: [], mlp: []}
    for r, seed in enumerate(seeds):
        U = np.concatenate((run.Y[:, r], run.X[:, r]), axis=1)
        H, ok = wm.history_inputs(U, run.valid[:, r])
        fits[ridge].append(wm.ridge_fit(U, run.XN[:, r]))
        hist = wm.ridge_fit(H[ok], run.XN[ok, r])
        fits[ridge_h].append(
            lambda V, hist=hist: hist(np.concatenate((V[:, :2], V[:, -10:], V[:, 2:-10]), axis=1))
        )  # the history inputs' order (u_t, u_t-1)
        fits[mlp].append(wm.offline_fit(U, run.XN[:, r], s.hidden, True, seed))
    for name, fs in fits.items():
        score(name, lambda r, V, fs=fs: fs[r](V), history="t-1" in name)
    base = float(np.mean(rows["no change"]))
    print(f"TurniIR-v0, passive, seeds {', '.join(map(str, seeds))}, {steps} steps: on-policy MSE\n")
    print("| learner | on-policy MSE | no change / it |\n|---|---|---|")
    for name, v in rows.items():
        print(f"| {name} | {np.mean(v):.3g} | {base / np.mean(v):.2f} |")


if __name__ == "__main__":
    steps = int(sys.argv[1]) if len(sys.argv) > 1 else 3000
    main(steps, list(wm.TUNE_SEEDS[: int(sys.argv[2]) if len(sys.argv) > 2 else 3]))
