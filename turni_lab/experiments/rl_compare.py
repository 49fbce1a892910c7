"""World-model quality after the same number of steps: the thesis's strategies vs PPO curiosity vs random.

Issue 6, "Backward-modelling curiosity": with the same world model (the linear 2x2 model of eq. 6.3,
learnt online by BACKMODEL with damping 0.001, the loop's defaults) and the same number of env steps,
how good is the model when the data come from

(a) the Turni controller ``y1 = -y2 = sin(omega t)`` through a strategy of §6.2.1 (PASSIVE, MIDDLE,
    FARLIMIT, FARADAPT) — the agents loop (:func:`agents.loop.build_loop`);
(b) a PPO agent whose only reward is the shift norm ``||v||`` of its transitions (§5.1);
(c) a PPO agent whose only reward is the prediction error E;
(d) uniformly random actions? And, as a control for PPO, (e) ``random-gauss``: actions ``clip(N(0, 1))``
    per component, the action distribution of PPO's *untrained* policy (mean 0, log std 0) — how much of
    PPO's result is its action distribution (large commands) rather than what it learnt.

Quality of the model, assessed at 10 evenly spaced steps over the second half of each run (mean) and at
its end — the model forgets within ~100 steps (eta 0.1, damping 0.001), so one final snapshot is
noisy: ``det`` — det(W) of eq. 6.3 (the Jacobian det, averaged
over the held-out inputs, for a nonlinear model); 1 is the true world (A = I), 0 the degenerate
``W_deg`` of eq. 6.10 — and ``heldout_mse``: the mean squared prediction error on 500 held-out
transitions of uniformly random actions (own seed), so a model that is only right on its own data
does not look good. PPO's world model is the one inside its curiosity wrapper, learnt on exactly the
transitions PPO collected (steps is a multiple of PPO's rollout length).

Paired starts: every method starts seed ``s`` from the *same* initial model, the agents loop's tabula
rasa model of that seed (``agents.loop.replica_rngs``). The sign of the initial det W splits the runs
into two groups (chapter 6's bimodality: a model that starts with det < 0 can stay in a det < 0 regime
even under random actions), so the report counts the runs that end the second half with mean det < 0
and names the seeds that start with det < 0. On Turni-v0 it also reports the fraction of steps the robot
touches a wall (from the pose: the body overlaps the wall's face): a wall stops the wheels, the linear
model cannot predict that, so shift and error are large there — what a curiosity reward can exploit.

``main(out_dir, quick, seeds, steps, envs) -> Path`` writes ``rl_compare.md`` (a report section) and
``rl_compare.json``; ``python -m experiments.rl_compare --out DIR [--quick] [--seeds N] [--steps N]
[--envs TurniLinear-v0,Turni-v0]``.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from agents.storage import write_json, write_text

METHODS = ("passive", "middle", "farlimit", "faradapt", "ppo-shift", "ppo-error", "random", "random-gauss")
ENVS = ("TurniLinear-v0", "Turni-v0")
N_HELDOUT = 500
N_CHECKPOINTS = 10  # the model is assessed at 10 evenly spaced steps over the second half of a run
PPO_N_STEPS = 512  # rollout length: several PPO updates even in the quick budget


def _env_kwargs() -> dict[str, Any]:
    from agents.params import WorldParams

    return WorldParams().env_kwargs()  # the loop's noise (white, sigma 0.05) for every method


def _model_params() -> Any:
    """The RL wrappers' world model with the loop's defaults (it extends agents.params.ModelParams)."""
    from agents.rl.world_model import WorldModelParams

    return WorldModelParams(rule="backmodel", inputs="action")


def held_out(env_id: str, seed: int = 12345, n: int = N_HELDOUT) -> tuple[np.ndarray, np.ndarray]:
    """n transitions (y_t (n, 2), x_{t+1} (n, 2)) of uniformly random actions, from their own seed."""
    import turni_env  # noqa: F401

    env = gym.make(env_id, **_env_kwargs())
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    Y = rng.uniform(-1.0, 1.0, size=(n, 2))
    X = np.empty((n, 2))
    for i in range(n):
        X[i], _, terminated, truncated, _ = env.step(Y[i].astype(np.float32))
        if terminated or truncated:
            env.reset()
    env.close()
    return Y, X


def quality(forward: Any, jacobian: Any, R: int, Y: np.ndarray, X: np.ndarray) -> dict[str, np.ndarray]:
    """Per replica: mean det of the Jacobian over the held-out inputs and the held-out MSE.

    forward, jacobian: the worldmodels Network calls for R replicas, (R, 2) -> (R, 2) / (R, 2, 2).
    """
    P = np.stack([forward(np.ascontiguousarray(np.tile(y, (R, 1)))) for y in Y], axis=1)  # (R, N, 2)
    D = np.stack([np.linalg.det(jacobian(np.ascontiguousarray(np.tile(y, (R, 1))))) for y in Y], axis=1)
    mse = np.mean(np.sum((P - X[None]) ** 2, axis=2), axis=1)
    return {"det": D.mean(axis=1), "heldout_mse": mse}


def checkpoints(steps: int, n: int = N_CHECKPOINTS) -> list[int]:
    """Step counts at which the model is assessed: n evenly spaced over the second half, the last = steps."""
    return [steps // 2 + (i + 1) * (steps - steps // 2) // n for i in range(n)]


def initial_state(seed: int) -> dict[str, Any]:
    """The learner state of the RL wrappers' world model started from the agents loop's initial model of
    ``seed`` (tabula rasa, init 0.1), so every method of the comparison starts a seed from the same W."""
    from agents.loop import replica_rngs
    from agents.model import WorldModel
    from agents.params import ModelParams
    from agents.rl.world_model import OnlineWorldModel

    loop_net = WorldModel(["backmodel"], ModelParams(), replica_rngs([seed])).groups[0][2]
    wm = OnlineWorldModel(_model_params(), 2, 2, np.random.default_rng(0))
    if wm.net.spec != loop_net.spec:  # pragma: no cover - both are the linear 2x2 model of eq. 6.3
        raise RuntimeError(f"world model specs differ: {wm.net.spec} vs {loop_net.spec}")
    state = wm.state_dict()
    state["W"] = np.array(loop_net.W, dtype=np.float64, copy=True)
    return state


def initial_det(seed: int) -> float:
    """det W of the initial model of ``seed`` (the same for every method)."""
    return float(np.linalg.det(np.asarray(initial_state(seed)["W"]).reshape(2, 2)))


def at_wall(x: np.ndarray, y: np.ndarray, arena_size: float = 1.0) -> np.ndarray:
    """Whether the Turni-v0 robot at (x, y) touches a wall: its body overlaps the wall's inner face
    (pymunk reports a contact exactly then; tested against the env's ``wall_contact``)."""
    from turni_env.turni import BODY_RADIUS

    return np.maximum(np.abs(x), np.abs(y)) > arena_size / 2 - BODY_RADIUS


def _rows(seeds: list[int], evals: list[dict[str, np.ndarray]], **extra: np.ndarray) -> list[dict]:
    """Per seed: means over the checkpoints (``det``, ``heldout_mse``) and the final values."""
    det = np.stack([e["det"] for e in evals])  # (n_checkpoints, R)
    mse = np.stack([e["heldout_mse"] for e in evals])
    return [
        {"seed": s, "det": float(det[:, r].mean()), "heldout_mse": float(mse[:, r].mean()),
         "det_final": float(det[-1, r]), "heldout_mse_final": float(mse[-1, r]),
         **{k: float(v[r]) for k, v in extra.items()}}
        for r, s in enumerate(seeds)
    ]  # fmt: skip


def run_strategy(
    env_id: str, strategy: str, seeds: list[int], steps: int, Y: np.ndarray, X: np.ndarray
) -> list[dict]:
    """(a): the Turni controller through ``strategy``, all seeds in one batched agents loop."""
    from agents.controllers import make_controller
    from agents.loop import build_loop
    from agents.params import ModelParams, WorldParams

    loop = build_loop(
        env_id, make_controller("turni"), [strategy] * len(seeds), ["backmodel"] * len(seeds), seeds,
        model_params=ModelParams(), world_params=WorldParams(),
    )  # fmt: skip
    net = loop.model.groups[0][2]
    evals, active, wall, done = [], np.zeros(len(seeds)), np.zeros(len(seeds)), 0
    for stop in checkpoints(steps):  # the first segment also runs the first half
        trace = loop.run(stop - done)
        active += np.asarray(trace.active, dtype=float).sum(axis=0)
        if trace.pose is not None:
            wall += at_wall(trace.pose[..., 0], trace.pose[..., 1]).sum(axis=0)
        done = stop
        evals.append(quality(net.forward, net.jacobian, len(seeds), Y, X))
    extra = {"active_fraction": active / steps}
    if trace.pose is not None:
        extra["wall_fraction"] = wall / steps
    return _rows(seeds, evals, **extra)


def _wm_quality(world_model: Any, Y: np.ndarray, X: np.ndarray) -> dict[str, np.ndarray]:
    return quality(world_model.net.forward, world_model.net.jacobian, 1, Y, X)


def run_ppo(env_id: str, intrinsic: str, seed: int, steps: int, Y: np.ndarray, X: np.ndarray) -> dict:
    """(b)/(c): PPO on the intrinsic reward alone; quality of the world model inside its wrapper."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback

    from agents.rl.training import TrainParams, make_vec, set_threads

    set_threads(1)
    params = TrainParams(
        env=env_id, steps=steps, seed=seed, intrinsic=intrinsic, task_reward=False, progress=False
    )
    vec = make_vec(params, _env_kwargs(), _model_params())
    at, evals, wall = set(checkpoints(steps)), [], [0]

    class Assess(BaseCallback):
        def _on_training_start(self) -> None:
            # after SB3's seeded first reset (which made a fresh model): the paired initial model
            vec.envs[0].get_wrapper_attr("world_model").load_state_dict(initial_state(seed))

        def _on_step(self) -> bool:
            if self.num_timesteps > steps:  # PPO finishes its last rollout; the model is not assessed there
                return True
            info = self.locals["infos"][0]
            if "x" in info:
                wall[0] += int(at_wall(info["x"], info["y"]))
            if self.num_timesteps in at:  # one env: num_timesteps counts the model's transitions
                evals.append(_wm_quality(vec.envs[0].get_wrapper_attr("world_model"), Y, X))
            return True

    agent = PPO("MlpPolicy", vec, n_steps=PPO_N_STEPS, batch_size=64, seed=seed, device="cpu", verbose=0)
    agent.learn(total_timesteps=steps, callback=Assess())
    vec.close()
    if len(evals) != len(at):  # pragma: no cover - every checkpoint is one env step of the single env
        raise RuntimeError(f"assessed the model at {len(evals)} of {len(at)} checkpoints")
    extra = {"wall_fraction": np.array([wall[0] / steps])} if env_id == "Turni-v0" else {}
    return _rows([seed], evals, **extra)[0]


def run_random(env_id: str, seed: int, steps: int, Y: np.ndarray, X: np.ndarray, gauss: bool = False) -> dict:
    """(d): uniformly random actions; (e) ``gauss``: clip(N(0, 1)) actions (PPO's initial policy)."""
    import turni_env  # noqa: F401
    from agents.rl.wrappers import BackwardModellingCuriosity, CuriosityParams

    env = BackwardModellingCuriosity(
        gym.make(env_id, **_env_kwargs()), CuriosityParams("none"), _model_params()
    )
    env.reset(seed=seed)
    env.world_model.load_state_dict(initial_state(seed))  # the paired initial model
    rng = np.random.default_rng([seed, 7])
    at, evals, wall = set(checkpoints(steps)), [], 0
    for t in range(1, steps + 1):
        y = np.clip(rng.standard_normal(2), -1, 1) if gauss else rng.uniform(-1, 1, size=2)
        _, _, terminated, truncated, info = env.step(y.astype(np.float32))
        if "x" in info:
            wall += int(at_wall(info["x"], info["y"]))
        if t in at:
            evals.append(_wm_quality(env.world_model, Y, X))
        if terminated or truncated:
            env.reset()
    env.close()
    extra = {"wall_fraction": np.array([wall / steps])} if env_id == "Turni-v0" else {}
    return _rows([seed], evals, **extra)[0]


STRATEGIES = ("passive", "middle", "farlimit", "faradapt")


def run_method(
    env_id: str, method: str, seeds: list[int], steps: int, Y: np.ndarray, X: np.ndarray
) -> list[dict]:
    """Rows (one per seed) of one method on one env."""
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    if method in STRATEGIES:
        return run_strategy(env_id, method, seeds, steps, Y, X)
    if method.startswith("ppo-"):
        return [run_ppo(env_id, method[4:], s, steps, Y, X) for s in seeds]
    return [run_random(env_id, s, steps, Y, X, gauss=method == "random-gauss") for s in seeds]


def compare(
    env_id: str, seeds: list[int], steps: int, parts: Path | None = None, log: Any = print
) -> dict[str, list[dict]]:
    """Rows per method for one env: every method sees ``steps`` transitions per seed.

    parts: a folder of finished (env, method) results; one with the same steps and seeds is reused (a
    second invocation after an interruption redoes only the unfinished methods)."""
    Y, X = held_out(env_id)
    rows: dict[str, list[dict]] = {}
    for method in METHODS:
        part = None if parts is None else parts / f"{env_id}__{method}.json"
        if part is not None and part.exists():
            saved = json.loads(part.read_text())
            if saved.get("steps") == steps and saved.get("seeds") == seeds:
                rows[method] = saved["rows"]
                log(f"rl_compare: {env_id} {method}: reused {part}")
                continue
        start = time.perf_counter()
        rows[method] = run_method(env_id, method, seeds, steps, Y, X)
        seconds = time.perf_counter() - start
        for row in rows[method]:
            row["seconds"] = seconds / len(seeds)
        log(f"rl_compare: {env_id} {method}: {seconds:.0f} s")
        if part is not None:
            part.parent.mkdir(parents=True, exist_ok=True)
            write_text(
                part, json.dumps({"steps": steps, "seeds": seeds, "rows": rows[method]}) + "\n"
            )  # read back as is
    return rows


def _commit() -> str:
    """The checkout's git commit (results depend on the learning rules' version), or 'unknown'."""
    import subprocess

    try:
        out = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], cwd=Path(__file__).parent, capture_output=True,
            text=True, timeout=10, check=True,
        )  # fmt: skip
        return out.stdout.strip() or "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def _fmt(values: list[float]) -> str:
    a = np.asarray(values, dtype=float)
    return f"{a.mean():.3f} ± {a.std():.3f}" if len(a) > 1 else f"{a.mean():.3f}"


