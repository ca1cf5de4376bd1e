"""LatencyHistogram (core/supervision.py): the plant's loop latency in constant memory."""
from __future__ import annotations

import math

import numpy as np

from rlfj_control.core.supervision import LatencyHistogram


def test_percentiles_err_high_by_at_most_one_bin_and_max_mean_are_exact():
    rng = np.random.default_rng(1)
    values = rng.exponential(4e-4, 20_000) + 1e-4
    h = LatencyHistogram(bin_s=1e-5, max_s=0.1)
    for v in values:
        h.add(float(v))
    for p in (50, 90, 99, 99.9):
        exact = float(np.percentile(values, p, method='inverted_cdf'))
        assert exact - 1e-9 <= h.percentile(p) <= exact + 1e-5 + 1e-9, p
    assert h.max_s == values.max() and math.isclose(h.mean_s, values.mean(), rel_tol=1e-12)
    assert h.count == values.size


def test_memory_is_constant_and_overflow_is_counted():
    h = LatencyHistogram(bin_s=1e-4, max_s=0.01)
    size = h.counts.size
    for v in (5e-3, 2.0, 30.0):            # two beyond max_s: the overflow bin
        h.add(v)
    assert h.counts.size == size and h.counts[-1] == 2
    assert h.percentile(100) == 30.0 and h.summary_ms()['n'] == 3
    assert math.isnan(LatencyHistogram().percentile(50))
