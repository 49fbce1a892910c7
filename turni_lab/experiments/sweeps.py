"""Parameter grids of the chapter-4/5 tasks: one task = one configuration with all its seeds batched.

A task is a flat JSON-able dict naming the ``task`` (parity, encoder, square) and every parameter of
the configuration: the task's (``ParityParams`` ...), the learning rule's (``LearnParams``), the
training protocol's (``TrainParams``) and the run's (``RunParams``: learner, init, seeds). ``run_config``
trains all seeds of the configuration as R replicas of one learner and returns one row per seed;
``turni_lab.experiments.runner.run_tasks`` farms the tasks out. Replica r uses seed ``seed0 + r``: its initial
weights come from ``SeedSequence([seed, 0])``, its presentation order and noise from
``SeedSequence([seed, 1])``, so every configuration sees the same seeds (common random numbers).

For speed, a task may hold a list of learning rates under ``eta``: then R = len(eta) * seeds replicas
run in one learner (per-replica eta) and every row names its own ``eta``.

Every row carries ``code``, a fingerprint of the sources that decide its numbers (``CODE_FILES``; their
syntax trees without docstrings, so reformatting and comments do not count) as this process imported
them: rows of one sweep computed by different versions of the code (an edit
between two resumed runs, or during a run: spawned pool workers import the files as they are on disk
when they start) are detected by :func:`code_versions` instead of silently mixed.
"""

from __future__ import annotations

import ast
import dataclasses
import hashlib
import itertools
import sys
from collections import Counter
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from worldmodels.network import Network
from worldmodels.params import RULES, LearnParams, did_you_mean
from worldmodels.rules import make_learner
from worldmodels.selection import QueryParams
from worldmodels.tasks import (
    TASKS,
    EncoderParams,
    ParityParams,
    SquareParams,
    encoder,
    encoder_spec,
    parity,
    parity_spec,
    square,
    square_spec,
)
from worldmodels.training import TrainParams, TrainResult, train

TASK_PARAMS: dict[str, type] = {"parity": ParityParams, "encoder": EncoderParams, "square": SquareParams}

# The sources whose content decides a row's numbers (worldmodels modules, and this file), by package path.
CODE_FILES: tuple[str, ...] = (
    "worldmodels/forward_kernels.py",
    "worldmodels/kernels.py",
    "worldmodels/network.py",
    "worldmodels/params.py",
    "worldmodels/rules.py",
    "worldmodels/selection.py",
    "worldmodels/shift.py",
    "worldmodels/tasks.py",
    "worldmodels/training.py",
    "turni_lab/experiments/sweeps.py",
)


def _normalised(source: bytes) -> bytes:
    """The syntax tree of a source without docstrings: layout, comments and docs do not count."""
    tree = ast.parse(source)
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if (
            isinstance(body, list)
            and body
            and isinstance(body[0], ast.Expr)
            and isinstance(body[0].value, ast.Constant)
            and isinstance(body[0].value.value, str)
        ):
            body[:] = body[1:] or [ast.Pass()]  # in place: body is the node's own list
    return ast.dump(tree).encode()


def _source(name: str) -> Path:
    """The file of a CODE_FILES name, found through its top-level package (both are imported here), so
    the path holds for a checkout and an installed copy alike."""
    top = sys.modules[name.split("/")[0]]
    assert top.__file__ is not None, f"package {top.__name__} has a file"
    return Path(top.__file__).resolve().parent.parent / name


def _fingerprint() -> str:
    """The first 12 hex digits of SHA-1 over CODE_FILES (name and syntax tree), read now."""
    digest = hashlib.sha1()
    for name in CODE_FILES:
        path = _source(name)
        digest.update(name.encode())
        digest.update(_normalised(path.read_bytes()) if path.exists() else b"<missing>")
    return digest.hexdigest()[:12]


CODE = _fingerprint()  # at import, right after the worldmodels modules were imported


def code_versions(rows: Iterable[dict[str, Any]]) -> Counter:
    """How many rows each code fingerprint produced (``None``: rows written before rows had one)."""
    return Counter(row.get("code") for row in rows)


