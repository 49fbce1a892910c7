"""``turni enjoy``: run a policy trained by ``turni train`` (deterministic actions), optionally in Rerun.

    turni enjoy --model runs/ppo                        # print returns and model metrics
    turni enjoy --model runs/ppo --rerun spawn          # live viewer (needs a display)
    turni enjoy --model runs/ppo/eval --rerun-save enjoy.rrd   # the best evaluated policy
    turni enjoy --model runs/ppo/model.zip --trust-pickle     # SB3's zip: unpickles, only if you trust it

``--model`` is the run folder of ``turni train`` or a file in it. By default the weights-only policy
(``policy.pt``, read with ``torch.load(weights_only=True)``, and ``policy.json``) is loaded: no code from
the file runs. An SB3 ``model.zip`` is unpickled by SB3 (cloudpickle), so a crafted one runs code on
load: it is loaded only with ``--trust-pickle``.

The env stack (env kwargs, curiosity, strategy, world model) is rebuilt from ``run.json`` next to the
model; the world model continues from ``world_model.npz`` (the state training ended with) unless
``--fresh-model``. Rerun logging goes through the one Rerun layer, :mod:`agents.rerun_log`.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

HELP = "run a trained stable-baselines3 policy, optionally live in Rerun"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--model",
        required=True,
        metavar="PATH",
        help="the run folder of turni train (or its policy.pt / model.zip); its weights-only policy.pt "
        "is loaded",
    )
    parser.add_argument(
        "--trust-pickle",
        action="store_true",
        help="load the SB3 zip (PATH or PATH/model.zip) with SB3's load, which unpickles it: a crafted file "
        "runs code. Only for files you trust.",
    )
    parser.add_argument("--steps", type=int, default=1000, help="env steps to run. Default: 1000.")
    parser.add_argument("--seed", type=int, default=0, help="seed of the env's reset. Default: 0.")
    parser.add_argument(
        "--rerun", choices=("spawn", "none"), default="none", help="spawn: open the live Rerun viewer"
    )
    parser.add_argument("--rerun-save", metavar="FILE", default=None, help="save the Rerun recording (.rrd)")
    parser.add_argument(
        "--fresh-model", action="store_true", help="start a fresh world model instead of DIR/world_model.npz"
    )


def main(args: argparse.Namespace) -> int:
    if args.steps < 1:
        print(f"turni enjoy: error: --steps must be >= 1, got {args.steps}", file=sys.stderr)
        return 2
    if not 0 <= args.seed < 2**32:
        print(
            f"turni enjoy: error: --seed must be an integer in [0, 2**32), got {args.seed}", file=sys.stderr
        )
        return 2
    if args.rerun_save is not None and (
        Path(args.rerun_save).is_dir() or not Path(args.rerun_save).parent.is_dir()
    ):
        print(
            f"turni enjoy: error: --rerun-save {args.rerun_save!r} must be a .rrd file in an existing folder",
            file=sys.stderr,
        )
        return 2
    from agents.rl.policy_file import load_run, run_folder
    from agents.rl.training import set_threads

    set_threads(1)
    try:
        model, run = load_run(args.model, trust_pickle=args.trust_pickle)
    except ValueError as err:
        print(f"turni enjoy: error: {err}", file=sys.stderr)
        return 2
    from agents.rl.playback import rollout

    log = None
    if args.rerun == "spawn" or args.rerun_save:
        from agents.rerun_log import RerunLog

        mode = "spawn" if args.rerun == "spawn" else "save"
        from agents.rerun_log import robot_setting

        world, arena, dt = robot_setting(run["train"]["env"], run.get("env_kwargs") or {})
        log = RerunLog(mode, target=args.rerun_save, world=world, arena_size=arena, app_id="turni-enjoy",
                       dt=dt, rl=True)  # fmt: skip
    live = log is not None and log.mode == "spawn"  # live: step by step; a file: in bulk afterwards
    folder = run_folder(args.model)  # continue with the trained world model (DIR/eval: DIR's)
    wm_path = (folder if (folder / "run.json").exists() else folder.parent) / "world_model.npz"
    wm_state = (
        dict(np.load(wm_path, allow_pickle=False)) if wm_path.exists() and not args.fresh_model else None
    )
    on_step = log.log_step if log is not None and live else None
    result = rollout(model, run, args.steps, seed=args.seed, on_step=on_step, world_model_state=wm_state)
    if log is not None:
        if not live:
            log.log_columns(0, result.columns(), result.pose if np.isfinite(result.pose).all() else None)
        log.close()
    returns = result.episode_returns
    print(
        f"{run['train']['algo'].upper()} on {run['train']['env']}: {args.steps} steps, "
        f"{len(returns)} finished episodes"
        + (f" (mean return {np.mean(returns):.2f})" if returns else "")
        + f", return over the steps {result.reward.sum():.2f}"
    )
    if np.isfinite(result.det).any():
        print(
            f"world model: mean det {np.nanmean(result.det):.3f}, mean shift {np.nanmean(result.shift):.3f}, "
            f"mean error {np.nanmean(result.error):.4f}"
        )
    if log is not None and log.path is not None:
        print(f"wrote {log.path}")
    return 0
