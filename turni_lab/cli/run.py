"""``turni run``: one controller / world model / strategy configuration, optionally live in Rerun.

Example::

    turni run --env TurniLinear-v0 --controller turni --strategy farlimit --learner backmodel \\
        --steps 20000 --seed 0 --rerun spawn

Every parameter of the strategy, the model, the noise and the controller is a flag (and a key of the
TOML ``--config`` file, command line first). Invalid input exits with status 2 before anything runs.
"""

from __future__ import annotations

import argparse
import dataclasses
import difflib
import math
import sys
from pathlib import Path
from typing import Any

from turni_lab.cli.params import add_dataclass_arguments, dataclass_from_args, load_config

HELP = "run one controller/model/strategy configuration, optionally live in Rerun"
TOP_LEVEL = {"env": "TurniLinear-v0", "controller": "turni", "steps": 20000, "gym_packages": None}
LIVE_CHUNK = 250  # steps per live Rerun update
WRITERS = ("thread", "process")  # --rerun-writer; the first is the default (RerunLog background / process)


def _param_classes() -> list[type]:
    from agents.controllers import ControllerParams
    from agents.params import ModelParams, WorldParams
    from agents.strategies import StrategyParams

    return [StrategyParams, ModelParams, WorldParams, ControllerParams]


def registry_list(kind: str) -> str:
    """The names a flag takes, from the registry that defines them (so ``--help`` cannot fall behind):
    env (agents.world.ENVS), controller (agents.controllers.CONTROLLERS), learnt
    (agents.learning.LEARNING_RULES), strategy (agents.strategies.STRATEGIES), learner (worldmodels.RULES)."""
    import importlib

    module, name = {
        "env": ("agents.world", "ENVS"), "controller": ("agents.controllers", "CONTROLLERS"),
        "learnt": ("agents.learning", "LEARNING_RULES"), "strategy": ("agents.strategies", "STRATEGIES"),
        "learner": ("worldmodels", "RULES"),
    }[kind]  # fmt: skip
    return ", ".join(getattr(importlib.import_module(module), name))


def add_common_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags shared by ``turni run`` and ``turni compare``: env, controller, steps, config, parameters."""
    parser.add_argument("--env", default=None, help=f"one of {registry_list('env')}, or any registered "
                        "Gymnasium id with Box actions and observations (e.g. Pendulum-v1; MuJoCo: the "
                        f"mujoco extra). Default: {TOP_LEVEL['env']}.")  # fmt: skip
    parser.add_argument("--gym-packages", default=None, metavar="MOD[,MOD]",
                        help="import these modules first (they register the envs --env names).")  # fmt: skip
    parser.add_argument("--controller", default=None, help=f"a fixed controller, one of "
                        f"{registry_list('controller')} (--amplitude/--period/--phase shape sine), or one "
                        f"y = tanh(C x + h) learnt with the world model: {registry_list('learnt')} "
                        f"(--ctrl-*). Default: {TOP_LEVEL['controller']}.")  # fmt: skip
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
    parser.add_argument("--strategy", default=None, help=f"one of {registry_list('strategy')}; the "
                        "suffix +gate adds the remedy (= --gate, e.g. faradapt+gate). "
                        "Default: farlimit.")  # fmt: skip
    parser.add_argument("--learner", default=None, help=f"one of {registry_list('learner')} "
                        "(backmodel-query: BACKPROP's step, BACKMODEL's shift only as the query). "
                        "Default: backmodel.")  # fmt: skip
    parser.add_argument("--seed", type=int, default=None, help="seed of the run. Default: 0.")
    rerun_group = parser.add_argument_group("Rerun")
    rerun = rerun_group.add_mutually_exclusive_group()
    rerun.add_argument("--rerun", choices=["spawn"], default=None,
                       help="open a Rerun viewer and stream the run live "
                       "(no display: saves turni-run.rrd)")  # fmt: skip
    rerun.add_argument("--rerun-save", metavar="FILE.rrd", default=None, help="write a Rerun recording")
    rerun.add_argument("--rerun-connect", metavar="URL", default=None,
                       help="stream live to a running viewer, "
                       "e.g. rerun+http://127.0.0.1:9876/proxy")  # fmt: skip
    rerun_group.add_argument("--rerun-packed", action="store_true",
                             help="the recording's series in one entity /packed, for long saved runs "
                             "(~2.4x fewer bytes, ~half the logging cost; read_scalars gives them by path): "
                             "docs/recordings.md")  # fmt: skip
    rerun_group.add_argument("--rerun-writer", choices=WRITERS, default=None,
                             help="who writes a --rerun-save recording: a worker thread of this process, or "
                             "a writer process of its own (the SDK's encoding and compression leave the "
                             f"loop's process; a second free core hides them). "
                             f"Default: {WRITERS[0]}")  # fmt: skip
    parser.add_argument("--out", metavar="DIR", default=None, help="write trace.npz and summary.json here")
    parser.add_argument("--checkpoint", metavar="FILE.npz", default=None, help="save the agent at the end")
    parser.add_argument("--resume", metavar="FILE.npz", default=None,
                        help="continue a saved agent (its configuration; --steps more steps)")  # fmt: skip
    add_force_argument(parser)


def add_force_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--force", action="store_true",
                        help="write into an --out folder that holds another command's results")  # fmt: skip


def read_config(args: argparse.Namespace, allowed: dict[str, Any]) -> dict[str, Any]:
    """The TOML config, checked: every key is a parameter or one of ``allowed``'s names."""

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
    """(StrategyParams, ModelParams, WorldParams, ControllerParams); ValueError on invalid values.
    Numbers in text fields in one spelling (:func:`canonical`)."""
    return tuple(canonical(dataclass_from_args(cls, args, config)) for cls in _param_classes())  # type: ignore[return-value]


