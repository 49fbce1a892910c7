"""Benchmark of the learning rules (``turni bench --only worldmodels``).

Microseconds per presentation per replica for BACKPROP, BACKMODELGIANT, BACKMODEL and BACKMODELFULLBP
(with their default shift schemes, ``shift_method="auto"``) on a 4-6-1
tanh network learning 4-parity from a small initialisation (§4.6.2: init 0.1, eta 0.2, flat-spot 0.05,
ordered presentation, from the first epoch on) and on the 2x2 linear model of chapter 6 learning a noisy
identity, single (R = 1) and batched (R = 1000); the mean shift iterations and the fraction of
presentations whose shift ran to max_iter (those dominate the cost), and the feed-forward passes the
shifts computed per presentation (``computed_iterations``: the iterations' cost); the cost ratios against
BACKPROP measured in the same run (the machine is shared, so ratios are the robust figures); and the
cost of one ``learn`` call of the agents' case (2x2, R = 125). The shift schemes (``OPTIONS``: the
thesis's loop, linesearch, early stop, both, warm start) are timed at R = 1000 beside the defaults, all
alternated in one loop, with their own iteration counts and ratios (``+loop`` is the thesis's loop bit for
bit; the others are not: their learning success is checked on the 4-Parity grid,
docs/interpretation/worldmodels.md); and the shift alone of the learned 2x2 model (the chapter-6 case)
against a BACKPROP step: default, loop and linesearch. Times are CPU time of this process
(``time.process_time``, best of several runs), so other processes on a shared machine inflate them less.
Every run starts from a fresh initialisation and presents the same S patterns, so R = 1 and R = 1000
time the same workload (replica 0 of the batch is the single run).
"""

from __future__ import annotations

import itertools
import time
from typing import Any

import numpy as np

from worldmodels import LearnParams, Network, NetworkSpec, make_learner

SECTION = "worldmodels"
RULES_TIMED = ("backprop", "backmodelgiant", "backmodel", "backmodel-fullbp")
# The rules run with their defaults (shift_method "auto": the per-rule scheme); the shift schemes
# (docs/interpretation/worldmodels.md, "Faster shifts") are timed beside them at R = 1000, "loop" being the
# thesis's loop bit for bit.
OPTIONS: dict[str, dict[str, Any]] = {
    "loop": {"shift_method": "loop"},
    "linesearch": {"shift_method": "linesearch", "shift_early_stop": False},
    "early-stop": {"shift_method": "loop", "shift_early_stop": True},
    "linesearch+early-stop": {"shift_method": "linesearch", "shift_early_stop": True},
    "warm-start": {"shift_method": "loop", "shift_warm_start": True},
}


def _parity_task(S: int, R: int) -> tuple[NetworkSpec, np.ndarray, np.ndarray, float]:
    X = np.array(list(itertools.product([-1.0, 1.0], repeat=4)))
    Y = np.where((X > 0).sum(1) % 2 == 1, 0.9, -0.9)[:, None]
    idx = np.arange(S) % 16  # ordered presentation
    Xs = np.ascontiguousarray(np.broadcast_to(X[idx][:, None], (S, R, 4)))
    Ys = np.ascontiguousarray(np.broadcast_to(Y[idx][:, None], (S, R, 1)))
    return NetworkSpec(sizes=(4, 6, 1), activations=("tanh", "tanh"), bias=(True, True)), Xs, Ys, 0.1


def _linear_task(S: int, R: int) -> tuple[NetworkSpec, np.ndarray, np.ndarray, float]:
    # replica-major draws from two streams, so replica 0's patterns do not depend on R
    Xs = np.random.default_rng(0).uniform(-1, 1, (R, S, 2)).transpose(1, 0, 2).copy()
    noise = np.random.default_rng(1).normal(0, 0.05, (R, S, 2)).transpose(1, 0, 2)
    Ys = Xs + noise  # the world of eq. 6.1 with A = identity, plus noise
    return NetworkSpec(sizes=(2, 2), activations=("linear",), bias=(False,)), Xs, Ys, 0.1


TASKS = {"4-6-1": _parity_task, "2x2": _linear_task}


def _params(task: str, **options: Any) -> LearnParams:
    return LearnParams(
        eta=0.2 if task == "4-6-1" else 0.1, flat_spot=0.05 if task == "4-6-1" else 0.0, **options
    )


def _time_rule(
    rule: str, task: str, S: int, R: int, reps: int, options: dict[str, Any] | None = None
) -> tuple[float, float, float, float]:
    """(best seconds for S steps of R replicas from a fresh init, mean shift iterations, fraction of
    presentations whose shift hit max_iter, mean feed-forward passes the shift loops computed per
    presentation: the iterations' cost, without those counted but skipped once eps is stuck at eps_min)."""
    spec, Xs, Ys, init = TASKS[task](S, R)
    params = _params(task, **(options or {}))
    best, iters, hits, computed = np.inf, 0.0, 0.0, 0.0
    for _ in range(reps):
        net = Network.init(spec, [np.random.default_rng(s) for s in range(R)], init=init)
        learner = make_learner(rule, net, params)
        start = time.process_time()
        info = learner.learn_sequence(Xs, Ys)
        best = min(best, time.process_time() - start)
        iters, hits = float(info.iterations.mean()), float(info.hit_max.mean())
        computed = float(learner.forward_passes().mean()) / S
    return best, iters, hits, computed


