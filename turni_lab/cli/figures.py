"""Reproduce the thesis's figures of one chapter as PNGs, with a report.md of claims and measurements.

Chapter 4: Figs 4.10-4.21 (n-Parity, Encoder, Square); chapter 5: Figs 5.2-5.4 (PROPSELECTION,
queries); chapter 6: the sensorimotor-loop figures (experiments.chapter6). Sweeps are resumable: run
the same command again after an interruption and finished configurations are not redone.
"""

from __future__ import annotations

import argparse
import importlib
import sys
import time

HELP = "reproduce the thesis's figures and write a report"
CHAPTERS = {
    4: "turni_lab.experiments.chapter4",
    5: "turni_lab.experiments.chapter5",
    6: "turni_lab.experiments.chapter6",
    "robot": "turni_lab.experiments.robot",  # the world-model benchmark: TurniIR-v0, TurniLinear-v0 (19)
    "bootstrap": "turni_lab.experiments.bootstrap",  # issue 11: controller and model learnt together
    "bodies": "turni_lab.experiments.bodies",  # issue 18: Gymnasium's continuous-control bodies
}


def _chapter(text: str) -> int | str:
    """4, 5, 6 as numbers, any other name as given (checked in main)."""
    return int(text) if text.strip().isdigit() else text.strip().lower()


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--chapter",
        type=_chapter,
        default=None,
        help="4, 5, 6, robot (TurniIR-v0, Fig. 6.1's robot), bootstrap (learnt controllers) or bodies "
        "(Gymnasium's continuous-control envs, the mujoco extra); required",
    )
    parser.add_argument("--out", default=None, help="output folder (PNGs, report.md, runs/; required)")
    parser.add_argument(
        "--quick", action="store_true", default=None, help="tiny grids, caps and seeds: a smoke run"
    )
    parser.add_argument(
        "--config",
        metavar="FILE",
        default=None,
        help="TOML file of these options (e.g. OUT/config.toml; the command line wins)",
    )
    parser.add_argument(
        "--seeds", type=int, default=None, help="runs per configuration. Default: 25 (thesis)."
    )
    parser.add_argument("--first-seed", type=int, default=None, metavar="K",
                        help="chapters 6 and robot: the seeds K .. K+N-1 (the chapter's runs and the "
                        "basin map; robot: the reporting seeds; a held-out run is one flag). "
                        "Default: 0.")  # fmt: skip
    parser.add_argument("--backend", default=None,
                        help="process (default), ray (a local Ray's services listen on all network "
                        "interfaces) or inline")  # fmt: skip
    parser.add_argument(
        "--workers", type=int, default=None, help="parallel workers (default: os.cpu_count())"
    )
    parser.add_argument(
        "--finished-only",
        action="store_true",
        default=None,
        help="run nothing: figures and report from the configurations already finished in OUT/runs (4, 5)",
    )
    parser.add_argument(
        "--sb3",
        action="store_true",
        default=None,
        help="chapter 6: also compare the strategies with PPO curiosity and random actions "
        "(experiments.rl_compare, the rl extra; ~6 min per env) into OUT/sb3, the report's last section; "
        "robot: PPO on each curiosity reward (ppo, ppo@error) as methods of the benchmark",
    )
    parser.add_argument(
        "--basins",
        action="store_true",
        default=None,
        help="chapter 6: also run (or resume) the basin map, which seeds end wrong-signed (100 seeds x "
        "20,000 steps per strategy and cell, ~5 min on 2 cores) into OUT/basins. Without it the report "
        "shows the cells already finished there, or says how to run it",
    )
    parser.add_argument("--force", action="store_true",
                        help="write into an --out folder that holds another command's results")  # fmt: skip
    robot = parser.add_argument_group("--chapter robot (the world-model benchmark, issue 19)")
    robot.add_argument("--methods", default=None,
                       help="comma-separated methods, e.g. passive,far@rho=0.2,eps_random@0.1 "
                       "(default: all)")  # fmt: skip
    robot.add_argument("--test-sets", default=None,
                       help="comma-separated test sets of the figures: on_policy, off_policy, jacobian "
                       "(default: all)")  # fmt: skip
    robot.add_argument("--probes", type=int, default=None,
                       help="transitions per test set and seed (default 500; --quick 40)")  # fmt: skip
    robot.add_argument("--eps", default=None, help="comma-separated extra eps values of eps-random in [0, 1]")


ROBOT_OPTIONS = ("methods", "test_sets", "probes", "eps")
OPTIONS = {"chapter": (object, ...), "out": (str, ...), "quick": (bool, False), "seeds": (int, 25),
           "first_seed": (int, 0), "backend": (str, "process"), "workers": (int, None),
           "finished_only": (bool, False), "sb3": (bool, False), "basins": (bool, False),
           "force": (bool, False), "methods": (str, None), "test_sets": (str, None), "probes": (int, None),
           "eps": (str, None)}  # fmt: skip


