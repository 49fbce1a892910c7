"""``turni train``: train a stable-baselines3 agent (PPO, SAC, TD3) on a Turni env.

    turni train --env Turni-v0 --algo ppo --steps 100000 --seed 0 --out runs/ppo
    turni train --env TurniLinear-v0 --intrinsic shift --intrinsic-coef 0.1 --task-reward false --out runs/cur
    turni train --env Turni-v0 --n-envs 4 --env-kwargs noise:0.05 --hyperparams clip_range:0.1 --out runs/x
    turni train --config my.toml --out runs/y  # TOML keys: flag names; tables [env_kwargs], [hyperparams]
    turni train --env TurniLinear-v0 --intrinsic shift --rerun spawn --out runs/z  # watch env 0 learn

Writes DIR/model.zip, DIR/run.json, DIR/curve.json (episode returns over env steps) and DIR/curve.png;
with ``--rerun spawn`` (live; without a display it saves instead, and says so) or ``--rerun-save FILE``
env 0's steps (world-model det, shift, speeds, strategy activity, pose) go to Rerun.
Flags override the TOML file, which overrides the defaults. ``--env-kwargs`` and ``--hyperparams`` take
rl-zoo3 style ``key:value`` pairs (values are Python literals, else strings).
"""

from __future__ import annotations

import argparse
import ast
import sys
from typing import Any

from agents.rl.training import TrainParams
from agents.rl.world_model import WorldModelParams
from agents.strategies import StrategyParams
from turni_lab.cli.params import add_dataclass_arguments, dataclass_from_args, load_config

HELP = "train a stable-baselines3 agent on a Turni env"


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
        parser.add_argument_group("world model (for --intrinsic and --strategy; --gamma is the shift ratio)"),
        WorldModelParams,
        skip=("model_inputs",),  # the loop's name; the RL wrappers' model takes --inputs
    )
    add_dataclass_arguments(parser.add_argument_group("strategy (with --strategy)"), StrategyParams)


def build(args: argparse.Namespace) -> tuple[TrainParams, WorldModelParams, StrategyParams, dict, dict]:
    """Every parameter object from flags over TOML over defaults; ValueError on bad input."""
    config = load_config(args.config)
    params = dataclass_from_args(TrainParams, args, config)
    model = dataclass_from_args(WorldModelParams, args, config)
    strategy = dataclass_from_args(StrategyParams, args, config)
    env_kwargs = {**config.get("env_kwargs", {}), **parse_pairs(args.env_kwargs, "--env-kwargs")}
    hyperparams = {**config.get("hyperparams", {}), **parse_pairs(args.hyperparams, "--hyperparams")}
    if params.strategy:
        from agents.strategies import check_strategy_name

        params.strategy = check_strategy_name(params.strategy)
    import gymnasium as gym

    import turni_env  # noqa: F401  (registers the Turni envs)

    try:
        gym.spec(params.env)
    except gym.error.Error as err:
        raise ValueError(f"--env: {err}") from err
    return params, model, strategy, env_kwargs, hyperparams


def main(args: argparse.Namespace) -> int:
    try:
        params, model, strategy, env_kwargs, hyperparams = build(args)
    except (ValueError, TypeError) as err:
        print(f"turni train: error: {err}", file=sys.stderr)
        return 2
    from agents.rl.training import train

    log = None
    if args.rerun == "spawn" or args.rerun_save:
        from agents.rerun_log import RerunLog

        mode = "spawn" if args.rerun == "spawn" else "save"
        world = params.env.startswith("Turni-")
        arena = float(env_kwargs.get("arena_size", 1.0))
        log = RerunLog(mode, target=args.rerun_save, world=world, arena_size=arena, app_id="turni-train")
    try:
        result = train(params, args.out, env_kwargs, hyperparams, model, strategy, rerun=log)
    finally:
        if log is not None:
            log.close()
    print(
        f"trained {params.algo.upper()} on {params.env} for {params.steps} steps in {result.seconds:.1f} s "
        f"({result.steps_per_s:.0f} steps/s)"
    )
    print(f"wrote {result.model_path}, {result.curve_path}, {result.png_path}")
    if log is not None and log.path is not None:
        print(f"wrote {log.path}")
    return 0
