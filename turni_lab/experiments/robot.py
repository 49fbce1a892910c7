"""Fig. 6.1's robot: world-model quality against behaviour kept on TurniIR-v0 (``--chapter robot``).

The loop of §6.1 on the robot with motor dynamics and eight IR sensors: a Braitenberg wanderer
(agents.controllers.BraitenbergController) drives; the world model ``x_{t+1} = psi(y_t, x_t)`` (an MLP
12-``HIDDEN``-10, ``model_inputs = action+obs``, learning rule BACKMODEL for every method, so only the
data differ) learns online; a strategy may replace the controller's command by the virtual controller
value. Methods, the same steps and seeds for each:

* the thesis's strategies: passive, middle, far, farlimit, faradapt (StrategyParams defaults);
* ``random-uniform``: commands uniform in [-1, 1]^2; ``random-gauss``: ``clip(N(0, 1))`` (PPO's
  initial policy); both replace the controller on every step.

* with ``sb3=True`` (``turni figures --chapter robot --sb3``): ``ppo-shift`` and ``ppo-error``, PPO
  (SB3, MlpPolicy, 1 torch thread) on the backward-modelling curiosity reward alone, ``|v|`` or the
  error E of the same world model (agents.rl.wrappers, ``inputs = action+obs``); the policy replaces
  the controller on every step; the env is reset every 1000 steps (its episode limit).

Measures per seed, at the end of the run:

* held-out MSE: the model's mean squared error over the 10 sensor values on the seed's probe set
  (:func:`probe_set`), overall and on its near-obstacle and open halves;
* behaviour kept: the fraction of steps whose executed command is the controller's own (not active;
  0 for the random methods), the distance travelled without contact (m per 1000 steps: the
  Braitenberg task measure) and wall contacts (contact onsets) per 1000 steps;
* coverage: the fraction of the ``GRID x GRID`` cells of the command square [-1, 1]^2 that the
  executed commands visited at least once (where the model saw data; the probes are uniform over it).

Results go to ``OUT/runs/results.jsonl`` per method as they finish (resumable); ``OUT/report.md`` holds
the table and the Pareto figure ``OUT/figures/pareto.png``.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from agents.storage import write_text

METHODS = ("passive", "middle", "far", "farlimit", "faradapt", "random-uniform", "random-gauss")
RANDOM = ("random-uniform", "random-gauss")
PPO = ("ppo-shift", "ppo-error")  # with ``sb3``: PPO on the intrinsic reward alone (the rl extra)
PPO_N_STEPS = 512  # rollout length (as experiments.rl_compare)
PPO_MAX_SEEDS = 3  # PPO runs the first seeds only (each seed ~1-3 min on a shared 2-core machine)
HIDDEN = 8  # hidden units of the world model (fixed before any run, not tuned)
LEARNER = "backmodel"
ENV = "TurniIR-v0"
N_PROBE = 1000  # probes per seed (half near an obstacle, half in the open)
NEAR_MIN = 0.002  # m: closest start gap between the rim and a wall/obstacle for "near" probes
GRID = 10  # coverage: the command square [-1, 1]^2 in GRID x GRID cells


class ProbeSet(NamedTuple):
    """Held-out transitions: model inputs ``u = (y_t, x_t)`` (N, 12), true ``x_{t+1}`` (N, 10) and
    whether the start pose is near a wall or obstacle (N,) bool."""

    u: np.ndarray
    x_next: np.ndarray
    near: np.ndarray


def probe_set(seed: int, n: int = N_PROBE, **env_kwargs: Any) -> ProbeSet:
    """The probe set of ``seed``: ``n`` transitions of TurniIR-v0 without sensor noise (the true values).

    Each probe: a start pose drawn uniformly in the arena's free space, in two strata of ``n / 2``:
    *near* (the rim between ``NEAR_MIN`` and ``ir_range`` from the nearest wall or obstacle, so some IR
    sensor may see it) and *open* (farther); a uniform heading; from rest, one warm-up step with a
    uniform command ``y_{t-1}`` (the wheels are moving, as in a run) gives ``x_t``; then a uniform
    command ``y_t`` gives ``x_{t+1}``. Generator ``SeedSequence((seed, 3))``: independent of the run's
    env noise (``seed``) and model init (``(seed, 1)``).
    """
    from turni_env import TurniIREnv
    from turni_env.arenas import clearance
    from turni_env.turni import BODY_RADIUS

    if not isinstance(n, int) or n < 2:
        raise ValueError(f"n must be an integer >= 2, got {n!r}")
    env = TurniIREnv(**{**env_kwargs, "sigma": 0.0, "ir_sigma": 0.0})
    p, geometry = env.params, env._geometry
    rng = np.random.default_rng([int(seed), 3])
    half = p.arena_size / 2 - BODY_RADIUS - NEAR_MIN
    U = np.empty((n, 12))
    X = np.empty((n, 10))
    near = np.zeros(n, bool)
    for i in range(n):
        want_near = i < n // 2
        for _ in range(100000):
            x, y = rng.uniform(-half, half, 2)
            gap = clearance(geometry, p.arena_size, x, y) - BODY_RADIUS
            if gap >= NEAR_MIN and (gap < p.ir_range) == want_near:
                break
        else:  # pragma: no cover - only for arenas without free space of one kind
            raise ValueError(f"no {'near' if want_near else 'open'} start pose found in arena {p.arena!r}")
        env.reset(seed=0, options={"pose": (x, y, rng.uniform(-math.pi, math.pi))})
        x_t, *_ = env.step(rng.uniform(-1, 1, 2).astype(np.float32))
        y_t = rng.uniform(-1, 1, 2)
        x_next, *_ = env.step(y_t.astype(np.float32))
        U[i, :2], U[i, 2:] = y_t, x_t
        X[i] = x_next
        near[i] = want_near
    return ProbeSet(U, X, near)


class RandomController:
    """Random commands, one Generator per replica (``SeedSequence((seed, 2))``): ``uniform`` in
    [-1, 1]^2, or ``gauss``: clip(N(0, 1)) per wheel."""

    def __init__(self, seeds: list[int], gauss: bool) -> None:
        self.rngs = [np.random.default_rng([int(s), 2]) for s in seeds]
        self.gauss = gauss
        self.name = "random-gauss" if gauss else "random-uniform"

    def __call__(self, t: int, obs: np.ndarray) -> np.ndarray:
        if self.gauss:
            return np.clip(np.array([rng.standard_normal(2) for rng in self.rngs]), -1.0, 1.0)
        return np.array([rng.uniform(-1.0, 1.0, 2) for rng in self.rngs])


def coverage(y: np.ndarray) -> float:
    """The fraction of the GRID x GRID cells of [-1, 1]^2 holding at least one command of y (S, 2)."""
    cells = np.clip(((np.asarray(y, dtype=np.float64) + 1.0) * (GRID / 2)).astype(int), 0, GRID - 1)
    return len(np.unique(cells[:, 0] * GRID + cells[:, 1])) / GRID**2


def behaviour(trace: Any, random: bool) -> dict[str, np.ndarray]:
    """Per replica: kept fraction, distance without contact and contact onsets (both per 1000 steps),
    command coverage."""
    S = trace.steps
    contact = np.asarray(trace.contact, bool)
    xy = np.asarray(trace.pose[:, :, :2], dtype=np.float64)
    step = np.sqrt(np.sum(np.diff(xy, axis=0) ** 2, axis=-1))  # (S - 1, R)
    free = ~contact[1:] & ~contact[:-1]
    onsets = (contact[1:] & ~contact[:-1]).sum(axis=0) + contact[0]
    kept = np.zeros(trace.replicas) if random else 1.0 - np.asarray(trace.active, bool).mean(axis=0)
    return {
        "kept": kept,
        "distance_free_per_1000": (step * free).sum(axis=0) * 1000.0 / S,
        "contacts_per_1000": onsets * 1000.0 / S,
        "coverage": np.array([coverage(trace.y[:, r]) for r in range(trace.replicas)]),
    }


def held_out(model: Any, probes: list[ProbeSet]) -> dict[str, np.ndarray]:
    """Per replica r: the model's MSE on ``probes[r]``, overall, near and open."""
    U = np.stack([p.u for p in probes])  # (R, N, 12)
    err = (model.predict(U) - np.stack([p.x_next for p in probes])) ** 2  # (R, N, 10)
    per = err.mean(axis=2)  # (R, N)
    near = np.stack([p.near for p in probes])
    return {
        "mse": per.mean(axis=1),
        "mse_near": np.array([per[r, near[r]].mean() for r in range(len(probes))]),
        "mse_open": np.array([per[r, ~near[r]].mean() for r in range(len(probes))]),
    }


