"""Bodies beyond ours: the loop of chapter 6 on Gymnasium's continuous-control bodies (issue 18).

``turni figures --chapter bodies --out DIR`` runs it; ``DIR/report.md`` is what ``docs/report/bodies.md``
copies. Bodies: Pendulum-v1 (1 motor, 3 sensors), MountainCarContinuous-v0 (1, 2) and, with the
``mujoco`` extra, Reacher-v5 (2, 10), Swimmer-v5 (2, 8), HalfCheetah-v5 (6, 17). On each: the thesis's
five strategy/learner pairs with the ``(y, x) -> x`` MLP world model (§6.1, ``model_inputs =
'action+obs'``, ``HIDDEN`` tanh units), the Turni controller's n-motor form (alternating signs) as the
restricted controller, ``STEPS`` steps, seeds 0..9. Episodes end as the env's registration says
(``TimeLimit``); the replica is reset and the model keeps learning (agents.world).

Sensors: each body runs twice, with the env's raw observations (``raw``) and with every sensor divided
by its standard deviation under uniformly random actions (``scaled``; :func:`sensor_scale`: 1,000 steps
on calibration seed ``CALIBRATION_SEED``, not a reporting seed), through Gymnasium's own
``TransformObservation`` wrapper. The model's learning rate (chapter 6's eta = 0.1) is stable for inputs of
order 1; raw MuJoCo velocities are of order 10.

Measures over the second half of each run, per seed: det (on these bodies the product of the motor
Jacobian's singular values, docs/interpretation/loop.md "det for n motors"; reported as log10), the
model's one-step prediction error E = |x_{t+1} - x_hat|^2, beside the trivial baselines "predict zero"
(|x_{t+1}|^2) and "no change" (|x_{t+1} - x_t|^2) and an offline least-squares fit of x_{t+1} on
(y_t, x_t, 1) over the same run's pairs (fit on the first half, scored on the second), and the active
fraction. Nothing was tuned on these bodies: the model and strategy parameters are chapter 6's defaults
(with ``HIDDEN`` hidden units); no claim of a benefit is made, the numbers are what they are.

One configuration (body x pair) is one task over all seeds on the resumable sweep runner
(``runs/results.jsonl``; rerunning the command redoes nothing finished).
"""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Any

import numpy as np

BODIES: tuple[str, ...] = (
    "Pendulum-v1",
    "MountainCarContinuous-v0",
    "Reacher-v5",
    "Swimmer-v5",
    "HalfCheetah-v5",
)
MUJOCO = ("Reacher-v5", "Swimmer-v5", "HalfCheetah-v5")
PAIRS: tuple[str, ...] = (
    "passive/backprop", "middle/backmodel", "far/backmodel", "farlimit/backmodel", "faradapt/backmodel",
)  # fmt: skip
HIDDEN = 10  # MLP hidden units (chapter 6's Turni-v0 option; not tuned here)
STEPS = 4000
BLOCK = 50  # trace files: block means of log10 det and E
CONTROLLER = "turni"  # y_i = (-1)^i sin(omega t): the thesis's Turni controller on n motors
SENSORS = ("raw", "scaled")
CALIBRATION_SEED = 1000  # the random-action rollout that sets the sensor scales (reporting seeds: 0..)
CALIBRATION_STEPS = 1000


def sensor_scale(body: str, steps: int = CALIBRATION_STEPS, seed: int = CALIBRATION_SEED) -> np.ndarray:
    """(m,) each sensor's standard deviation over ``steps`` steps of uniformly random actions (floor 1e-6),
    episodes reset as they end."""
    import gymnasium as gym

    env = gym.make(body)
    env.action_space.seed(seed)
    obs, _ = env.reset(seed=seed)
    seen = []
    for _ in range(steps):
        obs, _, terminated, truncated, _ = env.step(env.action_space.sample())
        seen.append(obs)
        if terminated or truncated:
            obs, _ = env.reset()
    env.close()
    return np.maximum(np.asarray(seen, dtype=np.float64).std(axis=0), 1e-6)


