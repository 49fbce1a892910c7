"""Basin (b)'s theory against the learner as implemented: the one-step drift of a 1x1 linear model.

docs/interpretation/loop.md, "Basin (b): the drift of the learner as implemented". Along one direction
of the command space the model has gain lambda, the world gain 1: x = y + n, e = x - lambda y. BACKMODEL
(``worldmodels`` rule ``backmodel``, Alg. 4 with its local BACKPROP step) takes two steps per pattern:

* the shift step (eq. 4.26) at the virtual input y + v, with the error left after the shift; the exact
  linear shift that meets eq. 4.7 leaves r = sqrt(gamma) e, so v = (1 - sqrt(gamma)) e / lambda;
* the BACKPROP step at the real input y with the error e before the shift (kernels.py,
  ``_layerwise_step``, ``variant == R_BACKMODEL``).

Delta lambda = eta [(y + v) sqrt(gamma) e + y e]; with E y n = 0, Y = E y^2, s2 = sigma^2:

    E Delta lambda = eta [(1 + sqrt(gamma)) (1 - lambda) Y + c ((1 - lambda)^2 Y + s2) / lambda] - d lambda,
    c = sqrt(gamma) (1 - sqrt(gamma)),

(d: the weight damping, once per step). Its command-driven part (s2 = 0, d = 0) vanishes at lambda = 1
and at lambda* = -c / (1 + gamma) (-0.138 at gamma 0.5): negative on (lambda*, 0), positive below
lambda*, so lambda* is a stable point of the wrong sign. ``backmodel-query`` takes only the BACKPROP step:
E Delta lambda = eta (1 - lambda) Y - d lambda (LMS), one fixed point near 1. ``round1`` is the formula
the doc had before (the shift step only, with the step's error written as (1 - g) e and g = 1 - sqrt(gamma)).
"""

from __future__ import annotations

import math

import numpy as np


def predicted(lam: np.ndarray | float, gamma: float = 0.5, eta: float = 0.1, Y: float = 0.49,
              sigma: float = 0.05, damping: float = 0.0, rule: str = "backmodel") -> np.ndarray:  # fmt: skip
    """E Delta lambda per step of ``rule`` ("backmodel", "backmodel-query" or "round1") at gain lam."""
    lam = np.asarray(lam, dtype=np.float64)
    s, s2 = math.sqrt(gamma), sigma * sigma
    c = s * (1.0 - s)
    if rule == "backmodel":
        drift = eta * ((1.0 + s) * (1.0 - lam) * Y + c * ((1.0 - lam) ** 2 * Y + s2) / lam)
    elif rule == "backmodel-query":
        drift = eta * (1.0 - lam) * Y
    elif rule == "round1":  # issue 9 round 2's doc: Delta = eta (1-g)[(1-l)(1 + g(1-l)/l) Y + g s2 / l]
        g = 1.0 - s
        drift = eta * (1.0 - g) * ((1.0 - lam) * (1.0 + g * (1.0 - lam) / lam) * Y + g * s2 / lam)
    else:
        raise ValueError(f"rule must be backmodel, backmodel-query or round1, got {rule!r}")
    return drift - damping * lam


def lambda_star(gamma: float = 0.5) -> float:
    """The wrong-signed stable point of the command-driven drift, -sqrt(g) (1 - sqrt(g)) / (1 + g)."""
    s = math.sqrt(gamma)
    return -s * (1.0 - s) / (1.0 + gamma)


def measured(lams: np.ndarray, draws: int = 20000, gamma: float = 0.5, eta: float = 0.1, Y: float = 0.49,
             sigma: float = 0.05, damping: float = 0.0, rule: str = "backmodel",
             seed: int = 0) -> np.ndarray:  # fmt: skip
    """The real learner's mean one-step change of a 1x1 linear model (worldmodels, the loop's kernel and
    default shift settings) at each gain of ``lams``: ``draws`` replicas per gain, each one pattern
    (y, x = y + n), y ~ N(0, Y), n ~ N(0, sigma^2)."""
    from worldmodels import LearnParams, Network, NetworkSpec, make_learner

    lams = np.asarray(lams, dtype=np.float64)
    rng = np.random.default_rng(seed)
    spec = NetworkSpec(sizes=(1, 1), activations=("linear",), bias=(False,))
    R = lams.size * draws
    W0 = np.repeat(lams, draws)
    net = Network(spec, W0[:, None].copy())
    learner = make_learner(rule, net, LearnParams(eta=eta, gamma=gamma, damping=damping))
    y = rng.normal(0.0, math.sqrt(Y), (R, 1))
    x = y + rng.normal(0.0, sigma, (R, 1))
    learner.learn(y, x)
    return (net.W[:, 0] - W0).reshape(lams.size, draws).mean(axis=1)