def run_method(task: dict[str, Any]) -> list[dict[str, Any]]:
    """One method over ``task['seeds']`` in one batched loop; one result row per seed."""
    from agents.controllers import make_controller
    from agents.loop import build_loop
    from agents.params import ModelParams

    method, seeds, steps = task["method"], list(task["seeds"]), int(task["steps"])
    random = method in RANDOM
    controller = (
        RandomController(seeds, method == "random-gauss") if random else make_controller("braitenberg")
    )
    strategy = "passive" if random else method
    mp = ModelParams(hidden=int(task["hidden"]), model_inputs="action+obs")
    loop = build_loop(
        ENV, controller, [strategy] * len(seeds), [LEARNER] * len(seeds), seeds, model_params=mp
    )
    trace = loop.run(steps)
    probes = [probe_set(s, int(task["n_probe"])) for s in seeds]
    quality = held_out(loop.model, probes)
    kept = behaviour(trace, random)
    half = steps // 2
    rows = []
    for r, seed in enumerate(seeds):
        row = {"seed": seed, "det_end": float(np.mean(trace.det[half:, r])),
               "online_error": float(np.nanmean(trace.error[half:, r])),
               "finite": bool(loop.model.finite()[r])}  # fmt: skip
        row.update({k: float(v[r]) for k, v in {**quality, **kept}.items()})
        rows.append(row)
    return rows