def robot_options(args: argparse.Namespace) -> dict[str, object]:
    """The robot chapter's options as its main() takes them; UsageError (exit 2) on bad input."""
    from turni_lab.cli.params import UsageError
    from turni_lab.experiments.robot import FULL, QUICK, check_options

    def items(text: str | None) -> list[str] | None:
        return None if text is None else [t.strip() for t in str(text).split(",") if t.strip()]

    eps = items(args.eps)
    try:
        eps_values = None if eps is None else [float(e) for e in eps]
    except ValueError:
        raise UsageError(f"--eps must be comma-separated numbers in [0, 1], got {args.eps!r}") from None
    out = {"first_seed": args.first_seed, "methods": items(args.methods), "test_sets": items(args.test_sets),
           "probes": args.probes, "eps": eps_values}  # fmt: skip
    seeds = min(args.seeds, int((QUICK if args.quick else FULL)["max_seeds"]))  # robot.main caps them so
    check_options(**out, seeds=seeds)  # type: ignore[arg-type]
    return out


def main(args: argparse.Namespace) -> int:
    from turni_lab.cli.params import apply_config, check_output

    apply_config(args, OPTIONS)  # UsageError: one line, exit 2 (turni_lab.cli.cli)
    args.out = check_output(args.out, "--out", "dir")
    args.chapter = _chapter(str(args.chapter))
    if args.chapter not in CHAPTERS:
        print(
            "turni figures: error: --chapter must be one of 4, 5, 6, robot, bootstrap, bodies, "
            f"got {args.chapter}",
            file=sys.stderr,
        )
        return 2
    if args.seeds < 1:
        print(f"turni figures: error: --seeds must be >= 1, got {args.seeds}", file=sys.stderr)
        return 2
    if args.first_seed < 0:
        print(f"turni figures: error: --first-seed must be >= 0, got {args.first_seed}", file=sys.stderr)
        return 2
    if args.first_seed and args.chapter not in (6, "robot"):
        print(f"turni figures: error: --first-seed is for chapters 6 and robot, got --chapter {args.chapter}",
              file=sys.stderr)  # fmt: skip
        return 2
    if args.backend not in ("process", "ray", "inline"):
        print(
            f"turni figures: error: --backend must be process, ray or inline, got {args.backend!r}",
            file=sys.stderr,
        )
        return 2
    if args.workers is not None and args.workers < 1:
        print(f"turni figures: error: --workers must be >= 1, got {args.workers}", file=sys.stderr)
        return 2
    if args.sb3 and args.chapter not in (6, "robot"):
        print(f"turni figures: error: --sb3 is for chapter 6, got --chapter {args.chapter}", file=sys.stderr)
        return 2
    if args.basins and args.chapter != 6:
        print(
            f"turni figures: error: --basins is for chapter 6, got --chapter {args.chapter}", file=sys.stderr
        )
        return 2
    if args.finished_only and args.chapter not in (4, 5):
        print(f"turni figures: error: --finished-only is for chapters 4 and 5, got --chapter {args.chapter} "
              "(which reuses its finished configurations anyway)", file=sys.stderr)  # fmt: skip
        return 2
    if args.finished_only:
        from turni_lab.experiments.runner import RESULTS, read_results

        if not (args.out / "runs" / RESULTS).exists() or not read_results(args.out / "runs", repair=False):
            print(
                f"turni figures: error: --finished-only: no finished configurations in "
                f"{args.out / 'runs' / RESULTS} (run without --finished-only first)",
                file=sys.stderr,
            )
            return 2
    if args.sb3:
        from agents.rl import missing_extra

        if missing := missing_extra():
            print(f"turni figures: error: --sb3: {missing}", file=sys.stderr)
            return 2
    robot_set = [n for n in ROBOT_OPTIONS if getattr(args, n) not in (None, 0) and args.chapter != "robot"]
    if robot_set:
        flag = robot_set[0].replace("_", "-")
        print(f"turni figures: error: --{flag} is for --chapter robot, got --chapter {args.chapter}",
              file=sys.stderr)  # fmt: skip
        return 2
    robot_kwargs = robot_options(args) if args.chapter == "robot" else {}
    name = CHAPTERS[args.chapter]
    try:
        module = importlib.import_module(name)
    except ModuleNotFoundError as err:
        if err.name != name:
            raise
        print(
            f"turni figures: error: chapter {args.chapter} is not available ({name} is missing)",
            file=sys.stderr,
        )
        return 2
    from agents.storage import FolderClaim
    from turni_lab.cli.params import UsageError

    try:
        claim = FolderClaim(args.out, "figures", force=args.force)
    except ValueError as err:
        raise UsageError(str(err)) from None
    start = time.perf_counter()
    from turni_lab.cli.params import write_config

    if not args.finished_only:
        write_config(args.out, {n: getattr(args, n) for n in OPTIONS if n not in ("out", "force")}, "figures")
    kwargs = {"quick": args.quick, "seeds": args.seeds, "backend": args.backend, "workers": args.workers}
    if args.chapter in (4, 5):
        kwargs.update(finished_only=args.finished_only)
    else:
        kwargs.update(sb3=args.sb3, **robot_kwargs)
        if args.chapter == 6:
            kwargs.update(basins=args.basins, first_seed=args.first_seed)
    try:
        report = module.main(args.out, **kwargs)
    except KeyboardInterrupt:
        return 130
    except ImportError as err:  # e.g. the ray extra
        print(f"turni figures: error: {err}", file=sys.stderr)
        return 2
    claim.release()
    print(f"chapter {args.chapter}: wrote {report} in {time.perf_counter() - start:.0f} s", file=sys.stderr)
    return 0
