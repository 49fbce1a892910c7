"""docs/recordings.md's schema table against real recordings of turni run / train / enjoy, read back
with rerun's own reader (rerun.chunk.RrdReader via agents.rerun_log.read_recording): every entity the
table lists where its condition holds is there, with its archetype, values per step and timelines, and
nothing else is."""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np
import pytest

from agents.rerun_log import read_recording

ROOT = Path(__file__).resolve().parents[2]
ARCHETYPE_COLUMN = {"Scalars": "Scalars:scalars", "LineStrips2D": "LineStrips2D:strips",
                    "Arrows2D": "Arrows2D:vectors", "Points2D": "Points2D:positions",
                    "Tensor": "Tensor:data"}  # fmt: skip


def schema() -> list[dict[str, object]]:
    """The rows of the table: entity, archetype, values per step, written by, condition."""
    rows = []
    for line in (ROOT / "docs" / "recordings.md").read_text().splitlines():
        m = re.match(r"\| `([^`]+)` \|([^|]+)\|([^|]+)\|([^|]*)\|", line)
        if m:
            entity, kind, by, when = (g.strip() for g in m.groups())
            archetype, _, count = (p.strip() for p in kind.partition(","))
            rows.append({"entity": entity, "archetype": archetype, "count": count,
                         "by": {b.strip() for b in by.split(",")}, "when": when})  # fmt: skip
    return rows


def turni(*args: str, cwd: Path) -> None:
    """The command in this process (as `turni ...` runs it, without a new interpreter's imports)."""
    from turni_lab.cli.cli import main

    here = Path.cwd()
    os.chdir(cwd)
    try:
        assert main(list(args)) == 0, args
    finally:
        os.chdir(here)


@pytest.fixture(scope="module")
def recordings(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[Path, str, set[str]]]:
    """name -> (recording, command, the conditions that hold)."""
    d = tmp_path_factory.mktemp("rrd")
    quick = ("--steps", "120", "--no-progress")
    turni(
        "run", "--env", "TurniLinear-v0", "--strategy", "farlimit", *quick, "--rerun-save", "lin.rrd", cwd=d
    )
    turni("run", "--env", "Turni-v0", "--strategy", "faradapt", *quick, "--rerun-save", "robot.rrd", cwd=d)
    turni("run", "--env", "TurniIR-v0", "--model-inputs", "action+obs", "--hidden", "4", "--controller",
          "braitenberg", "--strategy", "middle", *quick, "--rerun-save", "ir.rrd", cwd=d)  # fmt: skip
    turni("run", "--env", "TurniLinear-v0", "--controller", "homeokinesis", "--strategy", "passive", *quick,
          "--rerun-save", "learnt.rrd", cwd=d)  # fmt: skip
    out = {
        "run linear": (d / "lin.rrd", "run", {"world model", "strategy", "threshold"}),
        "run robot": (d / "robot.rrd", "run", {"world model", "strategy", "threshold", "robot"}),
        "run ir": (d / "ir.rrd", "run", {"world model", "strategy", "robot", "sensors"}),
        "run learnt": (d / "learnt.rrd", "run", {"world model", "strategy", "learnt controller"}),
    }
    if importlib_util_find("stable_baselines3"):
        rl = ("--eval-freq", "0", "--no-progress", "--n-steps", "64", "--batch-size", "64")
        turni("train", "--env", "Turni-v0", "--env-kwargs", "task:forward", "--intrinsic", "shift",
              "--strategy", "faradapt", "--steps", "128", *rl, "--rerun-save", "train.rrd", "--out", "t",
              cwd=d)  # fmt: skip
        turni("enjoy", "--model", "t", "--steps", "40", "--rerun-save", "enjoy.rrd", cwd=d)
        turni("train", "--env", "TurniLinear-v0", "--steps", "64", *rl, "--rerun-save", "plain.rrd",
              "--out", "p", cwd=d)  # fmt: skip
        out["train"] = (d / "train.rrd", "train", {"world model", "strategy", "threshold", "robot"})
        out["enjoy"] = (d / "enjoy.rrd", "enjoy", {"world model", "strategy", "threshold", "robot"})
        out["train, no world model"] = (d / "plain.rrd", "train", set())
    return out


def importlib_util_find(name: str) -> bool:
    import importlib.util

    return importlib.util.find_spec(name) is not None


def _expected(rows: list[dict], command: str, conditions: set[str]) -> list[dict]:
    return [r for r in rows if command in r["by"] and (not r["when"] or r["when"] in conditions)]


def _matches(pattern: str, entity: str) -> bool:
    return re.fullmatch(re.escape(pattern).replace(re.escape("<name>"), r"[A-Za-z0-9_]+"), entity) is not None


@pytest.mark.parametrize("name", ["run linear", "run robot", "run ir", "run learnt", "train", "enjoy",
                                  "train, no world model"])  # fmt: skip
def test_a_recording_holds_exactly_the_schema(recordings, name: str) -> None:
    if name not in recordings:
        pytest.skip("needs the rl extra")
    path, command, conditions = recordings[name]
    data = {e: d for e, d in read_recording(path).items() if not e.startswith("__")}
    rows = _expected(schema(), command, conditions)
    for row in rows:
        found = [e for e in data if _matches(str(row["entity"]), e)]
        assert found, f"{name}: {row['entity']} is missing"
        for entity in found:
            info = data[entity]
            assert ARCHETYPE_COLUMN[str(row["archetype"])] in info["components"], (name, entity)
            if row["count"] == "static":
                assert info["static"], (name, entity)
                continue
            timelines = {"step", "time"} if "robot" in conditions else {"step"}
            assert info["timelines"] == timelines, (name, entity, info["timelines"])
            if row["archetype"] == "Scalars":
                values = info["values"]
                width = 1 if values.ndim == 1 else values.shape[1]
                assert str(width) == row["count"] or (row["count"] == "n motors" and width == 2), (
                    name,
                    entity,
                )
                assert np.isfinite(values).any(), (name, entity)
                if "robot" in conditions:
                    np.testing.assert_allclose(info["time"], 0.1 * info["step"], err_msg=entity)  # dt = 0.1 s
    listed = [e for e in data if any(_matches(str(r["entity"]), e) for r in rows)]
    assert sorted(listed) == sorted(data), f"{name}: not in docs/recordings.md: {set(data) - set(listed)}"
