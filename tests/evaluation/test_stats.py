"""Wilson intervals and McNemar's exact test (evaluation/stats.py) against hand-computed values."""

from __future__ import annotations

import math

import pytest

from connector_bc.evaluation.stats import mcnemar, wilson


def test_wilson_of_the_quickstarts_6_of_30_and_the_edges():
    low, high = wilson(6, 30)  # p = 0.2: by hand, centre 0.2341 ± 0.1390 = [0.0951, 0.3731]
    assert math.isclose(low, 0.0951, abs_tol=1e-4) and math.isclose(high, 0.3731, abs_tol=1e-4)
    assert wilson(0, 10)[0] == 0.0 and wilson(10, 10)[1] == 1.0 and wilson(0, 0) == (0.0, 1.0)


def test_mcnemar_counts_only_the_discordant_poses():
    a = [True] * 10 + [False] * 2 + [True] * 5
    b = [False] * 10 + [True] * 2 + [True] * 5
    test = mcnemar(a, b)
    assert (test.n, test.only_a, test.only_b) == (17, 10, 2)
    # two-sided exact: 2 * P(X <= 2), X ~ Bin(12, 1/2) = 2 * 79 / 4096
    assert math.isclose(test.p_value, 2 * 79 / 4096)
    assert math.isclose(test.delta_points, 100 * 8 / 17)
    assert test.holds() and "holds at p < 0.05" in test.verdict("motion", "reference")
    same = mcnemar(a, a)
    assert same.p_value == 1.0 and not same.holds()
    with pytest.raises(ValueError, match="same poses"):
        mcnemar(a, b[:-1])
