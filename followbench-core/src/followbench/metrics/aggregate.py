"""Aggregation across seeds: mean, std, median, count, and percentile-bootstrap CIs; paired
differences between two planners run on the same seeds (the same crowds).

Only valid values enter (a metric that is not available in an episode is left out and the
count of valid values says so). Bootstrap: ``n_boot`` resamples of the valid values with
replacement, drawn from the :class:`numpy.random.Generator` passed in (deterministic for a
seeded generator), and the ``(1 - level) / 2`` and ``(1 + level) / 2`` percentiles of the
resampled means. With fewer than two values the CI (and std) is ``None``.
"""

from __future__ import annotations

import math
from collections.abc import Hashable, Iterable, Mapping
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from followbench.metrics.base import MetricResult

Value = MetricResult | float | int | None


@dataclass(frozen=True, slots=True)
class Summary:
    """Statistics of one metric across episodes (values in the metric's unit)."""

    n: int
    n_valid: int
    mean: float | None
    std: float | None
    median: float | None
    ci_low: float | None
    ci_high: float | None
    ci_level: float

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True, slots=True)
class PairedSummary:
    """Statistics of the per-seed difference ``a - b`` of one metric.

    ``n_pairs`` seeds where both values are valid; ``only_a`` / ``only_b`` seed keys present
    in one set only; ``n_invalid`` matched seeds dropped because a value was not available.
    """

    n_pairs: int
    mean_diff: float | None
    std_diff: float | None
    median_diff: float | None
    ci_low: float | None
    ci_high: float | None
    ci_level: float
    only_a: tuple[Hashable, ...] = ()
    only_b: tuple[Hashable, ...] = ()
    n_invalid: int = 0

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["only_a"] = list(self.only_a)
        d["only_b"] = list(self.only_b)
        return d


def _as_float(v: Value) -> float | None:
    if isinstance(v, MetricResult):
        return v.value if (v.valid and v.value is not None and math.isfinite(v.value)) else None
    if v is None:
        return None
    f = float(v)
    return f if math.isfinite(f) else None


def bootstrap_ci(
    values: Iterable[float], rng: np.random.Generator, *, n_boot: int = 2000, level: float = 0.95
) -> tuple[float | None, float | None]:
    """Percentile bootstrap CI of the mean of ``values`` (``(None, None)`` for < 2 values)."""
    x = np.asarray(list(values), dtype=float)
    if x.size < 2:
        return None, None
    if not (0.0 < level < 1.0) or n_boot < 1:
        raise ValueError(f"bootstrap needs 0 < level < 1 and n_boot >= 1, got level={level}, n_boot={n_boot}")
    idx = rng.integers(0, x.size, size=(n_boot, x.size))
    means = x[idx].mean(axis=1)
    lo, hi = np.percentile(means, [50.0 * (1.0 - level), 50.0 * (1.0 + level)])
    return float(lo), float(hi)


def summarize(values: Iterable[Value], rng: np.random.Generator, *, n_boot: int = 2000, level: float = 0.95) -> Summary:
    """Mean, sample std (ddof 1), median and bootstrap CI of the valid ``values``."""
    raw = list(values)
    x = np.array([f for f in (_as_float(v) for v in raw) if f is not None], dtype=float)
    if x.size == 0:
        return Summary(len(raw), 0, None, None, None, None, None, level)
    lo, hi = bootstrap_ci(x, rng, n_boot=n_boot, level=level)
    std = float(x.std(ddof=1)) if x.size > 1 else None
    return Summary(len(raw), int(x.size), float(x.mean()), std, float(np.median(x)), lo, hi, level)


def aggregate_results(
    results: Mapping[Hashable, Mapping[str, Value]] | Iterable[Mapping[str, Value]],
    rng: np.random.Generator,
    *,
    n_boot: int = 2000,
    level: float = 0.95,
    metrics: Iterable[str] | None = None,
) -> dict[str, Summary]:
    """Summaries per metric over episodes.

    ``results``: seed key -> (metric name -> :class:`MetricResult` or number), or a list of
    such mappings. Categorical metrics (no numeric value) summarise to ``n_valid == 0``.
    """
    rows = list(results.values()) if isinstance(results, Mapping) else list(results)
    names = list(metrics) if metrics is not None else _names(rows)
    return {name: summarize([row.get(name) for row in rows], rng, n_boot=n_boot, level=level) for name in names}


def _names(rows: Iterable[Mapping[str, Value]]) -> list[str]:
    seen: dict[str, None] = {}
    for row in rows:
        for name in row:
            seen.setdefault(name, None)
    return list(seen)


def paired_difference(
    a: Mapping[Hashable, Value],
    b: Mapping[Hashable, Value],
    rng: np.random.Generator,
    *,
    n_boot: int = 2000,
    level: float = 0.95,
) -> PairedSummary:
    """The per-seed difference ``a[seed] - b[seed]`` over seeds present and valid in both.

    Seeds are matched by key (e.g. the seed integer, or ``(scenario, seed)``), in the
    sorted order of the keys (by ``repr`` when keys are not mutually comparable) so the
    bootstrap is deterministic for a seeded ``rng``.
    """
    common = set(a) & set(b)
    try:
        keys = sorted(common)  # type: ignore[type-var]
    except TypeError:
        keys = sorted(common, key=repr)
    diffs: list[float] = []
    invalid = 0
    for k in keys:
        fa, fb = _as_float(a[k]), _as_float(b[k])
        if fa is None or fb is None:
            invalid += 1
            continue
        diffs.append(fa - fb)
    only_a = tuple(sorted((k for k in a if k not in common), key=repr))
    only_b = tuple(sorted((k for k in b if k not in common), key=repr))
    if not diffs:
        return PairedSummary(0, None, None, None, None, None, level, only_a, only_b, invalid)
    d = np.asarray(diffs)
    lo, hi = bootstrap_ci(d, rng, n_boot=n_boot, level=level)
    std = float(d.std(ddof=1)) if d.size > 1 else None
    return PairedSummary(int(d.size), float(d.mean()), std, float(np.median(d)), lo, hi, level, only_a, only_b, invalid)


def paired_differences(
    a: Mapping[Hashable, Mapping[str, Value]],
    b: Mapping[Hashable, Mapping[str, Value]],
    rng: np.random.Generator,
    *,
    n_boot: int = 2000,
    level: float = 0.95,
    metrics: Iterable[str] | None = None,
) -> dict[str, PairedSummary]:
    """:func:`paired_difference` for every metric: ``a`` and ``b`` map seed key -> results
    (metric name -> value) of planners A and B on the same seeds."""
    names = list(metrics) if metrics is not None else [n for n in _names(a.values()) if n in set(_names(b.values()))]
    return {
        name: paired_difference(
            {k: r.get(name) for k, r in a.items()},
            {k: r.get(name) for k, r in b.items()},
            rng,
            n_boot=n_boot,
            level=level,
        )
        for name in names
    }