def _mean(rows: list[dict], key: str) -> float:
    return float(np.mean([r[key] for r in rows]))


def verdict(env_id: str, rows: dict[str, list[dict]]) -> str:
    """Who reached the best model on ``env_id``: overall, among the strategies, PPO and random (data only)."""

    def best(methods: tuple[str, ...]) -> str:
        have = [m for m in methods if m in rows]
        return min(have, key=lambda m: _mean(rows[m], "heldout_mse"))

    groups = {"thesis strategy": STRATEGIES, "PPO curiosity": ("ppo-shift", "ppo-error"),
              "random": ("random", "random-gauss")}  # fmt: skip
    winners = {g: best(ms) for g, ms in groups.items() if any(m in rows for m in ms)}
    overall = min(winners.values(), key=lambda m: _mean(rows[m], "heldout_mse"))
    parts = [f"{g} {m} (MSE {_mean(rows[m], 'heldout_mse'):.4f}, det {_mean(rows[m], 'det'):.3f})"
             for g, m in winners.items()]  # fmt: skip
    return f"Best mean held-out error on {env_id}: **{overall}**. Best per group: " + "; ".join(parts) + "."


def report(results: dict[str, dict[str, list[dict]]], steps: int, seeds: list[int]) -> str:
    """The markdown section: one table per env, methods ranked by held-out error."""
    det0 = {s: initial_det(s) for s in seeds}
    negative = [s for s, d in det0.items() if d < 0]
    lines = [
        "## World-model quality: thesis strategies vs PPO curiosity vs random actions",
        "",
        f"Same world model (linear 2x2, BACKMODEL, damping 0.001), {steps} env steps per run, seeds "
        f"{seeds}; every method starts seed s from the same initial model (the agents loop's tabula rasa "
        f"model of s; initial det W < 0 for seeds {negative if negative else 'none'}). det = det(W) (1: "
        "the true world A = I; 0: the degenerate W_deg of eq. 6.10); held-out "
        f"MSE on {N_HELDOUT} transitions of uniformly random actions; both averaged over {N_CHECKPOINTS} "
        "checkpoints in the second half of each run (the model forgets fast: eta 0.1, damping 0.001), "
        "and at the end. 'det < 0': runs whose second-half mean det is negative (the model stayed in the "
        "wrong-sign regime). 'wall' (Turni-v0): fraction of steps touching a wall. (a) Turni controller "
        "through the strategy (agents loop); (b) PPO on ||v|| only; (c) PPO on E only; (d) uniform random "
        "actions; (e) random-gauss: clip(N(0, 1)) actions, the action distribution of PPO's untrained "
        f"policy. Mean ± std over seeds; rows sorted by mean held-out MSE (best first). Commit {_commit()}.",
        "",
    ]
    for env_id, rows in results.items():
        wall = all("wall_fraction" in r for m in rows for r in rows[m])
        lines += [
            f"### {env_id}",
            "",
            "| method | det | held-out MSE | det at the end | held-out MSE at the end | det < 0 |"
            + (" wall |" if wall else "")
            + " s per run |",
            "|---|---|---|---|---|---|" + ("---|" if wall else "") + "---|",
        ]
        order = sorted(rows, key=lambda m: _mean(rows[m], "heldout_mse"))
        for m in order:
            r = rows[m]
            cells = [
                _fmt([x[k] for x in r]) for k in ("det", "heldout_mse", "det_final", "heldout_mse_final")
            ]
            cells.append(f"{sum(x['det'] < 0 for x in r)} of {len(r)}")
            if wall:
                cells.append(_fmt([x["wall_fraction"] for x in r]))
            lines.append(f"| {m} | {' | '.join(cells)} | {np.mean([x['seconds'] for x in r]):.1f} |")
        lines += ["", verdict(env_id, rows), ""]
    return "\n".join(lines) + "\n"


