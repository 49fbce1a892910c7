"""Checkpoint and resume a loop: one ``.npz`` file that loads without pickle.

The file holds every array of :meth:`SensorimotorLoop.state_dict` (model weights and learner state,
strategy state, the last command and observation, the world's buffered noise) under ``/``-joined
keys, and one JSON document ``__meta__`` with the scalars (step t, i.e. the controller's phase), the
noise Generators' ``bit_generator.state`` and the configuration the loop was built from, so
:func:`load` can rebuild it. ``np.load(path, allow_pickle=False)`` reads it.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

import numpy as np

FORMAT = "turni-loop-checkpoint/1"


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
    with path.open("wb") as fh:
        np.savez(fh, **arrays)
    return path


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.floating):
        return float(obj)
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if dataclasses.is_dataclass(obj):
        return dataclasses.asdict(obj)
    raise TypeError(f"checkpoint value of type {type(obj).__name__} is not JSON-serialisable")


def read(path: str | Path) -> tuple[dict[str, Any], dict[str, Any]]:
    """``(state, config)`` from a checkpoint file (no pickle)."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as data:
            flat: dict[str, Any] = {k: data[k] for k in data.files if k != "__meta__"}
            document = json.loads(str(data["__meta__"]))
    except (OSError, KeyError, ValueError) as err:
        raise ValueError(f"{str(path)!r} is not a readable loop checkpoint: {err}") from err
    if document.get("format") != FORMAT:
        raise ValueError(f"{str(path)!r} has format {document.get('format')!r}, expected {FORMAT!r}")
    flat.update(document["state"])
    return _unflatten(flat), document["config"]


def load(path: str | Path, loop: Any = None, controller: Any = None) -> Any:
    """Restore a checkpoint into ``loop``, or rebuild the loop from the recorded configuration first
    (``controller``: needed when the loop ran a policy, which is not stored)."""
    state, config = read(path)
    if loop is None:
        loop = rebuild(config, controller)
    loop.load_state_dict(state)
    return loop


def rebuild(config: dict[str, Any], controller: Any = None) -> Any:
    """A fresh loop from a recorded :func:`loop_config`."""
    from agents.controllers import SineController
    from agents.loop import build_loop
    from agents.params import ModelParams, WorldParams
    from agents.strategies import StrategyParams

    if not config:
        raise ValueError("the checkpoint records no configuration: pass the loop to restore into")
    if controller is None:
        c = config.get("controller")
        if not c:
            raise ValueError("the checkpoint's loop ran a policy controller: pass controller=")
        if "learning" in c:  # a learnt controller: its C, h come from the state (issue 11)
            from agents.learning import LearningController, LearningParams

            controller = LearningController(c["name"], LearningParams(**c["learning"]))
        else:
            controller = SineController(c["amplitude"], c["omega"], c["phase"], name=c["name"])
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