def canonical(params: Any) -> Any:
    """``params`` with every text field that holds numbers in one spelling (:func:`canonical_numbers`:
    ``--init 0.10`` is ``0.1``, ``--amplitude 1.0,1.0`` is ``1,1``), so equal values key and compare equal."""
    texts = {f.name: getattr(params, f.name) for f in dataclasses.fields(params) if f.init}
    texts = {k: canonical_numbers(v) for k, v in texts.items() if isinstance(v, str)}
    return dataclasses.replace(params, **texts)


def learning_parameters(args: argparse.Namespace, config: dict[str, Any]) -> Any:
    """The LearningParams of a learnt controller (--ctrl-* flags); ValueError on invalid values."""
    from agents.learning import LearningParams

    return canonical(dataclass_from_args(LearningParams, args, config))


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
    from agents.strategies import GATE, split_gate
    from agents.world import check_env_id, import_gym_packages

    try:
        config = read_config(args, {**TOP_LEVEL, "strategy": 0, "learner": 0, "seed": 0, "resume": 0})
        if args.resume is None and config.get("resume") is not None:  # a resumed run's config.toml
            if not isinstance(config["resume"], str):
                raise ValueError(
                    f"config key 'resume': expected a checkpoint file name, got {config['resume']!r}"
                )
            args.resume = config["resume"]
        sp, mp, wp, cp = parameters(args, config)
        gym_packages = import_gym_packages(trusted_packages(args, config))
        env = check_env_id(option(args, config, "env", TOP_LEVEL["env"]))
        strategy, gate = split_gate(option(args, config, "strategy", "farlimit"))  # "+gate": the remedy
        if gate and getattr(args, "gate", None) is False:
            raise ValueError(f"--strategy {strategy}{GATE} and --no-gate contradict each other")
        if gate and strategy == "passive":
            raise ValueError(
                f"--strategy passive{GATE}: +gate gates the active queries, and passive makes none"
            )
        if gate:
            sp = dataclasses.replace(sp, gate=True)
        learner = check_rule(option(args, config, "learner", "backmodel"))
        steps = positive_int("steps", option(args, config, "steps", TOP_LEVEL["steps"]))
        seed = option(args, config, "seed", 0)
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise ValueError(f"seed must be an integer >= 0, got {seed!r}")
        lp = learning_parameters(args, config)
        controller = make_any_controller(option(args, config, "controller", TOP_LEVEL["controller"]), cp, lp)
        if args.resume is not None:
            loop, (env, strategy, learner, seed) = resumed_loop(args, config, controller, cp, lp)
        else:
            from agents.loop import build_loop
            from turni_lab.cli.compare import check_controller_motors

            check_controller_env(getattr(controller, "name", ""), env)
            check_controller_motors(env, controller, wp, cp)  # names the sine flag that does not fit
            loop = build_loop(env, controller, [strategy], [learner], [seed], sp, mp, wp)
        if args.checkpoint is not None:
            try:
                loop.world.state_dict()
            except NotImplementedError as why:  # the world says what it cannot save
                raise ValueError(f"--checkpoint: {why}; TurniLinear-v0 runs are") from None
        name = (loop.config.get("controller") or {}).get("name") or getattr(loop.controller, "name", "policy")
        values = {"env": env, "controller": name,
                  "strategy": strategy, "learner": learner, "seed": seed, "steps": steps}  # fmt: skip
        values["controller_params"] = None if args.resume else dataclasses.asdict(cp)
        values["learning_params"] = None if args.resume else dataclasses.asdict(lp)
        values["parameters"] = run_parameters(loop, values, args.resume)
        if gym_packages:
            values["parameters"]["gym_packages"] = ",".join(gym_packages)
        check_needs(args, loop, steps, values["parameters"])
        claim = None
        if args.out is not None:
            from agents.storage import FolderClaim

            claim = FolderClaim(args.out, "run", force=args.force)
        rerun = rerun_target(args)
    except ValueError as err:
        print(f"turni run: error: {err}", file=sys.stderr)
        return 2
    try:
        return _run(args, loop, values, rerun)
    finally:
        if claim is not None:
            claim.release()


