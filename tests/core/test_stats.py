"""The tables' confidence intervals: Wilson for rates, clipped Student-t for bounded means."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from fpg_gym.core.stats import CI_METHODS, mean_interval, t_interval, wilson_interval


def test_t_interval_is_the_student_t_interval_when_nothing_is_clipped():
    values = np.array([1.2, 0.7, 1.9, 1.4, 0.9, 1.1])
    lo, hi = t_interval(values, lower=0.0)
    ref = stats.t.interval(0.95, len(values) - 1, loc=values.mean(), scale=stats.sem(values))
    assert lo == pytest.approx(ref[0]) and hi == pytest.approx(ref[1])
    n_lo, n_hi = mean_interval(values)
    assert lo < n_lo and hi > n_hi  # t is wider than the normal approximation at small n


def test_t_interval_stays_in_the_valid_range():
    scores = np.array([1.0] * 40 + [0.2, 0.6, 0.9, 0.95, 1.0])  # a PushT-like score column near the top
    assert mean_interval(scores)[1] > 1.0  # the normal interval leaves [0, 1] ...
    lo, hi = t_interval(scores, lower=0.0, upper=1.0)  # ... the clipped t interval does not
    assert 0.0 <= lo <= scores.mean() <= hi == 1.0
    lengths = np.array([0.0] * 8 + [3.0])
    lo, hi = t_interval(lengths, lower=0.0)
    assert lo == 0.0 and hi > lengths.mean()
    assert t_interval(np.full(5, 0.0), lower=0.0) == [0.0, 0.0]


def test_t_interval_edge_cases():
    assert all(math.isnan(v) for v in t_interval([1.0]))
    assert all(math.isnan(v) for v in t_interval([]))
    with pytest.raises(ValueError, match="confidence"):
        t_interval([1.0, 2.0], confidence=1.0)
    with pytest.raises(ValueError, match="lower must be <= upper"):
        t_interval([1.0, 2.0], lower=1.0, upper=0.0)
    lo90, hi90 = t_interval([1.0, 2.0, 4.0], confidence=0.9)
    lo95, hi95 = t_interval([1.0, 2.0, 4.0])
    assert lo95 < lo90 < hi90 < hi95


def test_wilson_interval_and_method_names():
    assert wilson_interval(0, 10)[0] == 0.0
    for n in (1, 6, 30, 57, 200):  # exactly 1 at n / n (the round-off gave 1 - 1e-16 for some n)
        assert wilson_interval(n, n)[1] == 1.0 and wilson_interval(0, n)[0] == 0.0
        for k in range(n + 1):
            lo, hi = wilson_interval(k, n)
            assert 0.0 <= lo <= k / n <= hi <= 1.0
    assert set(CI_METHODS) == {"wilson", "t", "normal"}
    assert CI_METHODS["wilson"] == "95% Wilson"
