"""Checkpoint and resume a loop: one ``.npz`` file that loads without pickle.

The file holds every array of :meth:`SensorimotorLoop.state_dict` (model weights and learner state,
strategy state, the last command and observation, the world's buffered noise) under ``/``-joined
keys, and one JSON document ``__meta__`` with the scalars (step t, i.e. the controller's phase), the
noise Generators' ``bit_generator.state`` and the configuration the loop was built from, so
:func:`load` can rebuild it. ``np.load(path, allow_pickle=False)`` reads it. The file is written
atomically (complete or absent, :func:`agents.storage.savez`), compressed.

A checkpoint is untrusted input: :func:`load` checks it against the state of a loop freshly built from
the recorded configuration before anything is restored — the same keys, every array's shape and dtype
kind, finite floats (where the fresh loop's are finite), integers >= 0 — and any defect (a truncated or
flipped file, JSON where a zip belongs, wrong shapes, t < 0, NaN observations, inf weights) is one
ValueError naming the file and the field.
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

FORMAT = "turni-loop-checkpoint/1"
# no value of a loop's state comes near this (weights, noise, commands in [-1, 1]); a larger one is a
# crafted or corrupt file, and would overflow the run within steps
MAX_ABS = 1e12


def _flatten(tree: dict[str, Any], prefix: str, arrays: dict[str, np.ndarray], meta: dict[str, Any]) -> None:
    for key, value in tree.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            _flatten(value, name + "/", arrays, meta)
        elif isinstance(value, np.ndarray):
            arrays[name] = np.asarray(value)
        else:
            meta[name] = value


def _unflatten(flat: dict[str, Any]) -> dict[str, Any]:
    tree: dict[str, Any] = {}
    for name, value in flat.items():
        node = tree
        *parents, leaf = name.split("/")
        for p in parents:
            node = node.setdefault(p, {})
        node[leaf] = value
    return tree


def loop_config(loop: Any) -> dict[str, Any]:
    """The JSON-able configuration :func:`agents.loop.build_loop` recorded (empty if built otherwise)."""
    return dict(getattr(loop, "config", {}) or {})


def save(loop: Any, path: str | Path) -> Path:
    """Write the loop's state to ``path`` (``.npz``); returns the path."""
    arrays: dict[str, np.ndarray] = {}
    meta: dict[str, Any] = {}
    _flatten(loop.state_dict(), "", arrays, meta)
    document = {"format": FORMAT, "state": meta, "config": loop_config(loop)}
    arrays["__meta__"] = np.array(json.dumps(document, default=_json_default))
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    from agents.storage import savez

    return savez(path, compress=True, **arrays)  # compress named, so no array can be taken for it


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.floating):
        return float(obj)
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):  # an instance (asdict takes no class)
        return dataclasses.asdict(obj)
    raise TypeError(f"checkpoint value of type {type(obj).__name__} is not JSON-serialisable")


def read(path: str | Path) -> tuple[dict[str, Any], dict[str, Any]]:
    """``(state, config)`` from a checkpoint file (no pickle); ValueError if it is not one."""
    path = Path(path)
    try:
        data = np.load(path, allow_pickle=False)
        if not isinstance(data, np.lib.npyio.NpzFile):
            raise ValueError("it holds a single array, not an .npz archive")
        with data:
            flat: dict[str, Any] = {k: data[k] for k in data.files if k != "__meta__"}
            document = json.loads(str(data["__meta__"]))
    except Exception as err:  # an untrusted file: whatever the zip, zlib or npy readers raise
        raise ValueError(
            f"{str(path)!r} is not a readable loop checkpoint: {type(err).__name__}: {err}"
        ) from None
    if not isinstance(document, dict) or document.get("format") != FORMAT:
        found = document.get("format") if isinstance(document, dict) else type(document).__name__
        raise ValueError(f"{str(path)!r} has format {found!r}, expected {FORMAT!r}")
    state, config = document.get("state"), document.get("config")
    if not isinstance(state, dict) or not isinstance(config, dict):
        raise ValueError(f"{str(path)!r}: the checkpoint's state or configuration is missing")
    flat.update(state)
    return _unflatten(flat), config


def load(path: str | Path, loop: Any = None, controller: Any = None) -> Any:
    """Restore a checkpoint into ``loop``, or rebuild the loop from the recorded configuration first
    (``controller``: needed when the loop ran a policy, which is not stored). Every field is checked
    first (:func:`check_state`); ValueError naming the file otherwise."""
    state, config = read(path)
    try:
        if loop is None:
            loop = rebuild(config, controller)
        check_state(state, loop.state_dict())
        loop.load_state_dict(state)
    except (ValueError, TypeError, KeyError, IndexError, AttributeError, NotImplementedError) as err:
        message = str(err) if isinstance(err, ValueError) else f"{type(err).__name__}: {err}"
        raise ValueError(f"{str(path)!r} is not a valid checkpoint of this loop: {message}") from None
    return loop


