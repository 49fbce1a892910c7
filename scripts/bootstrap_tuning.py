"""The runs the learnt controller's defaults (issue 21) were chosen on: seeds 0-9, 20,000 steps.

Homeokinesis, passive/BACKPROP, on the given envs, for every combination of the timing
(``ctrl_delay`` 0 = Sox's, 1 = issue 11's), C_0 (``uniform:0.1``, ``identity:0.1``, ``identity:1``) and
the model of the learning signal (``own`` = Sox's A y + S x + b, ``own-a`` = A y, ``world``); one JSON
line per configuration with the medians over the ten seeds. The reporting seeds (100-124) are the
bootstrap chapter's (``turni figures --chapter bootstrap``); docs/interpretation/controller.md has
the table and the choice.

    nice -n 5 .venv/bin/python scripts/bootstrap_tuning.py TurniLinear-v0,Turni-v0,TurniIR-v0 20000 out.jsonl
"""

from __future__ import annotations

import json
import sys
import time
from multiprocessing import Pool
from typing import Any

import numpy as np

SEEDS = list(range(10))  # the tuning seeds
DELAYS = (0, 1)
INITS = ("uniform:0.1", "identity:0.1", "identity:1")
MODELS = ("own", "own-a", "world")


def one(cfg: tuple[str, int, str, str, int]) -> dict[str, Any]:
    from agents import behaviour
    from agents.learning import LearningController, LearningParams
    from agents.loop import build_loop

    env, delay, init, model, steps = cfg
    c = LearningController("homeokinesis", LearningParams(ctrl_delay=delay, ctrl_init=init, ctrl_model=model))
    R = len(SEEDS)
    loop = build_loop(env, c, ["passive"] * R, ["backprop"] * R, SEEDS)
    t0 = time.perf_counter()
    tr = loop.run(steps)
    w = loop.world
    m = behaviour.measure(tr, c.record(), arena_size=getattr(w, "arena_size", None),
                          contacts=getattr(w, "contacts", None))  # fmt: skip
    act = m["regime"] == "active"

    def med(key: str) -> float | None:
        v = m[key][np.isfinite(m[key])]
        return float(np.median(v)) if v.size else None

    return {"env": env, "delay": delay, "init": init, "model": model, "active": float(act.mean()),
            "active_det": float((act & (m["det"] > 0.5)).mean()), "det": med("det"), "ac": med("autocorr"),
            "absy": med("mean_abs_y"), "cov": med("coverage"), "contacts": med("contacts"),
            "lg": med("loop_gain"), "cg": med("c_gain"), "wall": time.perf_counter() - t0}  # fmt: skip


if __name__ == "__main__":
    envs, steps, out = sys.argv[1].split(","), int(sys.argv[2]), sys.argv[3]
    cfgs = [(e, d, i, mo, steps) for e in envs for d in DELAYS for i in INITS for mo in MODELS]
    with Pool(2) as pool, open(out, "a") as fh:
        for row in pool.imap_unordered(one, cfgs):
            fh.write(json.dumps(row) + "\n")
            fh.flush()
