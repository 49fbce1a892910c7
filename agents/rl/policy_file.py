"""A trained SB3 policy as a pickle-free pair: ``policy.pt`` (weights) and ``policy.json`` (how to build it).

SB3's ``PPO.load(model.zip)`` unpickles (cloudpickle) parts of the zip: a crafted ``model.zip`` runs code
on load. ``turni train`` therefore also writes

* ``policy.pt``   — ``policy.state_dict()``, saved with ``torch.save``; read with
  ``torch.load(..., weights_only=True)``, which refuses anything but tensors and plain containers;
* ``policy.json`` — the policy's constructor parameters (``_get_constructor_parameters()``): plain
  JSON values, spaces as ``{"box": ...}`` records, and classes (activation, optimiser, features
  extractor, the policy itself) as dotted names that are imported only from ``torch.nn``, ``torch.optim``
  and ``stable_baselines3`` (:data:`ALLOWED_MODULES`), never executed from the file.

:func:`load_policy` rebuilds the policy from the pair: ``policy.predict(obs, deterministic=True)`` is the
same as the model's. ``turni enjoy`` loads it by default; an SB3 zip only with ``--trust-pickle``.
"""

from __future__ import annotations

import importlib
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

FORMAT = "turni-policy/1"
WEIGHTS, SPEC = "policy.pt", "policy.json"
ALLOWED_MODULES = ("torch.nn.", "torch.optim.", "stable_baselines3.")
_SKIP = ("lr_schedule", "features_extractor")  # rebuilt by the constructor (a dummy schedule, a new module)


def save_policy(agent: Any, out_dir: str | Path, algo: str) -> tuple[Path, Path]:
    """Write ``out_dir/policy.pt`` and ``out_dir/policy.json`` for ``agent`` (an SB3 model)."""
    import torch

    out = Path(out_dir)
    policy = agent.policy
    params = {k: _encode(v, k) for k, v in policy._get_constructor_parameters().items() if k not in _SKIP}
    spec = {"format": FORMAT, "algo": algo, "class": _class_name(type(policy)), "kwargs": params}
    weights, spec_path = out / WEIGHTS, out / SPEC
    tmp = weights.with_name(weights.name + ".tmp")
    torch.save(policy.state_dict(), tmp)
    tmp.replace(weights)
    tmp = spec_path.with_name(spec_path.name + ".tmp")
    tmp.write_text(json.dumps(spec, indent=1, allow_nan=False) + "\n")
    tmp.replace(spec_path)
    return weights, spec_path


