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
    parser.add_argument(
        "--trust-code",
        action="store_true",
        help="let run.json's env id name a module to import (gymnasium's module:Id), which runs that "
        "module's code; implied by --trust-pickle. Only for folders you trust.",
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
        check_run_file(args.model, trust=args.trust_pickle or args.trust_code)  # before anything loads
        model, run = load_run(args.model, trust_pickle=args.trust_pickle)
    except ValueError as err:
        print(f"turni enjoy: error: {err}", file=sys.stderr)
        return 2
    except Exception as err:  # noqa: BLE001 - an untrusted file: whatever json, torch or SB3 raise
        print(f"turni enjoy: error: {args.model!r} cannot be loaded: {type(err).__name__}: {str(err)[:200]}",
              file=sys.stderr)  # fmt: skip
        return 2
    from agents.rl.playback import rollout

    folder = run_folder(args.model)  # continue with the trained world model (DIR/eval: DIR's)
    wm_path = (folder if (folder / "run.json").exists() else folder.parent) / "world_model.npz"
    try:
        wm_state = checked_world_model(model, run, None if args.fresh_model else wm_path)
    except ValueError as err:
        print(f"turni enjoy: error: {err}", file=sys.stderr)
        return 2
    log = None
    if args.rerun == "spawn" or args.rerun_save:
        from agents.rerun_log import RerunLog
        from turni_lab.cli.run import spawn_or_save

        mode, target = ("save", args.rerun_save)
        if args.rerun == "spawn":  # the display probed first; never a stranger's listener on the port
            from agents.rerun_log import FALLBACK_FILE

            mode, target = spawn_or_save(Path(args.rerun_save or FALLBACK_FILE))
        from agents.rerun_log import robot_setting

        world, arena, dt = robot_setting(run["train"]["env"], run.get("env_kwargs") or {})
        log = RerunLog(mode, target=target, world=world, arena_size=arena, app_id="turni-enjoy",
                       dt=dt, rl=True)  # fmt: skip
    live = log is not None and log.mode != "save"  # live: step by step; a file: in bulk afterwards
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


def check_run_file(model: str, trust: bool) -> None:
    """ValueError unless ``run.json`` beside ``model`` names an env of this project (``train.env``: a
    registered Turni id; a ``module:Id``, which gymnasium imports, only with ``trust``) and its env
    kwargs are a table. Read here before anything else loads, so no code a file names runs."""
    import json

    from agents.rl.policy_file import run_folder

    folder = run_folder(model)
    path = folder / "run.json"
    if not path.is_file() and (folder.parent / "run.json").is_file():
        path = folder.parent / "run.json"
    if not path.is_file():
        raise ValueError(f"run.json next to the model ({str(path)!r}) does not exist")
    try:
        run = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError, RecursionError) as err:
        raise ValueError(
            f"{str(path)!r} is not a run.json of turni train: {type(err).__name__}: {err}"
        ) from None
    train = run.get("train") if isinstance(run, dict) else None
    env = train.get("env") if isinstance(train, dict) else None
    if not isinstance(env, str):
        raise ValueError(f"{str(path)!r}: expected train.env, the id of the env trained on, got {env!r}")
    from agents.world import ENVS

    if ":" in env and not trust:
        raise ValueError(
            f"{str(path)!r}: train.env {env!r} names a module to import (module:Id), which runs its code; "
            "pass --trust-code only for a folder you trust"
        )
    if ":" not in env and env not in ENVS:
        raise ValueError(f"{str(path)!r}: train.env must be one of {', '.join(ENVS)}, got {env!r}")
    if not isinstance(run.get("env_kwargs") or {}, dict):
        raise ValueError(f"{str(path)!r}: env_kwargs must be a table, got {run.get('env_kwargs')!r}")


def checked_world_model(model: object, run: dict, path: Path | None) -> dict | None:
    """The env the run trained on, built and compared with the policy's spaces, and the trained world
    model's state from ``path`` (None: a fresh model), checked against a fresh learner's: the same
    fields, shapes, dtypes and structure (rule, sizes, activations), finite weights. ValueError otherwise."""
    from agents.checkpoint import MAX_ABS
    from agents.rl.playback import env_from_run

    try:
        env = env_from_run(run)
    except Exception as err:  # noqa: BLE001 - run.json's env kwargs and parameters, untrusted
        raise ValueError(f"run.json's env cannot be built: {type(err).__name__}: {str(err)[:200]}") from None
    try:
        for name in ("observation_space", "action_space"):
            mine, theirs = getattr(model, name, None), getattr(env, name)
            if mine is not None and getattr(mine, "shape", None) != theirs.shape:
                raise ValueError(
                    f"the policy's {name} has shape {getattr(mine, 'shape', None)}, the env "
                    f"{run['train']['env']}'s {theirs.shape}: run.json does not belong to this policy"
                )
        if path is None or not path.exists():
            return None
        reference = env.get_wrapper_attr("world_model").learner.state_dict()
    finally:
        env.close()
    try:
        with np.load(path, allow_pickle=False) as data:
            state = {k: data[k] for k in data.files}
    except Exception as err:  # noqa: BLE001 - an untrusted file: whatever the zip or npy readers raise
        raise ValueError(
            f"{str(path)!r} is not a readable world model: {type(err).__name__}: {err}"
        ) from None
    missing, extra = sorted(set(reference) - set(state)), sorted(set(state) - set(reference))
    if missing or extra:
        raise ValueError(f"{str(path)!r}: missing fields {missing}, unexpected fields {extra}")
    for key, ref in reference.items():
        ref, got = np.asarray(ref), state[key]
        if got.shape != ref.shape or got.dtype.kind != ref.dtype.kind:
            raise ValueError(
                f"{str(path)!r}: {key} expected {ref.dtype.kind}-array of shape {ref.shape}, "
                f"got {got.dtype} of shape {got.shape}"
            )
        if ref.dtype.kind == "f":
            if not np.isfinite(got).all() or (np.abs(got) > MAX_ABS).any():
                raise ValueError(
                    f"{str(path)!r}: {key} holds non-finite or huge values (NaN, inf, > {MAX_ABS:g})"
                )
        elif not np.array_equal(got, ref):
            raise ValueError(
                f"{str(path)!r}: {key} is {got.tolist()!r}, the run's world model has {ref.tolist()!r}"
            )
    return state
