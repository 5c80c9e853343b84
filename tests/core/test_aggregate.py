"""Aggregation across seeds and paired differences between planners."""

from __future__ import annotations

import numpy as np
import pytest

from followbench.metrics import aggregate_results, compute_metrics, paired_difference, paired_differences, summarize
from followbench.metrics.aggregate import bootstrap_ci
from followbench.metrics.base import MetricResult
from followbench.metrics.synthetic import straight_following_log


def rng(seed=0):
    return np.random.default_rng(seed)


def test_summary_statistics():
    s = summarize([1.0, 2.0, 3.0, 4.0, None, MetricResult(None, False, {"reason": "x"})], rng())
    assert (s.n, s.n_valid) == (6, 4)
    assert s.mean == pytest.approx(2.5) and s.median == pytest.approx(2.5)
    assert s.std == pytest.approx(np.std([1, 2, 3, 4], ddof=1))
    assert 1.0 <= s.ci_low < 2.5 < s.ci_high <= 4.0
    assert s.ci_level == 0.95


def test_bootstrap_is_deterministic_and_sane():
    x = np.random.default_rng(5).normal(10.0, 2.0, 200)
    a = bootstrap_ci(x, rng(1))
    assert a == bootstrap_ci(x, rng(1))
    assert a != bootstrap_ci(x, rng(2))
    se = x.std(ddof=1) / np.sqrt(x.size)
    assert a[0] == pytest.approx(x.mean() - 1.96 * se, abs=0.4 * se)
    assert a[1] == pytest.approx(x.mean() + 1.96 * se, abs=0.4 * se)


def test_degenerate_summaries():
    assert summarize([], rng()).mean is None
    one = summarize([3.0], rng())
    assert one.mean == 3.0 and one.std is None and one.ci_low is None
    const = summarize([2.0, 2.0, 2.0], rng())
    assert (const.ci_low, const.ci_high) == (2.0, 2.0)


def test_aggregate_metric_results_over_seeds():
    results = {
        seed: compute_metrics(straight_following_log(10, gap_m=gap, n_min_steps=10))
        for seed, gap in enumerate([1.5, 1.5, 2.5, 1.5])
    }
    agg = aggregate_results(results, rng())
    assert agg["tin_tperson"].mean == pytest.approx(75.0) and agg["tin_tperson"].n_valid == 4
    assert agg["spl"].n_valid == 0 and agg["spl"].mean is None  # no losses: not applicable
    assert agg["termination"].n_valid == 0  # categorical
    assert set(agg["tvr"].to_dict()) == {"n", "n_valid", "mean", "std", "median", "ci_low", "ci_high", "ci_level"}


def test_paired_difference_matches_seeds():
    a = {1: 10.0, 2: 12.0, 3: 11.0, 4: None, 5: 1.0}
    b = {1: 9.0, 2: 11.0, 3: 10.0, 4: 3.0, 6: 2.0}
    d = paired_difference(a, b, rng())
    assert d.n_pairs == 3 and d.mean_diff == pytest.approx(1.0) and d.median_diff == pytest.approx(1.0)
    assert (d.ci_low, d.ci_high) == (pytest.approx(1.0), pytest.approx(1.0))
    assert d.only_a == (5,) and d.only_b == (6,) and d.n_invalid == 1
    assert d.to_dict()["only_a"] == [5]


def test_paired_differences_per_metric():
    near = {s: compute_metrics(straight_following_log(10, gap_m=1.5, n_min_steps=10)) for s in range(3)}
    far = {s: compute_metrics(straight_following_log(10, gap_m=2.5, n_min_steps=10)) for s in range(3)}
    diffs = paired_differences(near, far, rng(), metrics=["tin_tperson", "target_distance_mean"])
    assert diffs["tin_tperson"].mean_diff == pytest.approx(100.0)
    assert diffs["target_distance_mean"].mean_diff == pytest.approx(-1.0)
    assert diffs["tin_tperson"].n_pairs == 3
