"""Figures a reader can read: the overlap check of turni_lab.experiments.plotting, applied to the
compare figure (with its overview panel) and to turni train's curve.png."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from turni_lab.experiments.plotting import finish, new_figure, text_overlaps

ROOT = Path(__file__).resolve().parents[2]


def test_the_overlap_check_finds_overlaps_and_passes_a_clean_figure() -> None:
    fig, axes = new_figure(1, 2)
    for ax in axes[0]:
        ax.plot([0, 1], [0, 1])
        ax.set_xlabel("x")
        ax.set_title("a panel's title")
    finish(fig, "a figure title long enough to reach the panels' titles if it were not kept above them")
    assert text_overlaps(fig) == []
    axes[0, 0].text(0.5, 0.5, "here", transform=axes[0, 0].transAxes)
    axes[0, 0].text(0.51, 0.5, "there", transform=axes[0, 0].transAxes)
    assert ("here", "there") in text_overlaps(fig)
    crowded, ax = new_figure(1, 1, width=1.5)
    ax[0, 0].set_xticks(range(30), [f"label {k}" for k in range(30)])  # tick labels on top of each other
    assert text_overlaps(crowded)


@pytest.fixture(scope="module")
def compare_entries(tmp_path_factory: pytest.TempPathFactory) -> list[dict]:
    out = tmp_path_factory.mktemp("cmp")
    runs = "passive/backprop,middle/backmodel,farlimit/backmodel,faradapt/backmodel,middle+gate/backmodel"
    res = subprocess.run([sys.executable, "-m", "turni_lab", "compare", "--runs", runs, "--seeds", "4",
                          "--steps", "600", "--no-figures", "--no-progress", "--out", str(out)],
                         capture_output=True, text=True, timeout=600, cwd=out)  # fmt: skip
    assert res.returncode == 0, res.stderr
    return json.loads((out / "summary.json").read_text())["runs"]


def test_the_compare_figure_opens_with_every_pair_side_by_side_and_no_text_overlaps(compare_entries) -> None:
    from turni_lab.experiments.chapter6.panels import final_det, pairs_figure

    fig = pairs_figure(compare_entries, "TurniLinear-v0, controller turni")
    overview = fig.axes[0]
    assert "every strategy/learner pair" in overview.get_title()
    assert [t.get_text() for t in overview.get_xticklabels()] == [e["label"] for e in compare_entries]
    from matplotlib.collections import PathCollection

    from agents.compare import load_traces

    scatters = [c for c in overview.collections if isinstance(c, PathCollection)]
    dots = np.concatenate([c.get_offsets()[:, 1] for c in scatters])
    finals = np.concatenate([final_det(load_traces(e["traces"])) for e in compare_entries])
    np.testing.assert_allclose(np.sort(dots), np.sort(finals))  # every seed of every pair, once
    assert len(fig.axes) == 1 + 2 * len(compare_entries)
    assert text_overlaps(fig) == []
    title = fig._suptitle.get_window_extent(fig.canvas.get_renderer())
    assert all(title.y0 >= ax.title.get_window_extent().y1 - 1 for ax in fig.axes if ax.get_title())


def test_the_training_curve_has_one_line_per_env_and_readable_ticks() -> None:
    from agents.rl.callbacks import curve_figure

    rng = np.random.default_rng(0)
    envs = np.tile(np.arange(4), 25)
    steps = np.sort(rng.integers(1000, 100_000, envs.size))
    curve = {"env": "Turni-v0", "algo": "ppo", "intrinsic": "shift",
             "window_steps": list(range(1000, 100_001, 1000)), "reward_per_step": list(rng.normal(size=100)),
             "task_reward_per_step": list(rng.normal(size=100)), "steps": steps.tolist(),
             "returns": rng.normal(-100, 30, envs.size).tolist(),
             "task_returns": rng.normal(-120, 30, envs.size).tolist(),
             "envs": envs.tolist()}  # fmt: skip
    fig = curve_figure(curve)
    returns_ax = fig.axes[1]
    solid = [line for line in returns_ax.get_lines() if line.get_linestyle() == "-"]
    assert len(solid) == 4 and all(len(line.get_xdata()) == 25 for line in solid)  # one line per env
    assert text_overlaps(fig) == []
    labels = [t.get_text() for t in returns_ax.get_xticklabels() if t.get_text()]
    assert any(label.endswith("k") for label in labels)  # 20k, not 20000