def code_warning(rows: list[dict[str, Any]]) -> str | None:
    """A warning if not every row was computed by the code as it is now (``CODE``), else None."""
    versions = code_versions(rows)
    other = {k: n for k, n in versions.items() if k != CODE}
    if not other:
        return None
    text = ", ".join(f"{n} rows by {k or 'an unrecorded version'}" for k, n in other.items())
    return (
        f"{text} (current code {CODE}): the worldmodels sources changed since (or while) those rows "
        "were computed; use a new output folder to redo them with the current code"
    )


def code_note(rows: list[dict[str, Any]]) -> str:
    """A report's sentence on the code that computed ``rows`` (the warning also goes to stderr)."""
    warning = code_warning(rows)
    if warning is None:
        return f" All rows were computed by code {CODE} (fingerprint of the worldmodels sources)."
    print(f"warning: {warning}", file=sys.stderr)
    return f" **Warning**: {warning}."


@dataclass(frozen=True)
class RunParams:
    """Which rule, weight initialisation and seeds a configuration runs."""

    learner: str = field(default="backprop", metadata={"help": f"learning rule: {', '.join(RULES)}"})
    init: float = field(
        default=0.1,
        metadata={"help": "weights uniform in [-init, init] (lifted to |w| >= 1e-4)", "range": "(0, inf)"},
    )
    seeds: int = field(
        default=25, metadata={"help": "independent runs per configuration (thesis: 25)", "range": "[1, inf)"}
    )
    seed0: int = field(
        default=0, metadata={"help": "first seed; runs use seed0 .. seed0 + seeds - 1", "range": "[0, inf)"}
    )
    data_seed: int = field(
        default=0,
        metadata={"help": "seed of a random dataset (Square), shared by all runs", "range": "[0, inf)"},
    )

    def __post_init__(self) -> None:
        if self.learner not in RULES:
            raise did_you_mean("learner", self.learner, RULES)
        if not (np.isfinite(self.init) and self.init > 0):
            raise ValueError(f"init must be finite and > 0, got {self.init}")
        if self.seeds < 1:
            raise ValueError(f"seeds must be >= 1, got {self.seeds}")
        if self.seed0 < 0 or self.data_seed < 0:
            raise ValueError(f"seed0 and data_seed must be >= 0, got {self.seed0} and {self.data_seed}")


# Defaults of the sweeps that differ from the dataclasses' own (thesis §4.6.2-§4.6.4).
COMMON_DEFAULTS: dict[str, Any] = {"flat_spot": 0.05}  # §4.6.2: tanh' lifted by 0.05
TASK_DEFAULTS: dict[str, dict[str, Any]] = {
    "parity": {"order": "ordered", "cap": 32000},
    "encoder": {"order": "sampled", "cap": 22000},  # §4.6.3: sampled presentation, 22 000 iterations
    "square": {"order": "sampled", "stop": "cap", "cap": 6000, "eta": 0.05},  # §4.6.4: 6 000 presentations
}
GROUPS: tuple[type, ...] = (LearnParams, TrainParams, RunParams)


def _names(cls: type) -> list[str]:
    return [f.name for f in dataclasses.fields(cls) if f.init]


def resolve(task: str, values: dict[str, Any]) -> dict[str, Any]:
    """One full configuration: defaults, then the task's defaults, then ``values``; validated by building
    every parameter dataclass (a ValueError names the bad parameter). Unknown names are refused."""
    if task not in TASKS:
        raise did_you_mean("task", task, TASKS)
    known = {n for cls in (TASK_PARAMS[task], *GROUPS, QueryParams) for n in _names(cls)}
    for name in values:
        if name not in known:
            raise did_you_mean(f"parameter of {task}", name, sorted(known))
    config: dict[str, Any] = {"task": task}
    for cls in (TASK_PARAMS[task], *GROUPS):
        for f in dataclasses.fields(cls):
            if f.init:
                config[f.name] = f.default
    asked = [n for n in _names(QueryParams) if n in values]
    if asked and values.get("strategy") is None:
        raise ValueError(
            f"query parameters ({', '.join(asked)}) need a query strategy: strategy must be "
            f"one of unequal, far, farlimit, middle, got {values.get('strategy')!r}"
        )
    if asked:  # virtual inputs as queries (§5.2), only if asked
        config.update({f.name: f.default for f in dataclasses.fields(QueryParams)})
    config.update(COMMON_DEFAULTS)
    config.update(TASK_DEFAULTS[task])
    config.update(values)
    for cls in (*GROUPS, QueryParams):  # float | ndarray fields arrive from the CLI as text
        for f in dataclasses.fields(cls):
            if isinstance(f.default, float) and isinstance(config.get(f.name), str):
                try:
                    config[f.name] = float(config[f.name])
                except ValueError:
                    raise ValueError(f"{f.name} must be a number, got {config[f.name]!r}") from None
    build(config)
    query_params(config)
    return config


