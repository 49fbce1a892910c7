"""The thesis's strategies side by side (Fig. 6.3): ``python scripts/compare_strategies.py``.

One batched loop on TurniLinear-v0 runs every strategy/learner pair over ``--seeds`` seeds with the
Turni controller (rotation in place, §6.2.1); printed: the mean det W over the second half of the run
(1 = the world A = I learnt, 0 = degenerate) and the fraction of steps the virtual value drove the robot.
``turni compare`` is the full tool (tables, traces, figures, resumable).
"""

import argparse

import numpy as np

from agents.controllers import turni
from agents.loop import build_loop
from agents.summary import summarize

PAIRS = [("passive", "backprop"), ("passive", "backmodel"), ("middle", "backmodel"),
         ("farlimit", "backmodel"), ("faradapt", "backmodel")]  # fmt: skip

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--seeds", type=int, default=5)
parser.add_argument("--steps", type=int, default=20_000)
args = parser.parse_args()

seeds = list(range(args.seeds))
strategies = [s for s, _ in PAIRS for _ in seeds]
learners = [lr for _, lr in PAIRS for _ in seeds]
loop = build_loop("TurniLinear-v0", turni(), strategies, learners, seeds * len(PAIRS))
summary = summarize(loop.run(args.steps))
print(f"{'strategy/learner':22s} {'det W':>8s} {'active':>7s}   ({args.seeds} seeds, {args.steps} steps)")
for k, (strategy, learner) in enumerate(PAIRS):
    rows = slice(k * len(seeds), (k + 1) * len(seeds))
    det, active = np.mean(summary.det_mean[rows]), np.mean(summary.active_fraction[rows])
    print(f"{strategy + '/' + learner:22s} {det:8.3f} {active:7.3f}")