def _time_shift_2x2(S: int, R: int, reps: int) -> dict[str, float]:
    """The chapter-6 case: a 2x2 linear model that has learned the noisy identity with BACKPROP for S
    steps, then S more steps from copies of it with BACKPROP and with BACKMODELGIANT (loop and
    linesearch), best of ``reps`` (CPU time, in one kernel call each, no Python per pattern). A GIANT
    step is a BACKPROP step plus the shift (its backpropagation to the inputs and iterations) plus the
    weight update at the virtual input, so (GIANT - BACKPROP) / BACKPROP is the shift's cost in BACKPROP
    steps (an upper bound: it includes that extra update)."""
    spec, Xs, Ys, init = _linear_task(2 * S, R)
    net = Network.init(spec, [np.random.default_rng(s) for s in range(R)], init=init)
    make_learner("backprop", net, _params("2x2")).learn_sequence(Xs[:S], Ys[:S])
    Xe, Ye = Xs[S:], Ys[S:]
    out: dict[str, float] = {}
    runs = {
        "backprop": ("backprop", {}),
        "default": ("backmodelgiant", {}),
        "loop": ("backmodelgiant", {"shift_method": "loop"}),
        "linesearch": ("backmodelgiant", {"shift_method": "linesearch"}),
    }
    best = dict.fromkeys(runs, np.inf)
    iters = dict.fromkeys(runs, 0.0)
    for _ in range(reps):  # alternated, so a slow moment of the machine hits all alike
        for name, (rule, options) in runs.items():
            learner = make_learner(rule, net.copy(), _params("2x2", **options))
            start = time.process_time()
            info = learner.learn_sequence(Xe, Ye)
            best[name] = min(best[name], time.process_time() - start)
            iters[name] = float(info.iterations.mean())
    bp = best["backprop"]
    out[f"worldmodels/backprop/2x2-learned/R{R}/us_per_presentation"] = bp / (S * R) * 1e6
    for method in ("default", "loop", "linesearch"):
        key = f"worldmodels/backmodelgiant+{method}/2x2-learned/R{R}"
        out[f"{key}/us_per_presentation"] = best[method] / (S * R) * 1e6
        out[f"{key}/mean_iterations"] = iters[method]
        out[f"worldmodels/ratio/backmodelgiant+{method}_over_backprop/2x2-learned"] = best[method] / bp
        out[f"worldmodels/ratio/shift_{method}_over_backprop/2x2-learned"] = (best[method] - bp) / bp
    return out


def _time_learn_calls(rule: str, calls: int, R: int = 125) -> float:
    """Microseconds per ``learner.learn(x, target)`` call (all R replicas) on the 2x2 linear model."""
    spec, Xs, Ys, init = _linear_task(calls, R)
    net = Network.init(spec, [np.random.default_rng(s) for s in range(R)], init=init)
    learner = make_learner(rule, net, LearnParams(eta=0.1))
    learner.learn(Xs[0], Ys[0])
    start = time.process_time()
    for s in range(calls):
        learner.learn(Xs[s], Ys[s])
    return (time.process_time() - start) / calls * 1e6


def run(quick: bool = False) -> dict[str, float]:
    """Flat, named figures; ``quick`` takes seconds (noisier)."""
    S = 32 if quick else 320  # presentations per replica (20 epochs of 4-parity)
    reps = {1: 5 if quick else 30, 1000: 1 if quick else 3}
    for rule in RULES_TIMED:  # compile (or load the cache) outside the timings
        for task in TASKS:
            _time_rule(rule, task, 2, 2, 1)
    out: dict[str, float] = {}
    for task in TASKS:
        for R in (1, 1000):
            variants: list[tuple[str, str, dict[str, Any]]] = [(rule, rule, {}) for rule in RULES_TIMED]
            if R == 1000:  # the shift schemes at R = 1000, beside the defaults
                variants += [
                    (rule, f"{rule}+{name}", options)
                    for rule in RULES_TIMED[1:]
                    for name, options in OPTIONS.items()
                ]
            best = dict.fromkeys([name for _, name, _ in variants], np.inf)
            for _ in range(reps[R]):  # alternated, so a slow moment of the machine hits all alike
                for rule, name, options in variants:
                    seconds, iters, hits, computed = _time_rule(rule, task, S, R, 1, options)
                    best[name] = min(best[name], seconds)
                    key = f"worldmodels/{name}/{task}/R{R}"
                    out[f"{key}/us_per_presentation"] = best[name] / (S * R) * 1e6
                    if rule != "backprop":
                        out[f"{key}/mean_iterations"] = iters
                        out[f"{key}/computed_iterations"] = computed
                        out[f"{key}/hit_max_fraction"] = hits
            bp = best["backprop"]
            for _, name, _ in variants[1:]:
                suffix = "" if R == 1000 else f"/R{R}"
                out[f"worldmodels/ratio/{name}_over_backprop/{task}{suffix}"] = best[name] / bp
    out.update(_time_shift_2x2(S, 1000, reps[1000]))
    calls = 2000 if quick else 20000
    for rule in ("backprop", "backmodelgiant"):
        out[f"worldmodels/learn_call/{rule}/2x2/R125/us_per_call"] = _time_learn_calls(rule, calls)
    return out