def run_ppo(task: dict[str, Any]) -> list[dict[str, Any]]:
    """PPO on the curiosity reward (``ppo-shift``: |v|, ``ppo-error``: E), one seed after the other."""
    from stable_baselines3 import PPO as SB3PPO
    from stable_baselines3.common.callbacks import BaseCallback

    from agents.params import WorldParams
    from agents.rl.training import TrainParams, make_vec, set_threads
    from agents.rl.world_model import WorldModelParams

    class Track(BaseCallback):
        """Pose and contact of env 0 for the first ``steps`` steps."""

        def __init__(self, track: dict[str, list], steps: int) -> None:
            super().__init__()
            self.track, self.limit = track, steps

        def _on_step(self) -> bool:
            if self.num_timesteps <= self.limit:
                info = self.locals["infos"][0]
                self.track["xy"].append((info["x"], info["y"]))
                self.track["contact"].append(bool(info["wall_contact"]))
                self.track["y"].append(np.clip(self.locals["actions"][0], -1.0, 1.0))
            return True

    set_threads(1)
    steps, rows = int(task["steps"]), []
    for seed in task["seeds"]:
        params = TrainParams(env=ENV, steps=steps, seed=int(seed), intrinsic=task["method"].split("-")[1],
                             task_reward=False, progress=False)  # fmt: skip
        mp = WorldModelParams(rule=LEARNER, inputs="action+obs", hidden=int(task["hidden"]))
        vec = make_vec(params, WorldParams().env_kwargs(), mp)
        track: dict[str, list] = {"xy": [], "contact": [], "y": []}
        agent = SB3PPO("MlpPolicy", vec, n_steps=PPO_N_STEPS, batch_size=64, seed=int(seed), device="cpu",
                       verbose=0)  # fmt: skip
        agent.learn(total_timesteps=steps, callback=Track(track, steps))
        net = vec.envs[0].get_wrapper_attr("world_model").net
        vec.close()
        probe = probe_set(int(seed), int(task["n_probe"]))
        pred = np.array([net.forward(u[None])[0] for u in probe.u])
        per = ((pred - probe.x_next) ** 2).mean(axis=1)
        xy, contact = np.array(track["xy"]), np.array(track["contact"])
        step = np.sqrt(np.sum(np.diff(xy, axis=0) ** 2, axis=-1))
        step[step > 0.05] = 0.0  # an episode reset jumps to a new start pose: not travelled
        free = ~contact[1:] & ~contact[:-1]
        onsets = int((contact[1:] & ~contact[:-1]).sum() + contact[0])
        rows.append({
            "seed": int(seed), "mse": float(per.mean()), "mse_near": float(per[probe.near].mean()),
            "mse_open": float(per[~probe.near].mean()), "kept": 0.0,
            "distance_free_per_1000": float((step * free).sum() * 1000.0 / len(contact)),
            "contacts_per_1000": onsets * 1000.0 / len(contact), "det_end": float("nan"),
            "online_error": float("nan"), "finite": bool(np.isfinite(net.W).all()),
            "coverage": coverage(np.array(track["y"])),
        })  # fmt: skip
    return rows


