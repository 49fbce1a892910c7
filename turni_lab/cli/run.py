"""``turni run``: one controller / world model / strategy configuration, optionally live in Rerun.

Example::

    turni run --env TurniLinear-v0 --controller turni --strategy farlimit --learner backmodel \\
        --steps 20000 --seed 0 --rerun spawn

Every parameter of the strategy, the model, the noise and the controller is a flag (and a key of the
TOML ``--config`` file, command line first). Invalid input exits with status 2 before anything runs.
"""

from __future__ import annotations

import argparse
import difflib
import sys
from pathlib import Path
from typing import Any

from turni_lab.cli.params import add_dataclass_arguments, dataclass_from_args, load_config

HELP = "run one controller/model/strategy configuration, optionally live in Rerun"
TOP_LEVEL = {"env": "TurniLinear-v0", "controller": "turni", "steps": 20000}
LIVE_CHUNK = 250  # steps per live Rerun update


def _param_classes() -> list[type]:
    from agents.controllers import ControllerParams
    from agents.params import ModelParams, WorldParams
    from agents.strategies import StrategyParams

    return [StrategyParams, ModelParams, WorldParams, ControllerParams]


def add_common_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags shared by ``turni run`` and ``turni compare``: env, controller, steps, config, parameters."""
    parser.add_argument("--env", default=None, help="TurniLinear-v0 (eq. 6.1) or Turni-v0 (pymunk). "
                        "Default: TurniLinear-v0.")  # fmt: skip
    parser.add_argument("--controller", default=None, help="turni (y1 = -y2 = sin(omega t)), straight "
                        "(y1 = y2 = sin(omega t)), sine (--amplitude/--period/--phase), or a controller "
                        "y = tanh(C x + h) learnt with the world model: prediction or homeokinesis "
                        "(--ctrl-*). Default: turni.")  # fmt: skip
    parser.add_argument("--steps", type=int, default=None, help="control steps per run. Default: 20000.")
    parser.add_argument("--config", default=None, metavar="FILE",
                        help="TOML file whose keys are these options' names "
                        "(the command line wins).")  # fmt: skip
    parser.add_argument("--no-progress", action="store_true", help="no progress bars")
    titles = ("strategy (§5.2.2, §6.2.1)", "world model (eq. 6.3)", "noise xi (eq. 6.1)", "controller")
    for cls, title in zip(_param_classes(), titles, strict=True):
        add_dataclass_arguments(parser.add_argument_group(title), cls)
    from agents.learning import LearningParams

    group = parser.add_argument_group("learnt controller (--controller prediction|homeokinesis)")
    add_dataclass_arguments(group, LearningParams)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_common_arguments(parser)
    parser.add_argument("--strategy", default=None, help="passive, middle, far, farlimit or faradapt. "
                        "Default: farlimit.")  # fmt: skip
    parser.add_argument("--learner", default=None, help="backprop, backmodelgiant, backmodel, "
                        "backmodel-nobp, backmodel-fullbp or backmodelsim. Default: backmodel.")  # fmt: skip
    parser.add_argument("--seed", type=int, default=None, help="seed of the run. Default: 0.")
    rerun = parser.add_argument_group("Rerun").add_mutually_exclusive_group()
    rerun.add_argument("--rerun", choices=["spawn"], default=None,
                       help="open a Rerun viewer and stream the run live "
                       "(no display: saves turni-run.rrd)")  # fmt: skip
    rerun.add_argument("--rerun-save", metavar="FILE.rrd", default=None, help="write a Rerun recording")
    rerun.add_argument("--rerun-connect", metavar="URL", default=None,
                       help="stream live to a running viewer, "
                       "e.g. rerun+http://127.0.0.1:9876/proxy")  # fmt: skip
    parser.add_argument("--out", metavar="DIR", default=None, help="write trace.npz and summary.json here")
    parser.add_argument("--checkpoint", metavar="FILE.npz", default=None, help="save the agent at the end")
    parser.add_argument("--resume", metavar="FILE.npz", default=None,
                        help="continue a saved agent (its configuration; --steps more steps)")  # fmt: skip


def read_config(args: argparse.Namespace, allowed: dict[str, Any]) -> dict[str, Any]:
    """The TOML config, checked: every key is a parameter or one of ``allowed``'s names."""
    import dataclasses

    config = load_config(args.config)
    from agents.learning import LearningParams

    classes = [*_param_classes(), LearningParams]
    known = set(allowed) | {f.name for cls in classes for f in dataclasses.fields(cls)}
    for key in config:
        if key.replace("-", "_") not in known:
            close = difflib.get_close_matches(key, sorted(known), n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise ValueError(f"config file {args.config!r}: unknown key {key!r}{hint}")
    return config


def option(args: argparse.Namespace, config: dict[str, Any], name: str, default: Any) -> Any:
    """Command line, then config, then default."""
    value = getattr(args, name, None)
    if value is None:
        value = config.get(name, config.get(name.replace("_", "-"), default))
    return value


def parameters(args: argparse.Namespace, config: dict[str, Any]) -> tuple[Any, Any, Any, Any]:
    """(StrategyParams, ModelParams, WorldParams, ControllerParams); ValueError on invalid values."""
    return tuple(dataclass_from_args(cls, args, config) for cls in _param_classes())  # type: ignore[return-value]


def learning_parameters(args: argparse.Namespace, config: dict[str, Any]) -> Any:
    """The LearningParams of a learnt controller (--ctrl-* flags); ValueError on invalid values."""
    from agents.learning import LearningParams

    return dataclass_from_args(LearningParams, args, config)


def positive_int(name: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
    return value


def progress_bar(total: int, disable: bool, desc: str) -> Any:
    from tqdm.auto import tqdm

    return tqdm(total=total, unit="step", unit_scale=True, desc=desc, disable=disable, delay=1.0,
                dynamic_ncols=True)  # fmt: skip


def main(args: argparse.Namespace) -> int:
    from agents.learning import make_any_controller
    from agents.model import check_rule
    from agents.strategies import check_strategy_name
    from agents.world import check_env_id

    try:
        config = read_config(args, {**TOP_LEVEL, "strategy": 0, "learner": 0, "seed": 0})
        sp, mp, wp, cp = parameters(args, config)
        env = check_env_id(option(args, config, "env", TOP_LEVEL["env"]))
        strategy = check_strategy_name(option(args, config, "strategy", "farlimit"))
        learner = check_rule(option(args, config, "learner", "backmodel"))
        steps = positive_int("steps", option(args, config, "steps", TOP_LEVEL["steps"]))
        seed = option(args, config, "seed", 0)
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise ValueError(f"seed must be an integer >= 0, got {seed!r}")
        lp = learning_parameters(args, config)
        controller = make_any_controller(option(args, config, "controller", TOP_LEVEL["controller"]), cp, lp)
        if args.resume is not None and not Path(args.resume).is_file():
            raise ValueError(f"--resume: no such checkpoint file {args.resume!r}")
    except ValueError as err:
        print(f"turni run: error: {err}", file=sys.stderr)
        return 2
    return _run(args, env, controller, strategy, learner, steps, seed, sp, mp, wp)


def _run(args, env, controller, strategy, learner, steps, seed, sp, mp, wp) -> int:  # noqa: ANN001
    import json

    import numpy as np

    from agents import checkpoint
    from agents.compare import COLUMNS
    from agents.loop import build_loop
    from agents.summary import aggregate, rows, summarize

    if args.resume:
        loop = checkpoint.load(args.resume, controller=controller)
        print(f"resumed {args.resume} at step {loop.t}", file=sys.stderr)
    else:
        loop = build_loop(env, controller, [strategy], [learner], [seed], sp, mp, wp)
    log = None
    if args.rerun or args.rerun_save or args.rerun_connect:
        from agents.rerun_log import RerunLog

        mode = "spawn" if args.rerun else "save" if args.rerun_save else "connect"
        log = RerunLog(mode, args.rerun_save or args.rerun_connect, world=loop.world.has_pose,
                       arena_size=getattr(loop.world, "arena_size", 1.0))  # fmt: skip
    start = loop.t
    bar = progress_bar(steps, args.no_progress, f"{strategy}/{learner}")
    live = log is not None and log.mode != "save"
    record = getattr(loop.controller, "record", None)  # a learnt controller: C, W and the gains too
    since = 0
    try:
        if live:  # stream chunk by chunk so the viewer follows the run
            from agents.types import Trace

            parts = []
            for begin in range(0, steps, LIVE_CHUNK):
                n = min(LIVE_CHUNK, steps - begin)
                part = loop.run(n, progress=bar.update)
                log.log_trace(part, start=start + begin)
                if record is not None:
                    from agents.rerun_log import log_controller

                    since = log_controller(log, record(), since=since)
                parts.append(part)
            trace = Trace.concat(parts)
        else:
            trace = loop.run(steps, progress=bar.update)
            if log is not None:
                log.log_trace(trace, start=start)
                if record is not None:
                    from agents.rerun_log import log_controller

                    log_controller(log, record())
    except KeyboardInterrupt:
        print("\ninterrupted", file=sys.stderr)
        return 130
    finally:
        bar.close()
        if log is not None:
            log.close()
            if log.path is not None:
                print(f"rerun recording: {log.path}")
    summary = aggregate(rows(summarize(trace, loop.model.finite()), [seed]))
    label = f"{strategy}/{learner} seed {seed}"
    print(f"{env}, controller {getattr(controller, 'name', 'policy')}, steps {start}..{loop.t - 1} "
          f"(second-half averages)")  # fmt: skip
    for key, name in COLUMNS:
        print(f"  {name:9s} {summary[key]:.4g}")
    if loop.model.linear:
        print(f"  W = {np.array2string(loop.model.matrix()[0], precision=4)}")
    if record is not None:
        from agents.behaviour import measure

        m = measure(trace, record(), arena_size=getattr(loop.world, "arena_size", None),
                    contacts=getattr(loop.world, "contacts", None))  # fmt: skip
        print(f"  learnt controller (last quarter): regime {m['regime'][0]}, "
              f"mean |y| {m['mean_abs_y'][0]:.3g}, var y {m['var_y'][0]:.3g}, "
              f"|L| {m['loop_gain'][0]:.3g}, |C| {m['c_gain'][0]:.3g}")  # fmt: skip
        print(f"  C = {np.array2string(loop.controller.C[0], precision=4)}, "
              f"h = {np.array2string(loop.controller.h[0], precision=4)}")  # fmt: skip
    if args.out:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        np.savez(out / "trace.npz", **trace.arrays())
        (out / "summary.json").write_text(json.dumps({"label": label, **summary}, indent=1) + "\n")
        print(f"wrote {out / 'trace.npz'} and {out / 'summary.json'}")
    if args.checkpoint:
        print(f"checkpoint: {checkpoint.save(loop, args.checkpoint)}")
    return 0