def main(
    out_dir: str | Path,
    quick: bool = False,
    seeds: int = 5,
    steps: int | None = None,
    envs: tuple[str, ...] = ENVS,
    log: Any = print,
) -> Path:
    """Run the comparison; write rl_compare.md, rl_compare.json (and parts/ for resuming); the .md path.

    Default size: 40 PPO rollouts of 512 = 20,480 steps (the thesis's ~20,000), seeds 0-4 (seed 4
    starts with det W < 0); quick: 2,048 steps, seed 0.
    """
    if not (isinstance(seeds, int) and seeds >= 1):
        raise ValueError(f"seeds must be an integer >= 1, got {seeds!r}")
    if steps is None:
        steps = 4 * PPO_N_STEPS if quick else 40 * PPO_N_STEPS
    if not (isinstance(steps, int) and steps >= 2 * N_CHECKPOINTS):
        raise ValueError(f"steps must be an integer >= {2 * N_CHECKPOINTS}, got {steps!r}")
    for env_id in envs:
        if env_id not in ENVS:
            raise ValueError(f"envs must be among {ENVS}, got {env_id!r}")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    seed_list = list(range(1 if quick else seeds))
    results = {env_id: compare(env_id, seed_list, steps, out / "parts", log) for env_id in envs}
    write_json(out / "rl_compare.json", {"steps": steps, "seeds": seed_list, "results": results})
    path = out / "rl_compare.md"
    write_text(path, report(results, steps, seed_list))
    return path


if __name__ == "__main__":  # pragma: no cover
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True)
    parser.add_argument("--quick", action="store_true", help="2,048 steps, seed 0")
    parser.add_argument("--seeds", type=int, default=5, help="seeds 0 .. N-1. Default: 5.")
    parser.add_argument("--steps", type=int, default=None, help="env steps per run. Default: 20480.")
    parser.add_argument("--envs", default=",".join(ENVS), help=f"comma-separated. Default: {','.join(ENVS)}.")
    cli = parser.parse_args()
    envs = tuple(e for e in cli.envs.split(",") if e)
    print(main(cli.out, cli.quick, cli.seeds, cli.steps, envs).read_text())