def run_any(task: dict[str, Any]) -> list[dict[str, Any]]:
    """The runner's task function: PPO methods or the loop's."""
    return run_ppo(task) if task["method"] in PPO else run_method(task)


def plan(seeds: int, steps: int, n_probe: int, sb3: bool = False) -> list[dict[str, Any]]:
    return [
        {"experiment": "robot", "version": 2, "method": m,
         "seeds": list(range(min(seeds, PPO_MAX_SEEDS) if m in PPO else seeds)),
         "steps": steps, "hidden": HIDDEN, "n_probe": n_probe}
        for m in METHODS + (PPO if sb3 else ())
    ]  # fmt: skip


def summarise(rows: list[dict[str, Any]]) -> dict[str, dict[str, tuple[float, float]]]:
    """method -> measure -> (mean, std over seeds)."""
    out: dict[str, dict[str, tuple[float, float]]] = {}
    keys = ("mse", "mse_near", "mse_open", "kept", "distance_free_per_1000", "contacts_per_1000", "det_end",
            "coverage")  # fmt: skip
    for m in METHODS + PPO:
        sel = [r for r in rows if r["method"] == m]
        if sel:
            out[m] = {
                "seeds": (float(len(sel)), 0.0),
                "mse_median": (float(np.median([r["mse"] for r in sel])), 0.0),
            } | {k: (float(np.mean([r[k] for r in sel])), float(np.std([r[k] for r in sel]))) for k in keys}
    return out


def pareto_figure(stats: dict[str, dict[str, tuple[float, float]]], path: Path) -> Path:
    from turni_lab.experiments.plotting import new_figure, save

    fig, axes = new_figure(1, 1, width=5.0, height=3.6)
    ax = axes[0, 0]
    for m, s in stats.items():
        colour = "tab:grey" if m in RANDOM + PPO else ("tab:blue" if m == "passive" else "tab:red")
        ax.errorbar(s["kept"][0], s["mse"][0], xerr=s["kept"][1], yerr=s["mse"][1], fmt="o", color=colour,
                    capsize=2)  # fmt: skip
        ax.annotate(m, (s["kept"][0], s["mse"][0]), fontsize=7, xytext=(4, 3), textcoords="offset points")
    if "passive" in stats:
        ax.axhline(0.5 * stats["passive"]["mse"][0], color="tab:blue", ls=":", lw=0.8, label="0.5 x passive")
        ax.axvline(0.8, color="black", ls=":", lw=0.8, label="80 % kept")
    ax.set_xlabel("behaviour kept: fraction of steps with the controller's own command", fontsize=7)
    ax.set_ylabel("held-out MSE (probe set)", fontsize=7)
    ax.set_ylim(bottom=0.0)
    ax.legend(fontsize=6)
    ax.set_title(f"{ENV}: world-model quality against behaviour kept", fontsize=8)
    return save(fig, path)


