"""turni_lab/cli/params.py: flags built from parameter dataclasses, TOML configs, and the top-level CLI."""

import argparse
import dataclasses
import re
import subprocess
import sys

import pytest

from turni_lab.cli.cli import COMMANDS
from turni_lab.cli.params import add_dataclass_arguments, dataclass_from_args, load_config


@dataclasses.dataclass
class Demo:
    alpha: float = dataclasses.field(default=0.1, metadata={"help": "mixing weight", "range": "[0, 1]"})
    max_iter: int = dataclasses.field(default=100, metadata={"help": "iterations"})
    name: str = "far"
    verbose: bool = False


def _parser(lists: bool = False) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser()
    add_dataclass_arguments(parser, Demo, lists=lists)
    return parser


def test_flags_are_kebab_case_and_documented() -> None:
    text = _parser().format_help()
    assert "--max-iter" in text
    assert "mixing weight Range [0, 1]. Default: 0.1." in " ".join(text.split())


def test_cli_overrides_config_overrides_default() -> None:
    args = _parser().parse_args(["--alpha", "0.3", "--verbose"])
    demo = dataclass_from_args(Demo, args, {"alpha": 0.2, "max-iter": 7})
    assert demo == Demo(alpha=0.3, max_iter=7, name="far", verbose=True)


def test_boolean_fields_are_switches_and_a_value_after_one_is_explained() -> None:
    """A bool field is --flag / --no-flag (BooleanOptionalAction); not given, the config or default holds;
    the old spelling ``--verbose yes`` is refused with a message saying how to write it."""
    from turni_lab.cli.cli import Parser

    assert _parser().parse_args(["--no-verbose"]).verbose is False
    unset = _parser().parse_args([])
    assert unset.verbose is None and dataclass_from_args(Demo, unset, {"verbose": True}).verbose is True
    parser = Parser(prog="turni demo")
    add_dataclass_arguments(parser, Demo)
    with pytest.raises(SystemExit) as exc:
        parser.parse_args(["--verbose", "yes"])
    assert exc.value.code == 2
    assert _parser(lists=True).parse_args(["--verbose", "true,false"]).verbose == [True, False]  # sweeps


def test_rename_gives_a_field_another_flag_and_config_key() -> None:
    parser = argparse.ArgumentParser()
    add_dataclass_arguments(parser, Demo, rename={"alpha": "demo_alpha"})
    args = parser.parse_args(["--demo-alpha", "0.4"])
    assert dataclass_from_args(Demo, args, rename={"alpha": "demo_alpha"}).alpha == 0.4
    from_config = dataclass_from_args(
        Demo, parser.parse_args([]), {"demo-alpha": 0.3}, {"alpha": "demo_alpha"}
    )
    assert from_config.alpha == 0.3


def test_every_help_list_is_the_registry_it_describes() -> None:
    """--env, --controller, --strategy, --learner (turni run/compare) and --algo, --env, --strategy
    (turni train) list every name of their registry."""
    from agents.controllers import CONTROLLERS
    from agents.learning import LEARNING_RULES
    from agents.rl.train_params import ALGOS
    from agents.strategies import STRATEGIES
    from agents.world import ENVS
    from turni_lab.cli import compare, run, train
    from worldmodels import RULES

    def helps(module) -> dict[str, str]:  # noqa: ANN001
        parser = argparse.ArgumentParser()
        module.add_arguments(parser)
        return {o: " ".join((a.help or "").split()) for a in parser._actions for o in a.option_strings}

    for module in (run, compare):
        h = helps(module)
        for flag, names in (("--env", ENVS), ("--controller", CONTROLLERS + LEARNING_RULES)):
            assert all(name in h[flag] for name in names), (module.__name__, flag, h[flag])
    h = helps(run)
    assert all(name in h["--strategy"] for name in STRATEGIES) and "+gate" in h["--strategy"]
    assert all(name in h["--learner"] for name in RULES)
    h = helps(train)
    for flag, names in (("--algo", ALGOS), ("--env", ENVS), ("--strategy", STRATEGIES)):
        assert all(name in h[flag] for name in names), (flag, h[flag])


def test_list_flags_split_on_commas() -> None:
    args = _parser(lists=True).parse_args(["--alpha", "0.1,0.2", "--max-iter", "5"])
    assert args.alpha == [0.1, 0.2]
    assert args.max_iter == [5]


def test_bad_value_names_the_flag(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        _parser(lists=True).parse_args(["--max-iter", "5,x"])
    assert exc.value.code == 2
    assert "--max-iter" in capsys.readouterr().err


def test_config_errors_name_the_file(tmp_path) -> None:
    missing = tmp_path / "nope.toml"
    with pytest.raises(ValueError, match=re.escape(f"config file {str(missing)!r} does not exist")):
        load_config(missing)
    bad = tmp_path / "bad.toml"
    bad.write_text("alpha = = 1\n")
    with pytest.raises(ValueError, match="is not valid TOML"):
        load_config(bad)
    good = tmp_path / "good.toml"
    good.write_text("alpha = 0.25\nmax-iter = 3\n")
    assert load_config(good) == {"alpha": 0.25, "max-iter": 3}


def test_turni_help_lists_every_command_and_unknown_gets_did_you_mean() -> None:
    out = subprocess.run(
        [sys.executable, "-m", "turni_lab.cli.cli", "--help"], capture_output=True, text=True
    )
    assert out.returncode == 0
    for name in COMMANDS:
        assert name in out.stdout
    bad = subprocess.run(
        [sys.executable, "-m", "turni_lab.cli.cli", "compar"], capture_output=True, text=True
    )
    assert bad.returncode == 2
    assert "Did you mean 'compare'?" in bad.stderr


def test_cli_conventions_cover_every_subcommand():
    """No prefix matching, rl-zoo3 aliases and one --progress/--no-progress spelling, for commands
    whatever way they declare the flags (run: --no-progress; train: a dataclass field --progress BOOL)."""
    import pytest as _pytest

    from turni_lab.cli import run, train
    from turni_lab.cli.cli import Parser, add_conventions

    for module in (run, train):
        parser = Parser(prog=f"turni {module.__name__}")
        module.add_arguments(parser)
        add_conventions(parser)
        args = parser.parse_args(["-n", "7", "-f", "o", "--no-progress"])
        assert args.steps == 7 and str(args.out) == "o"
        assert parser.parse_args(["--n-timesteps", "3", "--folder", "p", "--progress"]).steps == 3
        with _pytest.raises(SystemExit):
            parser.parse_args(["--ste", "5"])  # no prefix matching
    train_parser = Parser(prog="turni train")
    train.add_arguments(train_parser)
    add_conventions(train_parser)
    assert train_parser.parse_args(["--out", "o", "--no-progress"]).progress is False
    assert train_parser.parse_args(["--out", "o", "--progress"]).progress is True
