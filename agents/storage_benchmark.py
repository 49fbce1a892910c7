"""``turni bench`` section "files": what keeping results safe costs, each beside its peer in the same run.

- traces: one compare pair's trace file (25 seeds x 20,000 steps, float32, :func:`agents.compare.save_traces`
  fields) written as it is stored (uncompressed, atomic) and, as the peer, deflate-compressed — the
  choice of issue 12 item 12 rests on this ratio and on the size ratio;
- chunks: ``turni run``'s chunked loop (chunks of 20,000 steps, so Ctrl-C/SIGTERM can stop between
  them and keep a consistent state) against one ``loop.run`` call of the same steps (bit-identical);
- atomic: a summary.json written atomically (temporary file, fsync, rename) against a plain write.
``quick`` uses 2,000 steps.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

SECTION = "files"


def _best(fn, repeats: int = 3) -> float:  # noqa: ANN001
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


def run(quick: bool = False) -> dict[str, float]:
    from agents.controllers import turni
    from agents.loop import build_loop
    from agents.storage import dumps_strict, savez, write_json
    from agents.types import Trace

    steps, seeds = (2_000, 25) if quick else (20_000, 25)
    loop = build_loop(
        "TurniLinear-v0", turni(), ["farlimit"] * seeds, ["backmodel"] * seeds, list(range(seeds))
    )
    trace = loop.run(steps)
    arrays = {
        k: getattr(trace, k) for k in ("det", "forward", "turn", "shift_norm", "active", "threshold", "error")
    }
    out: dict[str, float] = {}
    with tempfile.TemporaryDirectory() as tmp:
        plain, packed = Path(tmp) / "plain.npz", Path(tmp) / "packed.npz"
        t_plain = _best(lambda: savez(plain, compress=False, **arrays))
        t_packed = _best(lambda: savez(packed, compress=True, **arrays))
        size = f"{seeds}seeds_x_{steps}steps"
        out[f"files/traces/{size}/stored_MB"] = plain.stat().st_size / 1e6
        out[f"files/traces/{size}/compressed_MB"] = packed.stat().st_size / 1e6
        out[f"files/traces/{size}/stored_write_s"] = t_plain
        out[f"files/traces/{size}/compressed_write_s"] = t_packed
        out["files/ratio/traces_compressed_over_stored_time"] = t_packed / t_plain
        out["files/ratio/traces_compressed_over_stored_size"] = packed.stat().st_size / plain.stat().st_size
        doc = {"runs": [{"det_mean": float(i), "x": float("nan")} for i in range(200)]}
        target = Path(tmp) / "summary.json"
        t_atomic = _best(lambda: write_json(target, doc), 10)
        t_direct = _best(lambda: target.write_text(dumps_strict(doc, indent=1) + "\n"), 10)
        out["files/summary_json/atomic_write_ms"] = 1e3 * t_atomic
        out["files/ratio/atomic_over_plain_write"] = t_atomic / t_direct

    run_steps, chunk = (20_000, 2_000) if quick else (200_000, 20_000)

    def fresh():  # noqa: ANN202
        return build_loop("TurniLinear-v0", turni(), ["farlimit"], ["backmodel"], [0])

    fresh().run(1_000)  # compile outside the timings
    t_single = _best(lambda: fresh().run(run_steps))

    def chunked() -> None:
        lp = fresh()
        tr = Trace.empty(run_steps, 1)
        for offset in range(0, run_steps, chunk):
            lp.run(min(chunk, run_steps - offset), trace=tr, offset=offset)

    t_chunked = _best(chunked)
    out[f"files/run/{run_steps}steps/single_s"] = t_single
    out[f"files/run/{run_steps}steps/chunks_of_{chunk}_s"] = t_chunked
    out["files/ratio/run_chunked_over_single"] = t_chunked / t_single
    return out