TARGET = "an active strategy with held-out MSE <= 0.5 x passive, >= 80 % own steps, contacts <= 1.2 x passive"


def target_check(stats: dict[str, dict[str, tuple[float, float]]]) -> list[str]:
    """One line per active strategy: does it meet the issue's target (not tuned to it)?"""
    p = stats.get("passive")
    if p is None:
        return []
    lines = []
    for m in ("middle", "far", "farlimit", "faradapt"):
        if m not in stats:
            continue
        s = stats[m]
        ratio = s["mse"][0] / p["mse"][0]
        contacts_ok = s["contacts_per_1000"][0] <= 1.2 * p["contacts_per_1000"][0] + 1e-12
        ok = ratio <= 0.5 and s["kept"][0] >= 0.8 and contacts_ok
        lines.append(
            f"- {m}: MSE {ratio:.2f} x passive, {100 * s['kept'][0]:.0f} % own steps, contacts "
            f"{s['contacts_per_1000'][0]:.2f} vs passive {p['contacts_per_1000'][0]:.2f} per 1000 steps: "
            f"**{'meets' if ok else 'misses'}** the target"
        )
    return lines


def beaten(stats: dict[str, dict[str, tuple[float, float]]], steps: int) -> list[str]:
    """The comparison of the best strategy with the best random/PPO method, from the measured stats."""
    strategies = [m for m in ("passive", "middle", "far", "farlimit", "faradapt") if m in stats]
    others = [m for m in RANDOM + PPO if m in stats]
    if not strategies or not others:
        return []
    s_best = min(strategies, key=lambda m: stats[m]["mse"][0])
    o_best = min(others, key=lambda m: stats[m]["mse"][0])
    s, o, p = stats[s_best], stats[o_best], stats.get("passive", stats[s_best])
    lines = [
        f"- Best strategy: **{s_best}**, held-out MSE {s['mse'][0]:.4g}, {100 * s['kept'][0]:.0f} % own "
        "steps, "
        f"{s['distance_free_per_1000'][0]:.2f} m contact-free per 1000 steps. Best random/PPO method: "
        f"**{o_best}**, {o['mse'][0]:.4g} ({o['mse'][0] / s['mse'][0]:.2f} x the best strategy's), 0 % own "
        f"steps, {o['distance_free_per_1000'][0]:.2f} m contact-free per 1000 steps and "
        f"{o['contacts_per_1000'][0]:.1f} contacts per 1000 steps (passive {p['contacts_per_1000'][0]:.1f}).",
    ]
    for m in others:
        if stats[m]["mse"][0] < s["mse"][0]:
            lines.append(f"- {m} beats every strategy on held-out MSE ({stats[m]['mse'][0]:.4g}).")
    lines += [
        f"- Coverage: the probe commands are uniform over [-1, 1]^2. The executed commands of {o_best} "
        f"visited {100 * o['coverage'][0]:.0f} % of the {GRID}x{GRID} cells of that square, those of "
        f"{s_best} {100 * s['coverage'][0]:.0f} % and passive's {100 * p['coverage'][0]:.0f} %. Reaching a "
        f"cell is not enough: {s_best}'s off-controller commands are {100 * (1 - s['kept'][0]):.0f} % of "
        "its steps, so its model is trained mostly on the controller's band (cruise ± avoidance turns); "
        "random actions and PPO spread all their steps "
        "over the square the probes sample. (That the online model, with weight damping, forgets what "
        "rare visits taught it is a hypothesis this run does not test.)",
    ]
    if "random-gauss" in stats:
        for m in (m for m in PPO if m in stats):
            ratio = stats[m]["mse"][0] / stats["random-gauss"]["mse"][0]
            lines.append(
                f"- {m}: {ratio:.2f} x random-gauss's MSE; PPO's policy starts as clip(N(0, 1)) actions "
                f"(random-gauss) and gets {steps // PPO_N_STEPS} updates in {steps} steps."
            )
    if p["contacts_per_1000"][0] == 0.0:
        lines.append(
            "- The Braitenberg wanderer alone never touched anything (0 contacts), so the contact target "
            "(<= 1.2 x passive) asks an active strategy for zero contacts: a single bump misses it."
        )
    return lines


