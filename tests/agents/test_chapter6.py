"""turni_lab.experiments.chapter6 end to end at a tiny budget: five figures and a report with every claim."""

from __future__ import annotations

import os

os.environ.setdefault("MPLBACKEND", "Agg")


def test_quick_chapter6_writes_figures_and_report(tmp_path):
    from turni_lab.experiments.chapter6 import main

    report = main(tmp_path, quick=True, seeds=2, backend="inline")
    text = report.read_text()
    for fig in ("6.3", "6.4", "6.5", "6.6", "6.7"):
        assert f"## Fig. {fig}" in text
        assert (tmp_path / "figures" / f"fig{fig.replace('.', '_')}.png").stat().st_size > 10_000
    verdicts = text.count("| reproduces |") + text.count("does not reproduce") + text.count("marginal (")
    assert verdicts >= 19  # every claim has a verdict (the headline mentions 'does not reproduce' too)
    assert "claims reproduce" in text and "Investigations" in text
    assert "## The strategies against PPO curiosity" in text and "--sb3" in text  # says how to add it
    assert "Not run for this report: `turni figures --chapter 6 --basins" in text  # the map is its own step


def test_basin_map_is_its_own_resumable_step_the_report_includes(tmp_path):
    from turni_lab.experiments.chapter6 import main
    from turni_lab.experiments.chapter6.report import basin_map

    text = main(tmp_path, quick=True, seeds=2, backend="inline", basins=True).read_text()
    assert "### The basin map" in text and "5 seeds x 2000 steps per strategy and cell" in text
    assert "| MIDDLE a0.1 +gate |" in text and "Turni-v0 row: 2 seeds x 300 steps" in text
    assert (tmp_path / "figures" / "basin_map.png").stat().st_size > 10_000
    lines = basin_map(tmp_path, quick=True, backend="inline", workers=None, run=False)  # read back, no run
    assert lines[2].startswith(f"(Read from {tmp_path / 'basins'}") and "10 of 10 cells" in lines[2]
    assert any(line.startswith("| MIDDLE a0.1 +gate |") for line in lines)
    escape = [line for line in lines if line.startswith("| FARLIMIT k30 +gate |")]  # from constructed W
    assert len(escape) == 1 and escape[0].count(" of 5 ") == 2, escape