def trusted_packages(args: argparse.Namespace, config: dict[str, Any]) -> Any:
    """``--gym-packages`` from the command line only: modules to import name code, and a ``--config``
    file is not trusted to run code (ValueError when it names some the command line does not)."""
    given = getattr(args, "gym_packages", None)
    if given is None and config.get("gym_packages", config.get("gym-packages")):
        raise ValueError(
            f"config file {args.config!r}: gym_packages {config.get('gym_packages')!r} names modules to "
            "import, which runs their code; give --gym-packages on the command line to trust them"
        )
    return given


def check_controller_env(name: str, env: str) -> None:
    """ValueError before any work when a controller cannot drive ``env`` (braitenberg reads IR values)."""
    if name == "braitenberg" and env != "TurniIR-v0":
        raise ValueError(
            f"--controller braitenberg needs the IR sensors of TurniIR-v0 (--env TurniIR-v0), got --env {env}"
        )


def check_needs(args: argparse.Namespace, loop: Any, steps: int, params: dict[str, Any]) -> None:
    """Before any work: the trace fits in memory, the files fit on their disks, config.toml can hold
    every parameter (ValueError naming what does not)."""
    from agents.storage import check_memory, check_space
    from turni_lab.cli.params import config_toml

    per_step = sum(a.nbytes for a in loop.empty_trace(1).arrays().values())
    check_memory(steps * per_step, f"--steps {steps} (a trace of {per_step} bytes per step)")
    if args.out is not None:
        config_toml(params, "run")  # UsageError for a value TOML cannot hold
        check_space(args.out, steps * per_step + (1 << 20), f"--out {args.out} (trace.npz of {steps} steps)")
    if args.checkpoint is not None:
        state = sum(getattr(a, "nbytes", 64) for a in _leaves(loop.state_dict()))
        check_space(Path(args.checkpoint).parent, state + (1 << 20), f"--checkpoint {args.checkpoint}")


def _leaves(tree: Any) -> list[Any]:
    return [x for v in tree.values() for x in _leaves(v)] if isinstance(tree, dict) else [tree]