def figure(path, gamma: float = 0.5, eta: float = 0.1, Y: float = 0.49, sigma: float = 0.05):  # noqa: ANN001, ANN201
    """The drift curves: predicted (lines) and measured (markers) for BACKMODEL and backmodel-query, with
    the round-1 formula; lambda* marked. Returns the path of the PNG."""
    from turni_lab.experiments.plotting import new_figure, save

    lam_line = np.concatenate([np.linspace(-0.6, -0.02, 200), np.linspace(0.02, 1.3, 200)])
    lam_pts = np.array([-0.5, -0.4, -0.3, -0.2, -0.15, -0.12, -0.1, -0.07, -0.05, 0.1, 0.3, 0.6, 1.0, 1.2])
    fig, axes = new_figure(1, 1, width=6.0, height=3.6)
    ax = axes[0, 0]
    for rule, colour in (("backmodel", "tab:blue"), ("backmodel-query", "tab:green")):
        pred = predicted(lam_line, gamma, eta, Y, sigma, rule=rule)
        neg, pos = lam_line < 0, lam_line > 0
        ax.plot(lam_line[neg], pred[neg], color=colour, label=f"{rule}: predicted")
        ax.plot(lam_line[pos], pred[pos], color=colour)
        ax.plot(lam_pts, measured(lam_pts, 20000, gamma, eta, Y, sigma, rule=rule), "o", color=colour,
                markersize=4, label=f"{rule}: measured (20,000 draws)")  # fmt: skip
    old = predicted(lam_line, gamma, eta, Y, sigma, rule="round1")
    ax.plot(
        lam_line[lam_line < 0],
        old[lam_line < 0],
        ":",
        color="grey",
        label="round-2 doc formula (shift step only)",
    )
    ls = lambda_star(gamma)
    ax.axvline(ls, color="red", linewidth=0.8, linestyle="--", label=f"lambda* = {ls:.3f}")
    ax.axhline(0.0, color="black", linewidth=0.5)
    ax.set_ylim(-0.2, 0.2)
    ax.set_xlabel("model gain lambda along one direction (world gain 1)", fontsize=8)
    ax.set_ylabel("mean one-step change of lambda", fontsize=8)
    ax.legend(fontsize=6, loc="lower right")
    return save(fig, path, title=f"Basin (b): drift of the 1x1 learner (gamma {gamma}, eta {eta}, E y^2 {Y}, "
                f"sigma {sigma})")  # fmt: skip


def report_lines(out, figures_dir) -> list[str]:  # noqa: ANN001
    """The chapter-6 report's section: the figure and the numbers at a few gains."""
    image = figure(figures_dir / "basin_drift.png")
    gains = np.array([-0.3, -0.15, -0.1])
    meas = measured(gains, 40000)
    lines = [
        "### Basin (b): the drift of the learner as implemented", "",
        "The mean one-step change of a 1x1 linear model under the real learner (worldmodels' kernel, the "
        "loop's shift settings; 20,000 draws per gain, y ~ N(0, 0.49), x = y + n, sigma 0.05, eta 0.1, "
        "gamma 0.5) against the drift with both BACKMODEL steps, E dl = eta [(1 + sqrt g)(1 - l) Y + "
        "c ((1 - l)^2 Y + sigma^2) / l], c = sqrt g (1 - sqrt g), and against the round-2 formula (the "
        f"shift step only). The command-driven drift has a stable point of the wrong sign at lambda* = "
        f"{lambda_star():.3f}; backmodel-query's drift is LMS's (docs/interpretation/loop.md, 'Basin (b)').",
        "", f"![basin drift]({image.relative_to(out)})", "",
        "| gain | measured (40,000 draws) | predicted, both steps | round-2 formula |", "|---|---|---|---|",
    ]  # fmt: skip
    for g, m in zip(gains, meas, strict=True):
        lines.append(
            f"| {g} | {m:+.4f} | {float(predicted(g)):+.4f} | {float(predicted(g, rule='round1')):+.4f} |"
        )
    return lines + [""]