def write_report(out: Path, stats: dict[str, dict[str, tuple[float, float]]], seeds: int, steps: int,
                 n_probe: int, figure: Path, wall: float, quick: bool) -> Path:  # fmt: skip
    def cell(m: str, k: str, d: int = 4) -> str:
        mean, std = stats[m][k]
        return f"{mean:.{d}g} ± {std:.2g}"

    lines = [
        f"# Fig. 6.1's robot: world-model quality against behaviour kept ({ENV})",
        "",
        f"{seeds} seeds x {steps} steps per method{' (quick smoke run)' if quick else ''}; Braitenberg "
        f"controller; world model (y_t, x_t) -> x_(t+1), MLP 12-{HIDDEN}-10, {LEARNER} for every method; "
        f"held-out MSE on {n_probe} noise-free probes per seed (half near a wall or pillar, half open), "
        f"mean over the 10 sensor values. Mean ± std over seeds. Wall time of this invocation {wall:.0f} s "
        "(finished methods are reused from OUT/runs).",
        "",
        "| method | seeds | held-out MSE | median | near | open | kept | free distance m/1000 steps "
        "| contacts/1000 steps | command coverage | motor det |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for m in stats:
        lines.append(
            f"| {m} | {int(stats[m]['seeds'][0])} | {cell(m, 'mse')} | {stats[m]['mse_median'][0]:.4g} "
            f"| {cell(m, 'mse_near')} "
            f"| {cell(m, 'mse_open')} "
            f"| {cell(m, 'kept', 3)} "
            f"| {cell(m, 'distance_free_per_1000', 3)} | {cell(m, 'contacts_per_1000', 3)} "
            f"| {cell(m, 'coverage', 3)} | {cell(m, 'det_end', 3)} |"
        )
    lines += ["", f"![Pareto: held-out MSE against behaviour kept]({figure.relative_to(out)})", "",
              f"Target ({TARGET}), measured:", ""] + target_check(stats)  # fmt: skip
    lines += ["", "## Where random actions or PPO beat the thesis's strategies, and why", ""]
    lines += beaten(stats, steps)
    path = out / "report.md"
    write_text(path, "\n".join(lines) + "\n")  # atomically
    return path


def main(out_dir: Path, quick: bool = False, seeds: int = 10, backend: str = "process",
         workers: int | None = None, sb3: bool = False, **_: Any) -> Path:  # fmt: skip
    """Run every method (resumably), draw the Pareto figure and write ``out_dir/report.md``.

    sb3: also PPO on the shift and on the error reward (the rl extra)."""
    import time

    from turni_lab.experiments.runner import run_tasks

    os.environ.setdefault("MPLBACKEND", "Agg")
    out = Path(out_dir)
    steps, seeds, n_probe = (1000, min(seeds, 2), 200) if quick else (5000, min(seeds, 10), N_PROBE)
    start = time.perf_counter()
    rows = run_tasks(run_any, plan(seeds, steps, n_probe, sb3), out / "runs", backend=backend,
                     workers=workers, desc="robot methods")  # fmt: skip
    wall = time.perf_counter() - start
    stats = summarise(rows)
    figure = pareto_figure(stats, out / "figures" / "pareto.png")
    return write_report(out, stats, seeds, steps, n_probe, figure, wall, quick)