def world_dt(world: Any) -> float | None:
    """A robot world's control period in s (Rerun's ``time`` line), None for worlds without one."""
    envs = getattr(world, "envs", None) if world.has_pose else None
    return float(envs[0].params.dt) if envs and hasattr(envs[0], "params") else None


def rerun_target(args: argparse.Namespace) -> tuple[str, Any] | None:
    """(mode, target) of the Rerun flags, checked before any work (URL form, viewer on PATH).

    ``--rerun spawn`` checks the display first, then starts a viewer on 127.0.0.1 (on a free port when
    something else holds the viewer's port: a stranger's listener never gets the run); without a
    viewer the recording goes to ``--out`` (else the current folder), checked writable now."""
    if args.rerun_connect is not None:
        from agents.rerun_log import check_reachable, check_url

        return "connect", check_reachable(check_url(args.rerun_connect))
    if args.rerun_save is not None:
        return "save", args.rerun_save
    if args.rerun:
        if getattr(args, "rerun_writer", None) is not None:
            raise ValueError("--rerun-writer: who writes a saved recording, expected with --rerun-save "
                             "FILE.rrd, got --rerun spawn")  # fmt: skip
        from agents.rerun_log import FALLBACK_FILE

        return spawn_or_save(Path(args.out or ".") / FALLBACK_FILE)
    if getattr(args, "rerun_writer", None) is not None:
        raise ValueError("--rerun-writer: who writes a saved recording, expected with --rerun-save FILE.rrd, "
                         "got no --rerun-save")  # fmt: skip
    if getattr(args, "rerun_packed", False):
        raise ValueError(
            "--rerun-packed: the layout of a recording, expected with --rerun-save FILE.rrd "
            "(or --rerun spawn, --rerun-connect URL), got no recording"
        )
    return None


def spawn_or_save(fallback: Path) -> tuple[str, Any]:
    """``("connect", url)`` of a viewer started now, after the display is probed, on 127.0.0.1 (on a
    free port when something else holds the viewer's port), or ``("save", fallback)`` with a message
    when no viewer can open; ``fallback`` is checked writable first (UsageError)."""
    from agents.rerun_log import VIEWER_PORT, display_problem, spawn_viewer
    from turni_lab.cli.params import check_output

    check_output(fallback, "--rerun spawn (no viewer: the recording's file)", "file")
    problem = display_problem()
    if problem is None:
        try:
            return "connect", spawn_viewer(VIEWER_PORT if _port_free(VIEWER_PORT) else _free_port())
        except RuntimeError as why:
            problem = str(why)
    print(f"rerun: no viewer ({problem}); saving the recording to {fallback} instead "
          f"(open it with: rerun {fallback})", file=sys.stderr)  # fmt: skip
    return "save", fallback


def _port_free(port: int) -> bool:
    import socket

    with socket.socket() as sock:
        try:
            sock.bind(("127.0.0.1", port))
        except OSError:
            return False
    return True


def _free_port() -> int:
    import socket

    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


# flags that name the configuration a checkpoint records (compared on --resume)
_RESUME_TOP = {"env": "env_id", "strategy": "strategies", "learner": "learners", "seed": "seeds"}


def resumed_loop(
    args: argparse.Namespace, config: dict[str, Any], controller: Any, cp: Any, lp: Any = None
) -> tuple[Any, tuple]:
    """The loop of ``--resume FILE``, checked; a flag that contradicts the checkpoint is an error
    (a resumed run continues the saved configuration: only ``--steps`` and the outputs are free)."""
    from agents import checkpoint

    path = Path(args.resume)
    if not path.is_file():
        raise ValueError(f"--resume: no such checkpoint file {args.resume!r}")
    saved_state, saved = checkpoint.read(path)
    del saved_state
    sine = saved.get("controller")
    loop = checkpoint.load(path, controller=None if sine else controller)  # every field checked first
    try:
        conflicts = _resume_conflicts(args, config, controller, cp, lp, saved)
    except (TypeError, KeyError, IndexError, AttributeError) as err:
        raise ValueError(
            f"--resume {args.resume}: not a valid checkpoint ({type(err).__name__}: {err})"
        ) from None
    if conflicts:
        raise ValueError(
            f"--resume {args.resume}: {', '.join(conflicts)} contradict the checkpoint; a resumed run "
            "continues the saved configuration (drop these flags, or start a new run)"
        )
    print(f"resumed {args.resume} at step {loop.t}", file=sys.stderr)
    return loop, (saved["env_id"], saved["strategies"][0], saved["learners"][0], saved["seeds"][0])


