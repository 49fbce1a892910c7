"""Watch the sensorimotor loop learn, live in the Rerun viewer: ``python scripts/live_rerun.py``.

One replica (FARLIMIT strategy, BACKMODEL learner, Turni controller) on Turni-v0, the pymunk robot: the
model's det, the speeds, the shift and the strategy's activity as time series, the robot in its arena,
sent to the viewer every ``--chunk`` steps. Without a display (or with ``--save FILE.rrd``) the
recording is saved instead; read it back with ``agents.rerun_log.read_scalars(path)`` or open it with
``rerun FILE.rrd``.
"""

import argparse

from agents.controllers import turni
from agents.loop import build_loop
from agents.rerun_log import RerunLog

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--steps", type=int, default=5000)
parser.add_argument("--chunk", type=int, default=100, help="steps per update of the viewer")
parser.add_argument("--save", metavar="FILE.rrd", default=None, help="save instead of spawning a viewer")
args = parser.parse_args()

loop = build_loop("Turni-v0", turni(), ["farlimit"], ["backmodel"], [0])
log = RerunLog("save" if args.save else "spawn", args.save, world=True, arena_size=loop.world.arena_size)
done = 0
while done < args.steps:
    n = min(args.chunk, args.steps - done)
    trace = loop.run(n)
    log.log_trace(trace, start=done)
    done += n
log.close()
print(f"{done} steps logged" + (f" to {log.path}" if log.path is not None else " to the viewer"))
