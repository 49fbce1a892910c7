"""The configurations of chapter 6: one task per (strategy, learner, parameter overrides), and the
thesis-given constants (high damping, Fig. 6.5's thresholds, the investigation's noise levels)."""

from __future__ import annotations

from functools import partial
from pathlib import Path
from typing import Any

HIGH_DAMPING = 0.01  # "high damping" of Fig. 6.4 (the thesis gives no value): 10x the default 0.001
RHOS = (0.001, 0.01, 0.03, 0.1, 0.3, 1.0)  # Fig. 6.5 (its caption lists 0.001 three times)
SIGMAS = (0.1, 0.2)  # noise levels of the investigation (the default is 0.05; the thesis gives none)
BLOCK = 20  # chapter-6 traces are stored as 20-step block means


def _one(strategy: str, learner: str, runs: Path, seeds: int, steps: int, controller: str = "turni",
          first_seed: int = 0, **overrides: Any) -> dict[str, Any]:  # fmt: skip
    """The task of one configuration; overrides name fields of the parameter dataclasses."""
    from agents.compare import make_task
    from agents.controllers import ControllerParams
    from agents.params import ModelParams, WorldParams
    from agents.strategies import StrategyParams

    def fields_of(cls: type[Any]) -> dict[str, Any]:
        names = set(cls.__dataclass_fields__)
        return {k: v for k, v in overrides.items() if k in names}

    parts = (
        StrategyParams(**fields_of(StrategyParams)),
        ModelParams(**fields_of(ModelParams)),
        WorldParams(**fields_of(WorldParams)),
        ControllerParams(**fields_of(ControllerParams)),
    )
    unknown = set(overrides) - {n for p in parts for n in p.__dataclass_fields__}
    assert not unknown, f"unknown overrides {unknown}"
    label = f"{strategy}/{learner}" + ("" if controller == "turni" else f" {controller}")
    label += "".join(f" {k}={v}" for k, v in sorted(overrides.items()))
    task = make_task(
        "TurniLinear-v0",
        controller,
        strategy,
        learner,
        seeds,
        steps,
        *parts,
        runs / "traces",
        label,
        first_seed=first_seed,
    )
    task["trace_block"] = BLOCK
    return task


def plan(runs: Path, seeds: int, steps: int, first_seed: int = 0) -> dict[str, dict[str, Any]]:
    """name -> task of every configuration of the chapter (shared ones appear once), on the seeds
    first_seed .. first_seed + seeds - 1."""
    _task = partial(_one, first_seed=first_seed)
    t = {
        "bp": _task("passive", "backprop", runs, seeds, steps),
        "bm": _task("passive", "backmodel", runs, seeds, steps),
        "middle": _task("middle", "backmodel", runs, seeds, steps),
        "farlimit": _task("farlimit", "backmodel", runs, seeds, steps),
        "faradapt": _task("faradapt", "backmodel", runs, seeds, steps),
        "faradapt_fast": _task("faradapt", "backmodel", runs, seeds, steps, beta=0.1),
        "faradapt_straight": _task("faradapt", "backmodel", runs, seeds, steps, controller="straight"),
        "bp_straight": _task("passive", "backprop", runs, seeds, steps, controller="straight"),
        "middle_identity": _task("middle", "backmodel", runs, seeds, steps, init="identity"),
        "middle_fullbp": _task("middle", "backmodel-fullbp", runs, seeds, steps),
    }
    for name, strategy in (("bm", "passive"), ("middle", "middle"), ("farlimit", "farlimit")):
        t[f"{name}_d0"] = _task(strategy, "backmodel", runs, seeds, steps, damping=0.0)
        t[f"{name}_dhigh"] = _task(strategy, "backmodel", runs, seeds, steps, damping=HIGH_DAMPING)
        t[f"{name}_coloured"] = _task(strategy, "backmodel", runs, seeds, steps, tau=10.0)
    for sigma in SIGMAS:
        t[f"middle_s{sigma}"] = _task("middle", "backmodel", runs, seeds, steps, sigma=sigma)
        t[f"farlimit_s{sigma}"] = _task("farlimit", "backmodel", runs, seeds, steps, sigma=sigma)
    for rho in RHOS:
        t[f"rho{rho}"] = (
            t["farlimit"] if rho == 0.1 else _task("farlimit", "backmodel", runs, seeds, steps, rho=rho)
        )
    return t