def _resume_conflicts(
    args: argparse.Namespace, config: dict[str, Any], controller: Any, cp: Any, lp: Any, saved: dict[str, Any]
) -> list[str]:
    """The flags (or config keys) given that say otherwise than the checkpoint, as ``--flag value
    (checkpoint: value)``; equal values spelled otherwise are not conflicts."""
    given = {n.replace("-", "_") for n in config} | {k for k, v in vars(args).items() if v is not None}
    conflicts = []
    for name, key in _RESUME_TOP.items():
        if name in given:
            mine = option(args, config, name, None)
            if name == "strategy":
                from agents.strategies import split_gate

                mine = split_gate(mine)[0]  # "+gate" is the gate parameter, compared below
            theirs = (saved.get(key) or [None])[0] if key != "env_id" else saved.get(key)
            if not same_value(mine, theirs):
                conflicts.append(f"--{name} {mine} (checkpoint: {theirs})")
    sp_c, mp_c, wp_c, _ = parameters(args, config)
    recorded = [(sp_c, (saved.get("strategy_params") or [{}])[0]), (mp_c, saved.get("model_params") or {}),
                (wp_c, saved.get("world_params") or {})]  # fmt: skip
    for params, theirs in recorded:
        for f in dataclasses.fields(params):
            if (
                f.name in given
                and f.name in theirs
                and not same_value(getattr(params, f.name), theirs[f.name])
            ):
                conflicts.append(
                    f"{flag_of(f.name)} {getattr(params, f.name)} (checkpoint: {theirs[f.name]})"
                )
    sine = saved.get("controller")
    ctrl_flags = {"controller"} | {f.name for f in dataclasses.fields(cp)}
    if sine and "learning" in sine:  # a learnt controller: its rule and LearningParams (--ctrl-*)
        ctrl_flags = {"controller"}
        if getattr(controller, "name", None) != sine["name"] and "controller" in given:
            conflicts.append(f"--controller {getattr(controller, 'name', '?')} (checkpoint: {sine['name']})")
        for f in dataclasses.fields(lp) if lp is not None else ():
            theirs = sine["learning"].get(f.name)
            if f.name in given and not same_value(getattr(lp, f.name), theirs):
                conflicts.append(f"{flag_of(f.name)} {getattr(lp, f.name)} (checkpoint: {theirs})")
    elif sine is None and ctrl_flags & given:
        conflicts.append("the controller flags (the checkpoint's loop ran a policy)")
    if sine and "learning" not in sine and ctrl_flags & given:
        same = sine["name"] == getattr(controller, "name", None) and all(
            all(math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-12)
                for a, b in zip(map(float, sine[k]), map(float, getattr(controller, k)), strict=True))
            for k in ("amplitude", "omega", "phase")
        )  # fmt: skip
        if not same:
            conflicts.append(
                f"the controller flags ({getattr(controller, 'name', '?')}; checkpoint: {sine['name']})"
            )
    return conflicts


def flag_of(name: str) -> str:
    return "--" + name.replace("_", "-")


def same_value(mine: Any, theirs: Any) -> bool:
    """Equal as values, not as spellings: numbers (and comma lists of numbers) compared as floats."""
    if mine == theirs:
        return True
    try:
        a, b = (_numbers(v) for v in (mine, theirs))
    except (TypeError, ValueError):
        return False
    return len(a) == len(b) and all(x == y for x, y in zip(a, b, strict=True))