def scaled_body(body: str, scale: np.ndarray) -> Any:
    """An env factory: ``body`` with observations divided by ``scale`` (gymnasium's TransformObservation)."""
    import gymnasium as gym

    def make() -> Any:
        env = gym.make(body)
        space = env.observation_space
        low, high = space.low / scale, space.high / scale  # type: ignore[attr-defined]
        new = gym.spaces.Box(low.astype(np.float32), high.astype(np.float32), dtype=np.float32)
        return gym.wrappers.TransformObservation(env, lambda o: (o / scale).astype(np.float32), new)

    return make


def task(
    body: str, pair: str, seeds: int, steps: int, sensors: str = "scaled", first_seed: int = 0
) -> dict[str, Any]:
    """The JSON-able task of one body, sensor scaling and strategy/learner pair."""
    strategy, learner = pair.split("/")
    return {"body": body, "sensors": sensors, "strategy": strategy, "learner": learner, "seeds": int(seeds),
            "first_seed": int(first_seed), "steps": int(steps), "hidden": HIDDEN,
            "controller": CONTROLLER, "label": f"{body} {sensors} {pair}"}  # fmt: skip


def offline_fit_error(sensors: np.ndarray, y: np.ndarray, x0: np.ndarray, done: np.ndarray) -> np.ndarray:
    """(R,) mean second-half error of a least-squares fit of x_{t+1} on (y_t, x_t, 1) fitted on the first
    half of each replica's pairs; pairs whose x_t is an episode's reset (unknown here) are left out."""
    S, R, m = sensors.shape
    out = np.full(R, np.nan)
    for r in range(R):
        x_next = sensors[:, r].astype(np.float64)
        x_now = np.concatenate((x0[r : r + 1], x_next[:-1]))
        ok = np.ones(S, bool)
        ok[1:] &= ~done[:-1, r]
        ok &= np.isfinite(x_next).all(1) & np.isfinite(x_now).all(1)
        U = np.concatenate((y[:, r].astype(np.float64), x_now, np.ones((S, 1))), axis=1)
        first, second = ok.copy(), ok.copy()
        first[S // 2 :] = False
        second[: S // 2] = False
        if first.sum() <= U.shape[1] or not second.any():
            continue
        coef, *_ = np.linalg.lstsq(U[first], x_next[first], rcond=None)
        out[r] = float(((x_next[second] - U[second] @ coef) ** 2).sum(1).mean())
    return out


def run_config(task: dict[str, Any]) -> list[dict[str, Any]]:
    """Run one configuration over its seeds; write its block traces; one row per seed."""
    import warnings

    from agents.loop import build_loop
    from agents.params import ModelParams
    from agents.summary import summarize

    seeds = list(range(task["first_seed"], task["first_seed"] + task["seeds"]))
    mp = ModelParams(hidden=int(task["hidden"]), model_inputs="action+obs")
    with warnings.catch_warnings():  # MuJoCo's HalfCheetah: a deprecation notice of its XML
        warnings.simplefilter("ignore")
        body = (
            task["body"]
            if task["sensors"] == "raw"
            else scaled_body(task["body"], sensor_scale(task["body"]))
        )
        loop = build_loop(body, task["controller"], task["strategy"], task["learner"], seeds,
                          model_params=mp)  # fmt: skip
    loop.record_sensors = True  # x_{t+1} for the baselines
    x0 = loop.obs.copy()
    S = int(task["steps"])
    trace = loop.run(S)
    summary = summarize(trace, loop.model.finite())
    assert trace.sensors is not None and trace.done is not None, "a Gym body records sensors and episodes"
    half = slice(S // 2, S)
    x_next = trace.sensors.astype(np.float64)
    x_now = np.concatenate((x0[None], x_next[:-1]))
    after_reset = np.zeros_like(trace.done)
    after_reset[1:] = trace.done[:-1]
    zero = (x_next[half] ** 2).sum(2).mean(0)
    change = np.where(after_reset[half], np.nan, ((x_next - x_now)[half] ** 2).sum(2))
    no_change = np.nanmean(change, axis=0)
    fit = offline_fit_error(trace.sensors, trace.y, x0, trace.done)
    with np.errstate(divide="ignore", invalid="ignore"):
        log_det = np.log10(np.abs(trace.det.astype(np.float64)))
    _save(task, log_det, trace.error, seeds)
    rows = []
    for r, seed in enumerate(seeds):
        rows.append({
            "seed": seed, "motors": loop.n_motors, "sensors": loop.world.n_obs,
            "log10_det": float(np.mean(log_det[half, r])) if not summary.diverged[r] else float("nan"),
            "error": float(summary.error_mean[r]), "zero": float(zero[r]), "no_change": float(no_change[r]),
            "offline_fit": float(fit[r]), "active_fraction": float(summary.active_fraction[r]),
            "episodes": int(trace.done[:, r].sum()), "diverged": bool(summary.diverged[r]),
        })  # fmt: skip
    getattr(loop.world, "close", lambda: None)()
    return rows


def trace_path(traces: Path, task: dict[str, Any]) -> Path:
    return traces / f"{task['label'].replace('/', '_').replace(' ', '_')}.npz"


def _save(task: dict[str, Any], log_det: np.ndarray, error: np.ndarray, seeds: list[int]) -> None:
    from agents.storage import savez

    n = log_det.shape[0] // BLOCK
    with np.errstate(invalid="ignore"):
        blocks = {k: np.asarray(a[: n * BLOCK], np.float64).reshape(n, BLOCK, -1).mean(1)
                  for k, a in (("log10_det", log_det), ("error", error))}  # fmt: skip
    path = trace_path(Path(task["traces"]), task)
    path.parent.mkdir(parents=True, exist_ok=True)
    savez(path, compress=False, seeds=np.array(seeds), block=np.array(BLOCK),
          **blocks)  # fmt: skip


def mujoco_missing() -> str | None:
    try:
        import imageio  # noqa: F401
        import mujoco  # noqa: F401
    except ImportError as err:
        return f"{err} (pip install 'turni-loop[mujoco]')"
    return None


def figure(tasks: list[dict[str, Any]], bodies: list[str], out: Path) -> Path:
    """Per body (scaled sensors): the median over seeds of log10 det over time, one line per pair."""
    from turni_lab.experiments.plotting import new_figure, save

    fig, axes = new_figure(1, len(bodies), width=3.0, height=2.6)
    for ax, body in zip(axes[0], bodies, strict=True):
        for t in tasks:
            if t["body"] != body or t["sensors"] != "scaled" or not trace_path(Path(t["traces"]), t).exists():
                continue
            with np.load(trace_path(Path(t["traces"]), t)) as data:
                d, block = data["log10_det"], int(data["block"])
            with np.errstate(invalid="ignore"):
                ax.plot((np.arange(d.shape[0]) + 0.5) * block, np.nanmedian(d, axis=1), linewidth=0.9,
                        label=f"{t['strategy']}/{t['learner']}")  # fmt: skip
        ax.set_title(body, fontsize=8)
        ax.set_xlabel("step", fontsize=7)
        ax.set_ylabel("log10 det (median over seeds)", fontsize=7)
        ax.tick_params(labelsize=6)
        ax.legend(fontsize=5)
    return save(fig, out / "figures" / "bodies_det.png", "the model's motor-Jacobian volume over time")


def _cell(values: list[float], digits: int = 3) -> str:
    v = np.array(values, dtype=float)
    v = v[np.isfinite(v)]
    return f"{v.mean():.{digits}g} ± {v.std():.2g}" if v.size else "n/a"


def write_report(out: Path, tasks: list[dict[str, Any]], rows: dict[str, list[dict[str, Any]]],
                 bodies: list[str], skipped: str | None, fig: Path, seeds: int, steps: int, quick: bool,
                 wall: float) -> Path:  # fmt: skip
    from agents.storage import write_text
    from turni_lab.experiments.runner import task_key

    first = tasks[0]["first_seed"] if tasks else 0
    lines = [
        "# Bodies beyond ours: the loop on Gymnasium's continuous-control envs"
        + (" (QUICK smoke run)" if quick else ""),
        "",
        f"{seeds} seeds per configuration (seeds {first}..{first + seeds - 1}), {steps} steps, the "
        f"`(y, x) -> x` MLP world model ({HIDDEN} tanh hidden units, chapter 6's learning defaults), "
        f"controller `{CONTROLLER}` on n motors (y_i = (-1)^i sin(0.1 t)); wall time {wall:.0f} s. "
        "Second-half means ± std over seeds. Nothing was tuned on these bodies (no parameter was "
        "chosen on any seed here); "
        f"the sensor scales come from a random-action rollout on seed {CALIBRATION_SEED}.",
        "",
        "det: on every body here the sensors outnumber the motors, so det is the product of the motor "
        'Jacobian\'s singular values (>= 0, no sign; docs/interpretation/loop.md "det for n motors"), shown '
        "as log10. Model error E = |x_{t+1} - x_hat|^2 (summed over sensors) beside the trivial baselines "
        "(predict zero: |x_{t+1}|^2; no change: |x_{t+1} - x_t|^2) and an offline least-squares fit of "
        "x_{t+1} on (y_t, x_t, 1), fitted on the first half of the same run's pairs and scored on the "
        "second. `episodes`: episode ends per seed (the env's TimeLimit; the replica resets, the model "
        "keeps learning).",
        "",
    ]
    if skipped:
        lines += [f"Not run: {', '.join(MUJOCO)} ({skipped}).", ""]
    lines += [
        "| body (motors, sensors) | sensors | pair | log10 det | model E | zero | no change | offline fit "
        "| active | episodes | diverged |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]  # fmt: skip
    for t in tasks:
        rs = rows.get(task_key(t), [])
        if not rs:
            continue
        col = {k: [r[k] for r in rs] for k in rs[0]}
        lines.append(
            f"| {t['body']} ({rs[0]['motors']}, {rs[0]['sensors']}) | {t['sensors']} | "
            f"{t['strategy']}/{t['learner']} | "
            f"{_cell(col['log10_det'])} | {_cell(col['error'])} | {_cell(col['zero'])} | "
            f"{_cell(col['no_change'])} | {_cell(col['offline_fit'])} | {_cell(col['active_fraction'], 2)} | "
            f"{np.mean(col['episodes']):.0f} | {sum(col['diverged'])}/{len(rs)} |"
        )
    lines += ["", f"![log10 det over time]({fig.relative_to(out)})", ""]
    return write_text(out / "report.md", "\n".join(lines) + "\n")


def main(out_dir: Path, quick: bool = False, seeds: int = 10, backend: str = "process",
         workers: int | None = None, bodies: tuple[str, ...] = BODIES, **_: Any) -> Path:  # fmt: skip
    """Run every configuration (resumable), draw the figure, write ``out_dir/report.md``."""
    from turni_lab.experiments.runner import run_tasks

    os.environ.setdefault("MPLBACKEND", "Agg")
    out = Path(out_dir)
    seeds = min(seeds, 2) if quick else seeds
    steps = 300 if quick else STEPS
    skipped = mujoco_missing()
    chosen = [b for b in bodies if not (skipped and b in MUJOCO)]
    if quick:
        chosen = [b for b in chosen if b not in MUJOCO][:2] + [b for b in ("Reacher-v5",) if b in chosen]
    runs = out / "runs"
    tasks = [{**task(b, p, seeds, steps, sensors), "traces": str(runs / "traces")}
             for b in chosen for sensors in SENSORS for p in PAIRS]  # fmt: skip
    start = time.perf_counter()
    heavy_first = sorted(tasks, key=lambda t: t["body"] not in MUJOCO)  # the slow bodies first
    flat = run_tasks(run_config, heavy_first, runs, backend=backend, workers=workers, desc="bodies")
    wall = time.perf_counter() - start
    by_key: dict[str, list[dict[str, Any]]] = {}
    for row in flat:
        by_key.setdefault(row["task_key"], []).append(row)
    fig = figure(tasks, chosen, out)
    return write_report(out, tasks, by_key, chosen, skipped, fig, seeds, steps, quick, wall)
