"""Success rates per level, Wilson intervals, the severity where success drops below 95 %."""
import math

import numpy as np
import pytest

from ompl_lqr.sweep import analysis as an


@pytest.mark.parametrize("k, n, low, high", [(5, 10, 0.2366, 0.7634), (0, 10, 0.0, 0.2775), (10, 10, 0.7225, 1.0),
                                             (95, 100, 0.8882, 0.9785)])
def test_wilson_matches_published_values(k, n, low, high):
    lo, hi = an.wilson(k, n)
    assert abs(lo - low) < 5e-4 and abs(hi - high) < 5e-4


def test_wilson_of_nothing_is_nan():
    assert all(math.isnan(v) for v in an.wilson(0, 0))


def test_success_by_distinct_levels():
    stats = an.success_by(["lqr", "nmpc", "lqr", "nmpc", "lqr"], [1, 1, 0, 1, 1])
    assert [(s.label, s.runs, s.ok) for s in stats] == [("lqr", 3, 2), ("nmpc", 2, 2)]


def test_success_by_bins_many_numeric_values_into_equal_counts():
    x = np.linspace(-1, 1, 100)
    ok = np.abs(x) < 0.5
    stats = an.success_by(x.tolist(), ok.tolist(), bins=4)
    assert [s.runs for s in stats] == [25, 25, 25, 25]
    for s in stats:   # the plain reference: count inside each bin's closed-open range (last bin closed)
        inside = [(o) for v, o in zip(x, ok) if s.low <= v < s.high or (s is stats[-1] and v == s.high)]
        assert (s.runs, s.ok) == (len(inside), sum(inside))


def test_severity_threshold_finds_the_first_magnitude_below_95_percent():
    mags = np.repeat([0.05, 0.1, 0.15, 0.2], 40)
    signs = np.tile([-1, 1], 80)
    ok = np.ones(160, bool)
    ok[120:128] = False        # |0.2|: 32 of 40 = 80 %
    ok[80:81] = False          # |0.15|: 39 of 40 = 97.5 %
    stats, first = an.severity_threshold((mags * signs).tolist(), ok.tolist())
    assert [s.label for s in stats] == ["0.05", "0.1", "0.15", "0.2"]
    assert first is not None and first.label == "0.2" and first.rate == 0.8
    assert an.severity_threshold([0.1, -0.2], [True, True])[1] is None