def _numbers(value: Any) -> list[float]:
    if isinstance(value, bool) or value is None:
        raise TypeError("not a number")
    if isinstance(value, str):
        return [float(p) for p in value.replace(";", ",").split(",") if p.strip()]
    if isinstance(value, (list, tuple)):
        return [float(v) for v in value]
    return [float(value)]


def canonical_numbers(text: str) -> str:
    """A comma list of numbers in one spelling (``"1.0,1.0"``, ``"1,1"`` -> ``"1,1"``; ``62.830`` ->
    ``62.83``), so equal values give equal resume keys; text that is not numbers is returned as it is."""
    try:
        values = _numbers(text)
    except ValueError:
        return text
    out = []
    for v in values:
        r = repr(v + 0.0)  # -0.0 -> 0.0
        out.append(r[:-2] if r.endswith(".0") else r)
    return ",".join(out)


RUN_CHUNK = 20_000  # steps per loop.run call: a Ctrl-C/SIGTERM stops at the end of the current chunk


def _run(args: argparse.Namespace, loop: Any, values: dict[str, Any], rerun: tuple[str, Any] | None) -> int:
    import signal

    log = None
    if rerun is not None:
        from agents.rerun_log import RerunLog

        writer = getattr(args, "rerun_writer", None) or WRITERS[0]
        loop.record_sensors = loop.world.n_obs > 2  # TurniIR-v0: measured vs predicted sensors, IR rays
        log = RerunLog(rerun[0], rerun[1], world=loop.world.has_pose,
                       arena_size=getattr(loop.world, "arena_size", 1.0),
                       sensors=loop.record_sensors,
                       geometry=getattr(loop.world, "geometry", None),
                       dt=world_dt(loop.world), packed=getattr(args, "rerun_packed", False),
                       background=rerun[0] == "save" and writer == "thread",  # beside the next chunk
                       process=rerun[0] == "save" and writer == "process")  # fmt: skip
    steps = values["steps"]
    start = loop.t
    label = f"{values['strategy']}/{values['learner']}"
    bar = progress_bar(steps, args.no_progress, label)
    live = log is not None and log.mode != "save"
    chunk = LIVE_CHUNK if live else RUN_CHUNK
    record = getattr(loop.controller, "record", None)  # a learnt controller: C, W and the gains too
    since = 0
    trace = loop.empty_trace(steps)
    stop: list[int] = []

    def deferred(signum: int, frame: Any) -> None:  # first signal: finish the chunk; second: now
        if stop:
            raise KeyboardInterrupt
        stop.append(signum)

    previous = {sig: signal.signal(sig, deferred) for sig in (signal.SIGINT, signal.SIGTERM)}
    done = 0
    broken = False  # a second signal stopped the loop mid-chunk: its state is not kept, the chunks are
    try:
        from turni_lab.cli.notice import first_compile

        while done < steps and not stop:
            n = min(chunk, steps - done)
            with first_compile(bar):
                loop.run(n, trace=trace, offset=done, progress=bar.update)
            if log is not None:
                log.log_trace(trace, start=start, steps=slice(done, done + n))
                if record is not None:
                    from agents.rerun_log import log_controller

                    since = log_controller(log, record(), since=since)
            done += n
    except KeyboardInterrupt:  # a second signal within a chunk: the loop's state is mid-step, not kept
        broken = True
    finally:
        for sig in previous:  # the files below are written whatever signal comes now
            signal.signal(sig, lambda signum, frame: stop.append(signum))
        bar.close()
        if log is not None:
            log.close()
            if log.path is not None:
                print(f"rerun recording: {log.path}")
    try:
        if done < steps:
            trace = trace.head(done)
            how = "interrupted twice: the current chunk is dropped" if broken else "interrupted"
            print(f"\nturni run: {how} at step {start + done} ({done} of {steps} steps); keeping what ran",
                  file=sys.stderr)  # fmt: skip
        if done == 0:
            print("turni run: nothing ran, nothing written", file=sys.stderr)
            return 130
        code = _report(args, loop, trace, values, start, start + done, checkpoint_ok=not broken)
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return 130 if done < steps else code