def build(config: dict[str, Any]) -> tuple[Any, LearnParams, TrainParams, RunParams]:
    """The parameter dataclasses of a configuration (eta may be a list: one value per replica group)."""

    def pick(cls: type) -> dict[str, Any]:
        return {n: config[n] for n in _names(cls) if n in config}

    learn = pick(LearnParams)
    if isinstance(learn.get("eta"), list):
        learn["eta"] = np.repeat(np.asarray(learn["eta"], dtype=float), int(config.get("seeds", 25)))
    return (
        TASK_PARAMS[config["task"]](**pick(TASK_PARAMS[config["task"]])),
        LearnParams(**learn),
        TrainParams(**pick(TrainParams)),
        RunParams(**pick(RunParams)),
    )


def grid(task: str, lists: dict[str, list[Any]]) -> list[dict[str, Any]]:
    """The full grid (cartesian product, in the order of ``lists``) of resolved configurations."""
    names = list(lists)
    return [
        resolve(task, dict(zip(names, combo, strict=True)))
        for combo in itertools.product(*(lists[n] for n in names))
    ]


def dataset_and_spec(task_params: Any, data_seed: int):  # noqa: ANN201 - (Dataset, NetworkSpec)
    """The dataset and network spec of a task's parameters."""
    if isinstance(task_params, ParityParams):
        return parity(task_params.n), parity_spec(task_params)
    if isinstance(task_params, EncoderParams):
        return encoder(task_params.n), encoder_spec(task_params)
    return square(task_params, np.random.default_rng(data_seed)), square_spec(task_params)


def rngs_for(seeds: list[int]) -> tuple[list[np.random.Generator], list[np.random.Generator]]:
    """(init rngs, order rngs): replica r's weights and its presentation order/noise streams."""
    init = [np.random.default_rng(np.random.SeedSequence([s, 0])) for s in seeds]
    order = [np.random.default_rng(np.random.SeedSequence([s, 1])) for s in seeds]
    return init, order


def query_params(config: dict[str, Any]) -> QueryParams | None:
    """The configuration's QueryParams if it uses queries (a 'strategy' field), else None."""
    if config.get("strategy") is None:
        return None
    return QueryParams(**{n: config[n] for n in _names(QueryParams) if n in config})


def train_config(config: dict[str, Any]) -> tuple[TrainResult, Network, list[int]]:
    """Train every replica of a configuration; returns the result, the trained network and replica seeds."""
    task_params, learn, train_params, run = build(config)
    query = query_params(config)
    data, spec = dataset_and_spec(task_params, run.data_seed)
    groups = len(config["eta"]) if isinstance(config.get("eta"), list) else 1
    seeds = [run.seed0 + s for s in range(run.seeds)] * groups
    init_rngs, order_rngs = rngs_for(seeds)
    net = Network.init(spec, init_rngs, run.init)
    learner = make_learner(run.learner, net, learn)
    return train(learner, data, train_params, order_rngs, query=query), net, seeds


def run_config(task: dict[str, Any]) -> list[dict[str, Any]]:
    """The runner's task function: one row per replica (seed, and eta if eta is a list)."""
    result, _, seeds = train_config(task)
    etas = np.repeat(task["eta"], task["seeds"]) if isinstance(task.get("eta"), list) else None
    rows = []
    for r, seed in enumerate(seeds):
        row = {"seed": seed, "code": CODE}
        if etas is not None:
            row["eta"] = float(etas[r])
        for name in TrainResult._fields:
            if name == "curve":
                continue
            value = getattr(result, name)[r]
            if name == "solved":
                row[name] = bool(value)
            elif name in ("presentations", "epochs"):
                row[name] = int(value)
            else:
                row[name] = float(value)
        rows.append(row)
    return rows
