"""``turni train``: train a stable-baselines3 agent (PPO, A2C, SAC, TD3) on any Gymnasium Box env.

    turni train --env Turni-v0 --algo ppo --steps 100000 --seed 0 --out runs/ppo
    turni train --env TurniLinear-v0 --intrinsic shift --intrinsic-coef 0.1 --no-task-reward --out runs/cur
    turni train --env Turni-v0 --n-envs 4 --env-kwargs sigma:0.1 --hyperparams clip_range:0.1 --out runs/x
    turni train --env TurniLinear-v0 --n-envs 64 --n-steps 128 --steps 8192 --out runs/v  # native vector env
    turni train --config my.toml --out runs/y  # TOML keys: flag names; tables [env_kwargs], [hyperparams]
    turni train --env TurniLinear-v0 --intrinsic shift --rerun spawn --out runs/z  # watch env 0 learn

Writes DIR/policy.pt + DIR/policy.json (the policy, weights only: what ``turni enjoy`` loads without
unpickling), DIR/model.zip (SB3's zip), DIR/run.json (every parameter and the real step count),
DIR/config.toml (the parameters as a TOML that ``--config`` reads back),
DIR/monitor/*.monitor.csv and DIR/logs/progress.csv (SB3's Monitor and logger), DIR/eval/ and
DIR/checkpoints/ (every ``--eval-freq`` steps), DIR/curve.json and DIR/curve.png (reward per step and
episode returns over env steps). ``--steps`` is a minimum: SB3 finishes the rollout it started (PPO:
whole rollouts of ``n_steps x n_envs`` steps), and the printout says how many steps were trained;
with ``--rerun spawn`` (live; without a display it saves instead, and says so) or ``--rerun-save FILE``
env 0's steps (world-model det, shift, speeds, strategy activity, pose) go to Rerun.
Flags override the TOML file, which overrides the defaults. ``--env-kwargs`` and ``--hyperparams`` take
rl-zoo3 style ``key:value`` pairs (values are Python literals, else strings).
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import difflib
import sys
import typing
from pathlib import Path
from typing import Any

from agents.rl.training import TrainParams
from agents.rl.world_model import WorldModelParams
from agents.strategies import StrategyParams
from turni_lab.cli.params import add_dataclass_arguments, dataclass_from_args, load_config

HELP = "train a stable-baselines3 agent on any Gymnasium Box env"
CLASSES = (TrainParams, WorldModelParams, StrategyParams)
# the world model's gamma (the partial shift ratio) is --model-gamma: --gamma is SB3's discount
RENAME: dict[type, dict[str, str]] = {WorldModelParams: {"gamma": "model_gamma"}}
OLD_DISCOUNT = (
    "--discount is gone: --gamma is SB3's discount factor now (as in SB3 and rl-zoo3); the world model's "
    "partial shift ratio, which --gamma set before, is --model-gamma"
)


def parse_pairs(items: list[str] | None, flag: str) -> dict[str, Any]:
    """rl-zoo3 style ``key:value`` pairs -> dict; values are Python literals where they parse."""
    out: dict[str, Any] = {}
    for item in items or []:
        key, sep, text = item.partition(":")
        if not sep or not key:
            raise ValueError(f"{flag} takes key:value pairs, got {item!r}")
        try:
            out[key] = ast.literal_eval(text)
        except (ValueError, SyntaxError):
            out[key] = text
    return out


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--out", required=True, metavar="DIR", help="output folder (model.zip, curve.json, ...)"
    )
    parser.add_argument("--config", metavar="FILE", default=None, help="TOML file of parameters (flag names)")
    parser.add_argument(
        "--env-kwargs", nargs="*", metavar="KEY:VALUE", default=None, help="env constructor kwargs"
    )
    parser.add_argument(
        "--eval-env-kwargs", nargs="*", metavar="KEY:VALUE", default=None,
        help="kwargs of the evaluation env, on top of --env-kwargs (rl-zoo3's --eval-env-kwargs)",
    )  # fmt: skip
    parser.add_argument(
        "--force", action="store_true",
        help="overwrite a turni train run already in --out (without it such a folder is refused)",
    )  # fmt: skip
    parser.add_argument("--discount", dest="old_discount", default=None, help=argparse.SUPPRESS)
    parser.add_argument(
        "--hyperparams",
        nargs="*",
        metavar="KEY:VALUE",
        default=None,
        help="further SB3 constructor kwargs (e.g. clip_range:0.1), applied after the flags",
    )
    parser.add_argument(
        "--rerun", choices=("spawn", "none"), default="none", help="spawn: watch env 0 live in Rerun"
    )
    parser.add_argument(
        "--rerun-save", metavar="FILE", default=None, help="save env 0's steps as a Rerun recording (.rrd)"
    )
    add_dataclass_arguments(parser.add_argument_group("training"), TrainParams)
    add_dataclass_arguments(
        parser.add_argument_group("world model (for --intrinsic and --strategy)"),
        WorldModelParams,
        skip=("model_inputs",),  # the loop's name; the RL wrappers' model takes --inputs
        rename=RENAME[WorldModelParams],
    )
    add_dataclass_arguments(parser.add_argument_group("strategy (with --strategy)"), StrategyParams)


TABLES = ("env_kwargs", "eval_env_kwargs", "hyperparams")  # TOML tables besides the flag names


def check_config(config: dict[str, Any], path: str | None) -> None:
    """Unknown keys (with a did-you-mean) and values of the wrong kind, each naming the key."""
    fields = {RENAME.get(cls, {}).get(f.name, f.name): (cls, f.name) for cls in CLASSES
              for f in dataclasses.fields(cls)}  # fmt: skip
    for key, value in config.items():
        name = key.replace("-", "_")
        if name == "discount":
            raise ValueError(f"config file {path!r}: key {key!r}: {OLD_DISCOUNT}")
        if name in TABLES:
            if not isinstance(value, dict):
                raise ValueError(
                    f"config file {path!r}: {key!r} must be a table of key = value, got {value!r}"
                )
            continue
        if name not in fields:
            close = difflib.get_close_matches(name, sorted([*fields, *TABLES]), n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise ValueError(f"config file {path!r}: unknown key {key!r}{hint}")
        cls, field_name = fields[name]
        tp = typing.get_type_hints(cls)[field_name]
        ok = {
            bool: isinstance(value, bool),
            int: isinstance(value, int) and not isinstance(value, bool),
            float: isinstance(value, (int, float)) and not isinstance(value, bool),
            str: isinstance(value, str),
        }.get(tp, True)
        if not ok:
            what = {bool: "a boolean", int: "an integer", float: "a number", str: "a string"}[tp]
            raise ValueError(f"config file {path!r}: {key!r} must be {what}, got {value!r}")


RUN_FILES = ("run.json", "config.toml", "model.zip")  # a folder holding one of them holds a run


def free_folder(out: Path) -> Path:
    """``out_2``, ``out_3``, ...: the first that does not exist (rl-zoo3 numbers its run folders so)."""
    n = 2
    while out.with_name(f"{out.name}_{n}").exists():
        n += 1
    return out.with_name(f"{out.name}_{n}")


def check_outputs(args: argparse.Namespace, claimed: bool = False) -> None:
    """--out must be a folder (or not exist yet) that no process is writing and that holds no run (unless
    --force), --rerun-save a file in an existing folder. ``claimed``: this process holds the folder's
    FolderClaim (no other writer to look for)."""
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {args.out!r} is a file, expected a folder (existing or new)")
    from agents.storage import busy, folder_writer

    writer = None if claimed else folder_writer(out)
    if writer is not None:  # a run still training there: refused even with --force
        raise ValueError(busy(args.out, writer))
    held = [name for name in RUN_FILES if (out / name).exists()]
    if held and not getattr(args, "force", False):
        raise ValueError(
            f"--out {args.out!r} already holds a run ({', '.join(held)}); pass --force to overwrite it, "
            f"or write to a new folder, e.g. -f {free_folder(out)}"
        )
    if args.rerun_save is not None:
        path = Path(args.rerun_save)
        if path.is_dir():
            raise ValueError(f"--rerun-save {args.rerun_save!r} is a folder, expected a .rrd file")
        if not path.parent.is_dir():
            raise ValueError(
                f"--rerun-save {args.rerun_save!r}: the folder {str(path.parent)!r} does not exist"
            )


def build(
    args: argparse.Namespace,
) -> tuple[TrainParams, WorldModelParams, StrategyParams, dict, dict, dict]:
    """Every parameter object from flags over TOML over defaults, the env stack built once and the
    hyperparameter names checked; ValueError on bad input, before any work.
    Returns (params, model, strategy, env_kwargs, hyperparams, eval_env_kwargs)."""
    if getattr(args, "old_discount", None) is not None:
        raise ValueError(OLD_DISCOUNT)
    check_outputs(args)
    config = load_config(args.config)
    check_config(config, args.config)
    params = dataclass_from_args(TrainParams, args, config)
    model = dataclass_from_args(WorldModelParams, args, config, rename=RENAME[WorldModelParams])
    strategy = dataclass_from_args(StrategyParams, args, config)
    env_kwargs = {**config.get("env_kwargs", {}), **parse_pairs(args.env_kwargs, "--env-kwargs")}
    eval_kwargs = {**config.get("eval_env_kwargs", {}),
                   **parse_pairs(getattr(args, "eval_env_kwargs", None), "--eval-env-kwargs")}  # fmt: skip
    hyperparams = {**config.get("hyperparams", {}), **parse_pairs(args.hyperparams, "--hyperparams")}
    if params.strategy:
        from agents.strategies import GATE, split_gate

        base, gate = split_gate(params.strategy)  # "middle+gate": the remedy, StrategyParams.gate
        if gate and getattr(args, "gate", None) is False:
            raise ValueError(f"--strategy {base}{GATE} and --no-gate contradict each other")
        params.strategy = base
        if gate:
            strategy = dataclasses.replace(strategy, gate=True)
    if params.trained_agent:
        check_trained_agent(params)
    from agents.rl.training import check_setup

    check_setup(params, env_kwargs, hyperparams, model, strategy)
    if eval_kwargs:
        check_setup(params, {**env_kwargs, **eval_kwargs}, hyperparams, model, strategy)
    return params, model, strategy, env_kwargs, hyperparams, eval_kwargs


def check_trained_agent(params: TrainParams) -> None:
    """-i: the model.zip exists and, where its run.json says, was trained with the same algorithm/env."""
    import json

    from agents.rl.training import trained_agent_path

    zip_path = trained_agent_path(params.trained_agent)
    run_path = zip_path.parent / "run.json"
    if not run_path.is_file():
        return
    try:
        train = json.loads(run_path.read_text())["train"]
    except (ValueError, KeyError, OSError) as err:
        raise ValueError(
            f"--trained-agent: {str(run_path)!r} is not a run.json of turni train: {err}"
        ) from err
    for name in ("algo", "env"):
        if train.get(name) != getattr(params, name):
            raise ValueError(
                f"--trained-agent {params.trained_agent}: trained with --{name} {train.get(name)}, "
                f"got --{name} {getattr(params, name)}"
            )


def _warn(message: str) -> None:
    print(f"turni train: warning: {message}", file=sys.stderr)


def main(args: argparse.Namespace) -> int:
    """Check every input, take the run folder (an exclusive lock for this process: agents.storage's
    FolderClaim, as every ``turni`` command's ``--out``), check it again under the lock (a run that
    ended between the first check and the lock is not overwritten without --force), then train."""
    from agents.storage import FolderClaim

    try:
        built = build(args)
        claim = FolderClaim(args.out, "train", force=args.force)
    except (ValueError, TypeError) as err:
        print(f"turni train: error: {err}", file=sys.stderr)
        return 2
    try:
        check_outputs(args, claimed=True)
    except ValueError as err:
        claim.release()
        print(f"turni train: error: {err}", file=sys.stderr)
        return 2
    try:
        return _train(args, *built)
    finally:
        claim.release()


def _train(
    args: argparse.Namespace,
    params: TrainParams,
    model: WorldModelParams,
    strategy: StrategyParams,
    env_kwargs: dict,
    hyperparams: dict,
    eval_kwargs: dict,
) -> int:
    from agents.rl.training import train
    from turni_lab.cli.params import write_config

    # every parameter as a TOML that `turni train --config` reads back (tables: env_kwargs, hyperparams)
    model_values = {RENAME[WorldModelParams].get(k, k): v for k, v in dataclasses.asdict(model).items()}
    values = {**dataclasses.asdict(params), **model_values, **dataclasses.asdict(strategy)}
    tables = {"env_kwargs": env_kwargs, "eval_env_kwargs": eval_kwargs, "hyperparams": hyperparams}
    write_config(args.out, {**values, **tables}, "train")
    n_steps = int(hyperparams.get("n_steps", params.n_steps or 2048))
    if params.algo == "ppo" and params.steps < n_steps * params.n_envs / 2:
        _warn(
            f"--steps {params.steps} trains {n_steps * params.n_envs} steps: one PPO rollout is "
            f"n_steps {n_steps} x {params.n_envs} envs; pass a smaller --n-steps "
            f"(e.g. {max(params.steps // params.n_envs, 1)}) for fewer"
        )

    log = None
    if args.rerun == "spawn" or args.rerun_save:
        from agents.rerun_log import RerunLog

        mode = "spawn" if args.rerun == "spawn" else "save"
        from agents.rerun_log import robot_setting

        world, arena, dt = robot_setting(params.env, env_kwargs)
        log = RerunLog(mode, target=args.rerun_save, world=world, arena_size=arena, app_id="turni-train",
                       dt=dt, rl=True)  # fmt: skip
    try:
        result = train(params, args.out, env_kwargs, hyperparams, model, strategy, rerun=log, warn=_warn,
                       eval_env_kwargs=eval_kwargs)  # fmt: skip
    finally:
        if log is not None:
            log.close()
    rounded = (
        f" (--steps {params.steps} rounded up to whole rollouts of {result.rollout} steps)"
        if result.timesteps != params.steps and not result.interrupted
        else ""
    )
    print(
        f"trained {params.algo.upper()} on {params.env} for {result.timesteps} env steps{rounded} "
        f"in {result.seconds:.1f} s ({result.steps_per_s:.0f} steps/s)"
    )
    print(
        f"wrote {result.policy_path} (weights only), {result.model_path}, {result.curve_path}, "
        f"{result.png_path}"
    )
    if log is not None and log.path is not None:
        print(f"wrote {log.path}")
    if result.interrupted:
        print(f"turni train: interrupted after {result.timesteps} env steps; the policy, model, run.json and "
              f"curve so far are kept in {args.out}", file=sys.stderr)  # fmt: skip
        return 130
    return 0
