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

``main(out_dir, quick, seeds) -> Path`` writes ``rl_compare.md`` (a report section) and
``rl_compare.json``; ``python -m experiments.rl_compare --out DIR [--quick] [--seeds N]``.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

METHODS = ("passive", "middle", "farlimit", "faradapt", "ppo-shift", "ppo-error", "random", "random-gauss")
ENVS = ("TurniLinear-v0", "Turni-v0")
N_HELDOUT = 500
N_CHECKPOINTS = 10  # the model is assessed at 10 evenly spaced steps over the second half of a run
PPO_N_STEPS = 512  # rollout length: several PPO updates even in the quick budget


def _env_kwargs() -> dict[str, Any]:
    from agents.params import WorldParams

    return WorldParams().env_kwargs()  # the loop's noise (white, sigma 0.05) for every method


def _model_params() -> Any:
    """The RL wrappers' world model with the loop's defaults (agents.params.ModelParams)."""
    from agents.params import ModelParams
    from agents.rl.world_model import WorldModelParams

    m = ModelParams()
    return WorldModelParams(
        rule="backmodel", inputs="action", hidden=m.hidden, init=float(m.init), eta=m.eta,
        gamma=m.gamma, damping=m.damping, max_iter=m.max_iter,
    )  # fmt: skip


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
    evals, active, done = [], np.zeros(len(seeds)), 0
    for stop in checkpoints(steps):  # the first segment also runs the first half
        trace = loop.run(stop - done)
        active += np.asarray(trace.active, dtype=float).sum(axis=0)
        done = stop
        evals.append(quality(net.forward, net.jacobian, len(seeds), Y, X))
    return _rows(seeds, evals, active_fraction=active / steps)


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
    at, evals = set(checkpoints(steps)), []

    class Assess(BaseCallback):
        def _on_step(self) -> bool:
            if self.num_timesteps in at:  # one env: num_timesteps counts the model's transitions
                # looked up now: SB3's seeded first reset re-initialised the wrapper's model
                evals.append(_wm_quality(vec.envs[0].get_wrapper_attr("world_model"), Y, X))
            return True

    agent = PPO("MlpPolicy", vec, n_steps=PPO_N_STEPS, batch_size=64, seed=seed, device="cpu", verbose=0)
    agent.learn(total_timesteps=steps, callback=Assess())
    vec.close()
    return _rows([seed], evals)[0]


def run_random(env_id: str, seed: int, steps: int, Y: np.ndarray, X: np.ndarray, gauss: bool = False) -> dict:
    """(d): uniformly random actions; (e) ``gauss``: clip(N(0, 1)) actions (PPO's initial policy)."""
    import turni_env  # noqa: F401
    from agents.rl.wrappers import BackwardModellingCuriosity, CuriosityParams

    env = BackwardModellingCuriosity(
        gym.make(env_id, **_env_kwargs()), CuriosityParams("none"), _model_params()
    )
    env.reset(seed=seed)
    rng = np.random.default_rng([seed, 7])
    at, evals = set(checkpoints(steps)), []
    for t in range(1, steps + 1):
        y = np.clip(rng.standard_normal(2), -1, 1) if gauss else rng.uniform(-1, 1, size=2)
        _, _, terminated, truncated, _ = env.step(y.astype(np.float32))
        if t in at:
            evals.append(_wm_quality(env.world_model, Y, X))
        if terminated or truncated:
            env.reset()
    env.close()
    return _rows([seed], evals)[0]


def compare(env_id: str, seeds: list[int], steps: int) -> dict[str, list[dict]]:
    """Rows per method for one env: every method sees ``steps`` transitions per seed."""
    Y, X = held_out(env_id)
    rows: dict[str, list[dict]] = {}
    for method in METHODS:
        start = time.perf_counter()
        if method in ("passive", "middle", "farlimit", "faradapt"):
            rows[method] = run_strategy(env_id, method, seeds, steps, Y, X)
        elif method.startswith("ppo-"):
            rows[method] = [run_ppo(env_id, method[4:], s, steps, Y, X) for s in seeds]
        else:
            rows[method] = [run_random(env_id, s, steps, Y, X, gauss=method == "random-gauss") for s in seeds]
        for row in rows[method]:
            row["seconds"] = (time.perf_counter() - start) / len(seeds)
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


def report(results: dict[str, dict[str, list[dict]]], steps: int, seeds: list[int]) -> str:
    """The markdown section: one table per env, methods ranked by held-out error."""
    lines = [
        "## World-model quality: thesis strategies vs PPO curiosity vs random actions",
        "",
        f"Same world model (linear 2x2, BACKMODEL, damping 0.001), {steps} env steps per run, seeds "
        f"{seeds}. det = det(W) (1: the true world A = I; 0: the degenerate W_deg of eq. 6.10); held-out "
        f"MSE on {N_HELDOUT} transitions of uniformly random actions; both averaged over {N_CHECKPOINTS} "
        "checkpoints in the second half of each run (the model forgets fast: eta 0.1, damping 0.001), "
        "and at the end. (a) Turni controller through the "
        "strategy (agents loop); (b) PPO on ||v|| only; (c) PPO on E only; (d) uniform random actions; "
        "(e) random-gauss: clip(N(0, 1)) actions, the action distribution of PPO's untrained policy. "
        f"Mean ± std over seeds; rows sorted by mean held-out MSE (best first). Commit {_commit()}.",
        "",
    ]
    for env_id, rows in results.items():
        lines += [
            f"### {env_id}",
            "",
            "| method | det | held-out MSE | det at the end | held-out MSE at the end | s per run |",
            "|---|---|---|---|---|---|",
        ]
        order = sorted(rows, key=lambda m: float(np.mean([r["heldout_mse"] for r in rows[m]])))
        for m in order:
            r = rows[m]
            cells = [
                _fmt([x[k] for x in r]) for k in ("det", "heldout_mse", "det_final", "heldout_mse_final")
            ]
            lines.append(f"| {m} | {' | '.join(cells)} | {np.mean([x['seconds'] for x in r]):.1f} |")
        lines += ["", f"Best mean held-out error on {env_id}: **{order[0]}**.", ""]
    return "\n".join(lines) + "\n"


def main(out_dir: str | Path, quick: bool = False, seeds: int = 3) -> Path:
    """Run the comparison on both envs; write rl_compare.md and rl_compare.json; the .md path."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    seed_list = list(range(1 if quick else seeds))
    steps = 4 * PPO_N_STEPS if quick else 40 * PPO_N_STEPS  # 2,048 or 20,480 (the thesis's ~20,000)
    results = {env_id: compare(env_id, seed_list, steps) for env_id in ENVS}
    (out / "rl_compare.json").write_text(
        json.dumps({"steps": steps, "seeds": seed_list, "results": results}, indent=1) + "\n"
    )
    path = out / "rl_compare.md"
    path.write_text(report(results, steps, seed_list))
    return path


if __name__ == "__main__":  # pragma: no cover
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True)
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--seeds", type=int, default=3)
    cli = parser.parse_args()
    print(main(cli.out, cli.quick, cli.seeds).read_text())
