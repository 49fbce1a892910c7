"""Basin (b)'s drift (docs/interpretation/loop.md, "Basin (b)") against the real 1x1 learner: the
formula with both BACKMODEL steps predicts the measured mean one-step change, its wrong-signed stable
point lambda* is where the measured command-driven drift changes sign, and the round-2 formula (the
shift step only) does not fit. backmodel-query's drift is LMS's."""

from __future__ import annotations

import numpy as np

from turni_lab.experiments.chapter6 import drift

GAINS = np.array([-0.5, -0.3, -0.2, -0.1, 0.3, 0.6, 1.0, 1.2])


def test_backmodel_drift_matches_the_two_step_formula():
    got = drift.measured(GAINS, draws=20000, rule="backmodel", seed=1)
    want = drift.predicted(GAINS, rule="backmodel")
    np.testing.assert_allclose(got, want, atol=0.01)
    assert np.all(np.sign(got) == np.sign(want))
    at = int(np.flatnonzero(GAINS == -0.3)[0])  # round 2's formula: the wrong sign there
    assert (
        drift.predicted(-0.3, rule="round1") < 0 < got[at]
        and got[at] - drift.predicted(-0.3, rule="round1") > 0.04
    )


def test_command_driven_drift_changes_sign_at_lambda_star():
    star = drift.lambda_star(0.5)
    assert abs(star - (-0.138)) < 5e-4
    below, above = drift.measured(np.array([star - 0.03, star + 0.03]), draws=20000, sigma=0.0, seed=2)
    assert below > 0 > above  # stable: pulled up from below, pushed down from above (towards lambda*)
    assert drift.measured(np.array([-0.05]), draws=20000, sigma=0.0, seed=3)[0] < 0  # away from 0


def test_query_learner_drift_is_lms():
    got = drift.measured(GAINS, draws=20000, rule="backmodel-query", seed=4)
    np.testing.assert_allclose(got, drift.predicted(GAINS, rule="backmodel-query"), atol=0.003)
    assert np.all(got[GAINS < 1.0] > 0)  # no wrong-signed fixed point
