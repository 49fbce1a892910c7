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
