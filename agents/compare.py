"""Strategy/learner comparisons over seeds: the task function of ``turni compare`` and chapter 6.

One task is one ``strategy/learner`` pair over ``seeds`` seeds (replicas of one batched loop); it
writes its per-step traces to ``<traces>/<strategy>_<learner>.npz`` and returns one result row per seed
(:func:`agents.summary.rows`), so a sweep runner (``turni_lab.experiments.runner.run_tasks``)
keeps every finished pair when a comparison is interrupted.
"""

from __future__ import annotations

import zipfile
from dataclasses import asdict, replace
from pathlib import Path
from typing import Any

import numpy as np

from agents.controllers import ControllerParams
from agents.learning import LearningParams, make_any_controller
from agents.loop import build_loop
from agents.params import ModelParams, WorldParams
from agents.storage import savez, task_key
from agents.strategies import GATE, StrategyParams, split_gate
from agents.summary import aggregate, pose_measures, rows, summarize

TRACE_KEYS = ("det", "forward", "turn", "shift_norm", "active", "threshold", "error")


def split_strategy(name: str) -> tuple[str, bool]:
    """``"middle+gate"`` -> ("middle", True); ``"middle"`` -> ("middle", False); the name is checked
    (:func:`agents.strategies.split_gate`)."""
    return split_gate(name)


def parse_pairs(text: str) -> list[tuple[str, str]]:
    """``"passive/backprop,middle+gate/backmodel"`` -> [(strategy, learner), ...], names checked
    (did-you-mean); a strategy may carry the suffix ``+gate`` (the remedy, StrategyParams.gate)."""
    from agents.model import check_rule

    pairs = []
    for part in (p.strip() for p in text.split(",")):
        if not part:
            continue
        if part.count("/") != 1:
            raise ValueError(
                f"a run must be written strategy/learner (e.g. farlimit/backmodel), got {part!r}"
            )
        strategy, learner = part.split("/")
        base, gate = split_strategy(strategy)
        pairs.append((base + (GATE if gate else ""), check_rule(learner)))
    if not pairs:
        raise ValueError(f"--runs must name at least one strategy/learner pair, got {text!r}")
    if len(set(pairs)) != len(pairs):
        raise ValueError(f"--runs names a pair twice: {text!r}")
    return pairs


def make_task(
    env: str,
    controller: str,
    strategy: str,
    learner: str,
    seeds: int,
    steps: int,
    strategy_params: StrategyParams,
    model_params: ModelParams,
    world_params: WorldParams,
    controller_params: ControllerParams,
    traces: str | Path | None,
    label: str = "",
    learning_params: Any = None,
    first_seed: int = 0,
    gym_packages: list[str] | tuple[str, ...] = (),
) -> dict[str, Any]:
    """The JSON-able task of one pair (its key covers every parameter). ``strategy`` may end in
    ``+gate``: the task then runs the base strategy with ``StrategyParams.gate = True``.
    ``learning_params`` only for a learnt controller, so the keys of the fixed controllers' tasks stay
    as they were. ``first_seed`` K runs the seeds K .. K + seeds - 1 (stored only when K != 0, so the
    keys of the runs on seeds 0 .. N-1 stay as they were)."""
    from agents.learning import LEARNING_RULES

    base, gate = split_strategy(strategy)
    if gate:
        strategy_params = replace(strategy_params, gate=True)
    label = label or f"{strategy}/{learner}"
    strategy = base
    extra: dict[str, Any] = {}
    if str(controller).strip().lower() in LEARNING_RULES:
        extra["learning_params"] = asdict(learning_params or LearningParams())
    if int(first_seed) != 0:
        extra["first_seed"] = int(first_seed)
    if gym_packages:  # modules that register the env (a worker process imports them too)
        extra["gym_packages"] = list(gym_packages)
    return {**extra,
        "env": env, "controller": controller, "strategy": strategy, "learner": learner,
        "seeds": int(seeds), "steps": int(steps), "label": label or f"{strategy}/{learner}",
        "strategy_params": asdict(strategy_params), "model_params": asdict(model_params),
        "world_params": asdict(world_params), "controller_params": asdict(controller_params),
        "traces": None if traces is None else str(traces),
    }  # fmt: skip


