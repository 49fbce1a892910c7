"""Chapter 6 of the thesis: Figs 6.3-6.7 reproduced on TurniLinear-v0, with ``report.md``.

``main(out_dir, quick=False, seeds=25)`` runs every configuration the figures need (one task per
configuration over all seeds, on the resumable sweep runner), draws the figures in the thesis's style
(mean line with a ±std hose over seeds) and writes ``report.md``: each figure next to the thesis's
claim, the measured numbers and whether the claim reproduces. ``turni figures --chapter 6`` calls it;
``turni compare`` uses :func:`plot_pairs`.

Where things are:

=================== ======================================================================================
``plan.py``         the configurations (tasks) and the constants the thesis leaves open
``measures.py``     per-seed values and mean ± std over seeds from the runner's rows and trace files
``panels.py``       the shared det/speed time panel and the ``turni compare`` figure
``figures.py``      ``fig_6_3`` ... ``fig_6_7``, one function per thesis figure
``claims.py``       each thesis claim, its measured number and verdict
``investigations.py`` the report's investigations (initial-det split, noise colour and level)
``report.py``       ``write_report`` and ``main``
=================== ======================================================================================

Measures are second-half averages per seed (agents.summary), then mean ± std over seeds. "det" is
det W (1: W = A, 0: W = W_deg of eq. 6.10). Unless a figure varies it: damping 0.001, alpha 0.1,
rho 0.1, k 10, beta 0.01, eta 0.1, gamma 0.5, white Gaussian noise sigma 0.05, omega 0.1, init 0.1.
"""

from turni_lab.experiments.chapter6.measures import initial_det_signs
from turni_lab.experiments.chapter6.panels import plot_pairs
from turni_lab.experiments.chapter6.plan import BLOCK, HIGH_DAMPING, RHOS, SIGMAS, plan
from turni_lab.experiments.chapter6.report import main, sb3_section, write_report

__all__ = [
    "BLOCK", "HIGH_DAMPING", "RHOS", "SIGMAS", "initial_det_signs", "main", "plan", "plot_pairs",
    "sb3_section", "write_report",
]  # fmt: skip