def load_policy(folder: str | Path) -> Any:
    """The SB3 policy of ``folder/policy.json`` with the weights of ``folder/policy.pt`` (no unpickling).

    ValueError naming the file when either is missing, malformed, or not a weights-only file.
    """
    import torch

    folder = Path(folder)
    weights, spec_path = folder / WEIGHTS, folder / SPEC
    for path in (weights, spec_path):
        if not path.is_file():
            raise ValueError(f"{str(path)!r} does not exist (turni train writes {WEIGHTS} and {SPEC})")
    try:
        spec = json.loads(spec_path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise ValueError(f"{str(spec_path)!r} is not valid JSON: {err}") from err
    if not isinstance(spec, dict) or spec.get("format") != FORMAT:
        raise ValueError(f"{str(spec_path)!r} is not a {FORMAT} file")
    cls = _import_class(spec.get("class"), spec_path)
    kwargs = {k: _decode(v, spec_path) for k, v in dict(spec.get("kwargs") or {}).items()}
    try:
        state = torch.load(weights, map_location="cpu", weights_only=True)
    except Exception as err:  # weights_only refuses pickled objects: an UnpicklingError, or a corrupt file
        raise ValueError(f"{str(weights)!r} is not a weights-only state_dict: {err}") from err
    try:
        policy = cls(lr_schedule=lambda _: 0.0, **kwargs)
        policy.load_state_dict(state)
    except (TypeError, RuntimeError, KeyError) as err:
        raise ValueError(f"{str(weights)!r} does not fit {str(spec_path)!r}: {err}") from err
    policy.set_training_mode(False)
    return policy


def _class_name(cls: type) -> str:
    return f"{cls.__module__}.{cls.__qualname__}"


def _import_class(name: Any, source: Path) -> type:
    if not (isinstance(name, str) and name.startswith(ALLOWED_MODULES) and "." in name):
        raise ValueError(
            f"{str(source)!r}: class {name!r} is not from one of "
            f"{', '.join(m + '*' for m in ALLOWED_MODULES)}"
        )
    module, _, attr = name.rpartition(".")
    try:
        cls = getattr(importlib.import_module(module), attr)
    except (ImportError, AttributeError) as err:
        raise ValueError(f"{str(source)!r}: class {name!r} cannot be imported: {err}") from err
    if not isinstance(cls, type):
        raise ValueError(f"{str(source)!r}: {name!r} is not a class")
    return cls


def _number(x: float) -> float | str:
    return float(x) if math.isfinite(x) else repr(float(x))  # strict JSON: 'inf', '-inf'


def _encode(value: Any, key: str) -> Any:
    from gymnasium import spaces

    if isinstance(value, spaces.Box):
        return {
            "box": {
                "low": [_number(x) for x in value.low.ravel()],
                "high": [_number(x) for x in value.high.ravel()],
                "shape": list(value.shape),
                "dtype": str(value.dtype),
            }
        }
    if isinstance(value, spaces.Discrete):
        return {"discrete": {"n": int(value.n), "start": int(value.start)}}
    if isinstance(value, type):
        return {"class": _class_name(value)}
    if isinstance(value, dict):
        return {"dict": {str(k): _encode(v, f"{key}.{k}") for k, v in value.items()}}
    if isinstance(value, (list, tuple)):
        return [_encode(v, key) for v in value]
    if isinstance(value, (bool, int, str)) or value is None:
        return value
    if isinstance(value, float):
        return _number(value)
    raise ValueError(f"policy parameter {key!r} = {value!r} cannot be stored in {SPEC}")


def _decode(value: Any, source: Path) -> Any:
    from gymnasium import spaces

    if isinstance(value, list):
        return [_decode(v, source) for v in value]
    if not isinstance(value, dict):
        return float(value) if value in ("inf", "-inf", "nan") else value
    if "box" in value:
        box = value["box"]
        shape = tuple(int(s) for s in box["shape"])
        dtype = np.dtype(box["dtype"])
        if dtype not in (np.float32, np.float64):
            raise ValueError(f"{str(source)!r}: Box dtype must be float32 or float64, got {dtype}")
        low = np.array([float(x) for x in box["low"]], dtype=dtype).reshape(shape)
        high = np.array([float(x) for x in box["high"]], dtype=dtype).reshape(shape)
        return spaces.Box(low, high, shape=shape, dtype=dtype)
    if "discrete" in value:
        return spaces.Discrete(int(value["discrete"]["n"]), start=int(value["discrete"]["start"]))
    if "class" in value:
        return _import_class(value["class"], source)
    if "dict" in value:
        return {k: _decode(v, source) for k, v in value["dict"].items()}
    raise ValueError(f"{str(source)!r}: unknown record {sorted(value)}")


TRUST_HINT = (
    "loading an SB3 zip unpickles it, which runs any code a crafted file holds; pass --trust-pickle "
    "only for a file you trust"
)


def run_folder(path: str | Path) -> Path:
    """The run folder of ``--model``: a folder itself, or the folder of a file in it."""
    path = Path(path)
    return path if path.is_dir() else path.parent


def load_run(model_path: str | Path, trust_pickle: bool = False) -> tuple[Any, dict[str, Any]]:
    """(policy, run.json dict) of a run written by :func:`train`; ``model_path`` is the run folder or a
    file in it (``policy.pt``, ``model.zip``).

    By default the weights-only ``policy.pt`` + ``policy.json`` are loaded (no unpickling). With
    ``trust_pickle`` the SB3 zip ``model_path`` (or ``model.zip`` of the folder) is loaded with
    ``<Algo>.load``, which unpickles it. Both results have ``predict(obs, deterministic=True)``.
    """
    from agents.rl.training import ALGOS, algo_class

    path = Path(model_path)
    if not path.exists():
        raise ValueError(f"model file {str(path)!r} does not exist")
    folder = run_folder(path)
    run_path = folder / "run.json"
    if not run_path.is_file() and (folder.parent / "run.json").is_file():  # DIR/eval: the best policy
        run_path = folder.parent / "run.json"
    if not run_path.is_file():
        raise ValueError(f"run.json next to the model ({str(run_path)!r}) does not exist")
    try:
        run = json.loads(run_path.read_text())
        algo = run["train"]["algo"]
    except (json.JSONDecodeError, UnicodeDecodeError, KeyError, TypeError) as err:
        raise ValueError(f"{str(run_path)!r} is not a run.json of turni train: {err}") from err
    if algo not in ALGOS:
        raise ValueError(f"{str(run_path)!r}: algo must be one of {ALGOS}, got {algo!r}")
    if trust_pickle:
        zip_path = path if path.is_file() and path.suffix == ".zip" else folder / "model.zip"
        return algo_class(algo).load(zip_path, device="cpu"), run
    if path.is_file() and path.suffix == ".zip" and not (folder / "policy.pt").exists():
        raise ValueError(f"{str(path)!r} has no weights-only policy.pt beside it; {TRUST_HINT}")
    return load_policy(folder), run