def trace_file(task: dict[str, Any]) -> Path | None:
    if task.get("traces") is None:
        return None
    name = task["label"].replace("/", "_").replace(" ", "_").replace("=", "")
    return Path(task["traces"]) / f"{name}.npz"


def run_pair(task: dict[str, Any]) -> list[dict[str, Any]]:
    """Run one pair over its seeds; write its traces; return one row per seed."""
    from agents.world import import_gym_packages

    import_gym_packages(task.get("gym_packages"))
    first = int(task.get("first_seed", 0))
    seeds = list(range(first, first + int(task["seeds"])))
    loop = build_loop(
        task["env"],
        make_any_controller(
            task["controller"],
            ControllerParams(**task["controller_params"]),
            LearningParams(**task.get("learning_params", {})),
        ),  # fmt: skip
        [task["strategy"]] * len(seeds),
        [task["learner"]] * len(seeds),
        seeds,
        StrategyParams(**task["strategy_params"]),
        ModelParams(**task["model_params"]),
        WorldParams(**task["world_params"]),
    )
    det0 = loop.det()  # the initial model's det: its sign is the basin
    trace = loop.run(int(task["steps"]))
    summary = summarize(trace, loop.model.finite())
    path = trace_file(task)
    if path is not None:
        save_traces(
            path, trace, seeds, int(task.get("trace_block", 1)), key=task_key(task), extra={"det0": det0}
        )
    out = rows(summary, seeds, pose_measures(trace, getattr(loop.world, "arena_size", None)))
    for row, d in zip(out, det0, strict=True):
        row["det0"] = float(d)
    if loop.model.linear and loop.model.inputs == "action":  # the learnt W of eq. 6.3 (x = W y), per seed
        for row, W in zip(out, loop.model.matrix(), strict=True):
            row["W"] = W.tolist()
    return out


def save_traces(
    path: Path,
    trace: Any,
    seeds: list[int],
    block: int = 1,
    window: int = 2000,
    key: str = "",
    extra: dict | None = None,
) -> None:
    """Write a pair's traces: each field (S // block, seeds) as block means (block = 1: every step;
    ``active`` becomes the active fraction per block; ``abs_forward``, ``abs_turn`` are block means of
    the speeds' magnitudes), plus the last ``window`` raw steps of every
    field as ``window_<field>``, the arrays of ``extra`` (e.g. ``det0``, (seeds,) the initial det) and
    ``task_key`` (the key of the task that wrote it, so a resumed comparison knows whether the file still
    belongs to it). Written atomically (complete or absent), in the trace's own dtypes: float32 (bool
    for ``active``), which loses nothing the loop computed. Not compressed: measured on 25 seeds x
    20,000 steps, deflate saves 27-42 % of the 12.5 MB but takes 0.85-1.3 s instead of 0.03-0.06 s
    (level 1-6), as long as computing the pair itself."""
    path.parent.mkdir(parents=True, exist_ok=True)
    S = trace.steps
    arrays: dict[str, np.ndarray] = {"seeds": np.array(seeds), "block": np.array(block),
                                     "task_key": np.array(key)}  # fmt: skip
    arrays.update({k: np.asarray(v) for k, v in (extra or {}).items()})
    n = S // block
    wheels = trace.forward is not None
    for key in TRACE_KEYS + (("abs_forward", "abs_turn") if block > 1 and wheels else ()):
        if getattr(trace, key.removeprefix("abs_")) is None:  # a body without wheel speeds
            continue
        a = np.abs(getattr(trace, key[4:])) if key.startswith("abs_") else getattr(trace, key)
        if block > 1:
            a = a[: n * block].astype(np.float32).reshape(n, block, -1).mean(axis=1)
        arrays[key] = a
        if not key.startswith("abs_"):
            arrays[f"window_{key}"] = getattr(trace, key)[max(0, S - window) :]
    if trace.pose is not None:
        arrays["pose"] = trace.pose[::block]
    if trace.done is not None:  # episode ends per block (count)
        d = trace.done
        arrays["done"] = d[: n * block].reshape(n, block, -1).sum(axis=1) if block > 1 else d
    savez(path, compress=False, **arrays)