def _report(
    args: argparse.Namespace,
    loop: Any,
    trace: Any,
    values: dict[str, Any],
    start: int,
    end: int,
    checkpoint_ok: bool = True,
) -> int:
    """Print the second-half averages; write trace, summary, config and checkpoint (each atomically).
    ``end``: the step after the last one kept; ``checkpoint_ok`` False after a loop stopped mid-step."""
    import numpy as np

    from agents import checkpoint
    from agents.compare import COLUMNS
    from agents.storage import savez, write_json
    from agents.summary import aggregate, pose_measures, rows, summarize
    from turni_lab.cli.params import provenance, write_config

    pose = pose_measures(trace, getattr(loop.world, "arena_size", None))  # coverage, contacts
    summary = aggregate(rows(summarize(trace, loop.model.finite()), loop.seeds, pose))
    print(f"{values['env']}, controller {values['controller']}, steps {start}..{end - 1} "
          f"(second-half averages)")  # fmt: skip
    for key, name in COLUMNS:
        print(f"  {name:9s} {summary[key]:.4g}")
    if pose:
        print(f"  coverage {summary['coverage']:.3g} of the 10 x 10 cells, {summary.get('contacts', 0):.0f} "
              f"contacts ({summary.get('contacts_per_1000', 0):.3g} per 1000 steps), whole run")  # fmt: skip
    if loop.model.linear and loop.model.n_in == loop.model.n_obs == 2:  # W of eq. 6.3
        print(f"  W = {np.array2string(loop.model.matrix()[0], precision=4)}")
    record = getattr(loop.controller, "record", None)  # a learnt controller's C, W and gains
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
        params = values["parameters"]
        savez(out / "trace.npz", compress=False, **trace.arrays())  # float32; see agents.compare.save_traces
        label = f"{values['strategy']}/{values['learner']} seed {values['seed']}"
        doc = {"label": label, **summary, "first_step": start, "last_step": end - 1,
               "resumed_from": args.resume, "parameters": params, **provenance()}  # fmt: skip
        write_json(out / "summary.json", doc)
        write_config(out, params, "run")
        print(f"wrote {out / 'trace.npz'}, {out / 'summary.json'} and {out / 'config.toml'}")
    if args.checkpoint and not checkpoint_ok:
        print(f"turni run: no checkpoint written ({args.checkpoint}): the loop stopped mid-step",
              file=sys.stderr)  # fmt: skip
    elif args.checkpoint:
        print(f"checkpoint: {checkpoint.save(loop, args.checkpoint)}")
    return 0


def run_parameters(loop: Any, values: dict[str, Any], resume: str | None = None) -> dict[str, Any]:
    """Every parameter of the run as the flat keys of ``--config`` (from the loop's recorded config),
    the learnt controller's LearningParams and the checkpoint it resumes (``resume``) included."""
    c = loop.config
    params = {k: values[k] for k in ("env", "controller", "strategy", "learner", "seed", "steps")}
    for part in ("model_params", "world_params"):
        params.update(c.get(part) or {})
    params.update((c.get("strategy_params") or [{}])[0])
    sine = c.get("controller")
    if values.get("controller_params") is not None:  # a fresh run: the flags as given
        params.update(values["controller_params"])
        params.update(values.get("learning_params") or {})
    elif sine and "learning" in sine:  # a resumed learnt controller: its rule's parameters
        params.update(sine["learning"])
    elif sine:  # a resumed run: the checkpoint's controller (periods from its frequencies)
        params["omega"] = float(sine["omega"][0])
        if sine["name"] == "sine":
            params.update(amplitude=",".join(repr(float(a)) for a in sine["amplitude"]),
                          period=",".join(repr(2 * math.pi / float(w)) for w in sine["omega"]),
                          phase=",".join(repr(float(p)) for p in sine["phase"]))  # fmt: skip
    if resume is not None:
        params["resume"] = str(resume)
    return params
