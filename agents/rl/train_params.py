"""The parameters of ``turni train`` (:class:`TrainParams`, the flags) and their translation to SB3.

``TrainParams`` checks kinds and ranges where it is made (a TOML value of the wrong kind names the
field); :func:`algo_kwargs` maps the flags onto the SB3 constructor; :func:`algo_class` and
:func:`require_sb3` import SB3 lazily, :func:`set_threads` sets torch's threads.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import typing
from dataclasses import dataclass, field
from typing import Any

from agents.rl import INSTALL
from agents.rl.wrappers import CuriosityParams
from agents.strategies import GATE, STRATEGIES
from agents.world import ENVS

ALGOS = ("ppo", "a2c", "sac", "td3")
ON_POLICY = ("ppo", "a2c")  # rollouts of n_steps per env; the others keep a replay buffer
DEVICES = ("cpu", "auto", "cuda")
VEC = ("auto", "native", "dummy", "subproc")


def require_sb3() -> Any:
    """The stable_baselines3 module; a missing extra names the pip install that fixes it."""
    try:
        import stable_baselines3
    except ImportError as err:  # pragma: no cover - the rl extra is installed in CI
        raise ImportError(f"stable-baselines3 and torch are needed for RL: {INSTALL}") from err
    return stable_baselines3


def set_threads(threads: int) -> None:
    """torch.set_num_threads(threads) (1 by default everywhere in turni)."""
    import torch

    torch.set_num_threads(int(threads))


@dataclass
class TrainParams:
    """One SB3 training run (the flags of ``turni train``)."""

    env: str = field(
        default="Turni-v0",
        metadata={"help": f"a registered Gymnasium env id (turni's: {', '.join(ENVS)})."},
    )
    algo: str = field(default="ppo", metadata={"help": f"SB3 algorithm, one of {', '.join(ALGOS)}."})
    steps: int = field(
        default=100_000,
        metadata={
            "help": "env steps to train, at least: SB3 finishes the rollout it started (PPO: whole "
            "rollouts of n_steps x n_envs), the outputs report the real count.",
            "range": "[1, inf)",
        },
    )
    seed: int = field(default=0, metadata={"help": "seed of the agent and the envs.", "range": "[0, 2**32)"})
    n_envs: int = field(
        default=1, metadata={"help": "envs stepped together (SB3 VecEnv).", "range": "[1, 256]"}
    )
    vec: str = field(
        default="auto",
        metadata={
            "help": "vectorisation: 'native' (the env's own Gymnasium vector env through agents.rl.to_sb3; "
            "not with --intrinsic/--strategy), 'dummy' (SB3 DummyVecEnv), 'subproc' (SB3 SubprocVecEnv) "
            "or 'auto' (native when the env has one and n_envs > 1, else dummy)."
        },
    )
    intrinsic: str = field(
        default="none", metadata={"help": "intrinsic reward: 'shift' (||v||, §5.1), 'error' or 'none'."}
    )
    intrinsic_coef: float = field(
        default=1.0, metadata={"help": "scale of the intrinsic reward.", "range": "[0, inf)"}
    )
    intrinsic_clip: float = field(
        default=10.0, metadata={"help": "clip of the intrinsic reward; 0 = none.", "range": "[0, inf)"}
    )
    task_reward: bool = field(
        default=True, metadata={"help": "keep the env's task reward besides the intrinsic."}
    )
    strategy: str = field(
        default="",
        metadata={
            "help": "if set, the policy is the restricted controller of this strategy "
            f"({', '.join(STRATEGIES)}; the suffix {GATE} adds the remedy, = --gate)."
        },
    )
    # SB3 hyperparameters; 0 = SB3's default for the algorithm (ent_coef's default is 0 anyway)
    learning_rate: float = field(
        default=0.0, metadata={"help": "SB3 learning_rate; 0 = SB3's default.", "range": "[0, inf)"}
    )
    n_steps: int = field(
        default=0,
        metadata={
            "help": "PPO/A2C rollout length per env; 0 = SB3's default (PPO 2048, A2C 5).",
            "range": "[0, inf)",
        },  # fmt: skip
    )
    batch_size: int = field(
        default=0, metadata={"help": "minibatch size; 0 = SB3's default.", "range": "[0, inf)"}
    )
    n_epochs: int = field(
        default=0, metadata={"help": "PPO epochs per rollout; 0 = SB3's default (10).", "range": "[0, inf)"}
    )
    gamma: float = field(
        default=0.0,
        metadata={"help": "SB3's gamma, the RL discount factor; 0 = SB3's default (0.99). (The world model's "
                  "partial shift ratio is --model-gamma.)", "range": "[0, 1]"},
    )  # fmt: skip
    ent_coef: float = field(
        default=0.0, metadata={"help": "PPO/A2C entropy coefficient.", "range": "[0, inf)"}
    )
    net_arch: str = field(
        default="", metadata={"help": "hidden sizes of the MLPs, e.g. '64,64' (default: SB3's)."}
    )
    eval_freq: int = field(
        default=25_000,
        metadata={
            "help": "evaluate the deterministic policy every this many env steps (SB3 EvalCallback, "
            "rl-zoo3's default) and keep a checkpoint; 0 = never.",
            "range": "[0, inf)",
        },
    )
    eval_episodes: int = field(
        default=5, metadata={"help": "episodes per evaluation (on a separate env).", "range": "[1, inf)"}
    )
    eval_max_steps: int = field(
        default=1000,
        metadata={
            "help": "steps of an evaluation episode at most (TurniLinear-v0's episodes are 20,000 steps: "
            "evaluating them would cost more than training); 0 = the env's own limit.",
            "range": "[0, inf)",
        },
    )
    save_freq: int = field(
        default=0,
        metadata={
            "help": "save a checkpoint (SB3 CheckpointCallback, checkpoints/) every this many env steps; "
            "0 = with every evaluation (--eval-freq), -1 = never (rl-zoo3's default).",
            "range": "[-1, inf)",
        },
    )
    save_replay_buffer: bool = field(
        default=False,
        metadata={"help": "also write replay_buffer.pkl (SAC, TD3), which -i/--trained-agent continues."},
    )
    tensorboard_log: str = field(
        default="",
        metadata={"help": "TensorBoard log folder (SB3's tensorboard_log: runs <ALGO>_<N> under it); "
                  "'' = none (DIR/logs/ gets TensorBoard files anyway)."},
    )  # fmt: skip
    trained_agent: str = field(
        default="",
        metadata={"help": "continue this trained agent (a turni train folder or its model.zip; SB3's load, "
                  "a pickle: only files you trust), with its replay buffer where it has one."},
    )  # fmt: skip
    log_interval: int = field(
        default=-1,
        metadata={"help": "SB3's log_interval (rollouts for PPO/A2C, episodes for SAC/TD3) between two rows "
                  "of logs/progress.csv; -1 = the algorithm's default.", "range": "[-1, inf)"},
    )  # fmt: skip
    device: str = field(
        default="cpu", metadata={"help": f"torch device, one of {', '.join(DEVICES)} (small MLPs: cpu)."}
    )
    verbose: int = field(
        default=0,
        metadata={"help": "SB3's verbosity: 0 none (the progress bar and the summary), 1 training tables "
                  "(rl-zoo3's default), 2 debug.", "range": "[0, 2]"},
    )  # fmt: skip
    threads: int = field(
        default=1, metadata={"help": "torch threads (1 is fastest for small MLPs).", "range": "[1, 64]"}
    )
    progress: bool = field(default=True, metadata={"help": "show a tqdm progress bar."})

    def __post_init__(self) -> None:
        check_types(self)
        for name, value, allowed in (("algo", self.algo, ALGOS), ("vec", self.vec, VEC),
                                     ("device", self.device, DEVICES)):  # fmt: skip
            if value not in allowed:
                close = difflib.get_close_matches(str(value), allowed, n=1)
                hint = f" (did you mean {close[0]!r}?)" if close else ""
                raise ValueError(f"{name} must be one of {allowed}, got {value!r}{hint}")
        if self.steps < 1:
            raise ValueError(f"steps must be an integer >= 1, got {self.steps}")
        if not 0 <= self.seed < 2**32:
            raise ValueError(f"seed must be an integer in [0, 2**32), got {self.seed}")
        if not 1 <= self.n_envs <= 256:
            raise ValueError(f"n_envs must be an integer in [1, 256], got {self.n_envs}")
        for name in ("learning_rate", "n_steps", "batch_size", "n_epochs", "ent_coef", "eval_freq",
                     "eval_max_steps"):  # fmt: skip
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be a finite number >= 0 (0 = SB3's default), got {value}")
        if not (math.isfinite(self.gamma) and 0 <= self.gamma <= 1):
            raise ValueError(f"gamma must be in [0, 1] (0 = SB3's default), got {self.gamma}")
        for name in ("save_freq", "log_interval"):
            if getattr(self, name) < -1:
                raise ValueError(f"{name} must be an integer >= -1, got {getattr(self, name)}")
        if not 0 <= self.verbose <= 2:
            raise ValueError(f"verbose must be 0, 1 or 2, got {self.verbose}")
        if self.eval_episodes < 1:
            raise ValueError(f"eval_episodes must be an integer >= 1, got {self.eval_episodes}")
        if not 1 <= self.threads <= 64:
            raise ValueError(f"threads must be an integer in [1, 64], got {self.threads}")
        CuriosityParams(intrinsic=self.intrinsic, coef=self.intrinsic_coef, clip=self.intrinsic_clip)
        if self.net_arch:
            parse_net_arch(self.net_arch)

    @classmethod
    def from_run(cls, train: dict[str, Any]) -> TrainParams:
        """The parameters recorded in a run.json (``discount``, the discount's name before it was
        ``gamma``, read as ``gamma``)."""
        values = dict(train)
        if "discount" in values:
            values.setdefault("gamma", values.pop("discount"))
        return cls(**values)

    def curiosity(self) -> CuriosityParams:
        return CuriosityParams(
            intrinsic=self.intrinsic,
            coef=self.intrinsic_coef,
            task_reward=self.task_reward,
            clip=self.intrinsic_clip,
        )

    def wrapped(self) -> bool:
        """True if every env carries a wrapper of its own (curiosity or strategy)."""
        return self.intrinsic != "none" or bool(self.strategy)


def check_types(obj: Any) -> None:
    """TypeError naming the field when a dataclass field holds a value of the wrong kind (e.g. from
    TOML: ``learning_rate = "fast"``); ints are accepted for float fields and converted."""
    hints = typing.get_type_hints(type(obj))
    for f in dataclasses.fields(obj):
        tp, value = hints[f.name], getattr(obj, f.name)
        if tp is float and isinstance(value, int) and not isinstance(value, bool):
            object.__setattr__(obj, f.name, float(value))
            continue
        kinds = {bool: (bool,), int: (int,), float: (float,), str: (str,)}.get(tp)
        if kinds is None:
            continue
        if not isinstance(value, kinds) or (tp is int and isinstance(value, bool)):
            what = {bool: "a boolean", int: "an integer", float: "a number", str: "a string"}[tp]
            raise TypeError(f"{f.name} must be {what}, got {value!r}")


def parse_net_arch(text: str) -> list[int]:
    try:
        sizes = [int(part) for part in text.split(",") if part.strip()]
    except ValueError as err:
        raise ValueError(f"net_arch must be comma-separated integers like '64,64', got {text!r}") from err
    if not sizes or min(sizes) < 1:
        raise ValueError(f"net_arch must be comma-separated integers >= 1 like '64,64', got {text!r}")
    return sizes


def algo_class(algo: str) -> Any:
    sb3 = require_sb3()
    return {"ppo": sb3.PPO, "a2c": sb3.A2C, "sac": sb3.SAC, "td3": sb3.TD3}[algo]


def algo_kwargs(params: TrainParams, hyperparams: dict[str, Any] | None = None) -> dict[str, Any]:
    """SB3 constructor kwargs: the flags that are set, then ``hyperparams`` (key:value) on top."""
    names = {"learning_rate": "learning_rate", "gamma": "gamma"}
    if params.algo != "a2c":  # A2C has no minibatches
        names["batch_size"] = "batch_size"
    if params.algo in ON_POLICY:
        names.update({"n_steps": "n_steps", "ent_coef": "ent_coef"})
    if params.algo == "ppo":
        names["n_epochs"] = "n_epochs"
    kwargs = {sb3: getattr(params, ours) for ours, sb3 in names.items() if getattr(params, ours) != 0}
    if params.net_arch:
        kwargs["policy_kwargs"] = {"net_arch": parse_net_arch(params.net_arch)}
    kwargs.update(hyperparams or {})
    return kwargs