def check_state(state: Any, reference: Any, name: str = "") -> None:
    """ValueError unless ``state`` has the structure of ``reference`` (a fresh loop's state_dict): the
    same keys; arrays of the same shape and dtype kind, finite where the reference is finite; scalars
    of the same type, integers >= 0 and floats finite."""
    where = name or "the state"
    if isinstance(reference, dict):
        if not isinstance(state, dict):
            raise ValueError(f"{where}: expected a mapping, got {type(state).__name__}")
        missing, extra = sorted(set(reference) - set(state)), sorted(set(state) - set(reference))
        if missing or extra:
            raise ValueError(f"{where}: missing fields {missing}, unexpected fields {extra}")
        for key, ref in reference.items():
            check_state(state[key], ref, f"{name}/{key}" if name else key)
    elif isinstance(reference, np.ndarray):
        if not isinstance(state, np.ndarray):
            raise ValueError(f"{where}: expected an array, got {type(state).__name__}")
        if state.shape != reference.shape:
            raise ValueError(f"{where}: expected shape {reference.shape}, got {state.shape}")
        if state.dtype.kind != reference.dtype.kind:  # an int array in a float's place loses nothing
            raise ValueError(f"{where}: expected dtype {reference.dtype}, got {state.dtype}")  # ...or all
        if reference.dtype.kind == "f":
            bad = ~np.isfinite(state.astype(np.float64)) & np.isfinite(reference)
            if bad.any():
                raise ValueError(f"{where}: {int(bad.sum())} non-finite values (NaN or inf)")
            huge = np.isfinite(state) & (np.abs(state.astype(np.float64)) > MAX_ABS)
            if huge.any():
                raise ValueError(f"{where}: values beyond +-{MAX_ABS:g}, e.g. {float(state[huge].flat[0])!r}")
        if reference.dtype.kind == "i" and (state < 0).any():
            raise ValueError(f"{where}: negative values {state[state < 0][:3].tolist()}")
    elif isinstance(reference, (bool, str)):
        if type(state) is not type(reference):
            raise ValueError(f"{where}: expected {type(reference).__name__}, got {state!r}")
    elif isinstance(reference, int):
        if isinstance(state, bool) or not isinstance(state, int) or state < 0:
            raise ValueError(f"{where}: expected an integer >= 0, got {state!r}")
    elif isinstance(reference, float):
        if isinstance(state, bool) or not isinstance(state, (int, float)) or not math.isfinite(state):
            raise ValueError(f"{where}: expected a finite number, got {state!r}")
        if abs(state) > MAX_ABS:
            raise ValueError(f"{where}: expected a number within +-{MAX_ABS:g}, got {state!r}")
    elif isinstance(reference, list):
        if not isinstance(state, list) or len(state) != len(reference):
            raise ValueError(f"{where}: expected a list of {len(reference)}, got {str(state)[:60]}")
        for i, (s, r) in enumerate(zip(state, reference, strict=True)):
            if isinstance(r, (dict, list, int, float, str)):
                check_state(s, r, f"{where}[{i}]")


def _sine(c: dict[str, Any]) -> tuple[list[float], list[float], list[float]]:
    """The recorded sine controller's (amplitude, omega, phase), each n finite numbers (one per motor,
    the same n for all three); amplitudes in [-1, 1], frequencies > 0. ValueError naming the field
    otherwise (a count that does not fit the body is refused by the loop's build)."""
    out: list[list[float]] = []
    for name in ("amplitude", "omega", "phase"):
        v: Any = c.get(name)
        n = len(out[0]) if out else None  # the amplitudes' count fixes n
        ok = (
            isinstance(v, list)
            and len(v) >= 1
            and (n is None or len(v) == n)
            and all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in v)
        )
        if ok and name == "amplitude":
            ok = all(-1.0 <= x <= 1.0 for x in v)
        if ok and name == "omega":
            ok = all(0.0 < x <= MAX_ABS for x in v)
        if not ok:
            count = "one or more" if n is None else f"{n} (one per motor, as the amplitudes)"
            raise ValueError(
                f"controller/{name}: expected {count} finite numbers in range, got {str(v)[:60]}"
            )
        out.append([float(x) for x in v])
    return out[0], out[1], out[2]


def rebuild(config: dict[str, Any], controller: Any = None) -> Any:
    """A fresh loop from a recorded :func:`loop_config`."""
    from agents.controllers import SineController
    from agents.loop import build_loop
    from agents.params import ModelParams, WorldParams
    from agents.strategies import StrategyParams

    if not config:
        raise ValueError("the checkpoint records no configuration: pass the loop to restore into")
    env_id = config.get("env_id")
    if env_id != "TurniLinear-v0":
        raise ValueError(
            f"checkpoints of {env_id} runs are not supported (only TurniLinear-v0 runs resume: the "
            "physics robots' pymunk space state is not saved)"
        )
    if controller is None:
        c = config.get("controller")
        if not c:
            raise ValueError("the checkpoint's loop ran a policy controller: pass controller=")
        if "learning" in c:  # a learnt controller: its C, h come from the state (issue 11)
            from agents.learning import LearningController, LearningParams

            controller = LearningController(c["name"], LearningParams(**c["learning"]))
        else:
            controller = SineController(*_sine(c), name=c["name"])
    return build_loop(
        config["env_id"],
        controller,
        config["strategies"],
        config["learners"],
        config["seeds"],
        [StrategyParams(**p) for p in config["strategy_params"]],
        ModelParams(**config["model_params"]),
        WorldParams(**config["world_params"]),
        **config.get("env_kwargs", {}),
    )