def traces_current(task: dict[str, Any]) -> bool:
    """Whether the task's trace file exists and was written by this very task (same key): False when it
    is missing, unreadable or holds another configuration's traces (same pair, other steps)."""
    path = trace_file(task)
    if path is None:
        return True
    try:
        with np.load(path, allow_pickle=False) as data:
            return "task_key" in data.files and str(data["task_key"]) == task_key(task)
    except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile):
        return False


def load_traces(path: str | Path) -> dict[str, np.ndarray]:
    """The arrays of a pair's trace file: each (S, seeds), ``seeds`` (seeds,)."""
    with np.load(path, allow_pickle=False) as data:
        return {k: data[k] for k in data.files}


def summarize_pairs(tasks: list[dict[str, Any]], result_rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One entry per task: its parameters and the aggregate over its seeds (``"runs"`` of summary.json)."""
    out = []
    for task in tasks:
        key = task_key(task)
        mine = [r for r in result_rows if r.get("task_key") == key]
        agg = aggregate(mine) if mine else {"seeds": 0, "diverged": 0}
        params = {**task["strategy_params"], **task["model_params"], **task["world_params"]}
        entry = {"label": task["label"], "strategy": task["strategy"], "learner": task["learner"],
                 "steps": task["steps"], **agg, "env": task["env"], "controller": task["controller"],
                 "params": params}  # fmt: skip
        path = trace_file(task)
        if path is not None:
            entry["traces"] = str(path)
        out.append(entry)
    return out


COLUMNS = (("det_mean", "det"), ("det_std", "±std"), ("det_good", "det>0.5"), ("abs_det_mean", "|det|"),
           ("abs_forward_mean", "|fwd|"),
           ("abs_turn_mean", "|turn|"), ("active_fraction", "active"), ("mean_active_run", "run len"),
           ("diverged", "diverged"))  # fmt: skip


def table(entries: list[dict[str, Any]]) -> str:
    """A plain-text table of the pairs (second-half averages, mean over seeds; ``det>0.5``: k of N seeds).
    Every cell keeps a space before it: a value too wide for ``.3f`` in 8 characters is written ``.3g``."""
    width = max(len(e["label"]) for e in entries) + 2
    wheels = any(np.isfinite(e.get("abs_forward_mean", np.nan)) for e in entries)
    columns = [c for c in COLUMNS if wheels or c[0] not in ("abs_forward_mean", "abs_turn_mean")]  # a body
    # without wheel speeds (a Gymnasium env) has no forward or turning speed: no all-nan columns
    head = "pair".ljust(width) + "".join(f"{name:>9s}" for _, name in columns) + f"{'seeds':>7s}"
    lines = [head, "-" * len(head)]
    for e in entries:
        cells = []
        for key, _ in columns:
            v = e.get(key, float("nan"))
            if key == "det_good":
                text = f"{v}/{e.get('seeds', 0)}"
            elif key == "diverged":
                text = f"{v:d}"
            else:
                text = f"{v:.1f}" if key == "mean_active_run" else f"{v:.3f}"
                text = text if len(text) <= 8 else f"{v:.3g}"
            cells.append(" " + text.rjust(8))
        lines.append(e["label"].ljust(width) + "".join(cells) + f"{e.get('seeds', 0):7d}")
    return "\n".join(lines)
