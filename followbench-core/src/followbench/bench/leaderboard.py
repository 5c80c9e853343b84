"""A leaderboard: planners ranked on one metric, with paired significance tests.

Every pair of planners is compared on the episodes both ran (same scene, parameters, seed and
following configuration, :func:`followbench.bench.inputs.identity`): SR with the exact McNemar
test, a continuous metric with the Wilcoxon signed-rank test
(:func:`followbench.bench.stats.paired_test`), and the p-values of all pairs are adjusted
together with Holm's method. A planner's **rank** is 1 + the number of planners that are
significantly better than it (Holm-adjusted p < ``alpha``): planners the data cannot separate
share a rank. The table lists, per planner, its mean and 95 % bootstrap CI of each shown metric
(over all its episodes), whom it significantly beats, and its paired difference to the leader.
"""

from __future__ import annotations

import itertools
import zlib
from collections import defaultdict
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from followbench.bench.inputs import identity, iter_values
from followbench.bench.stats import PairedTest, holm, paired_test
from followbench.errors import FollowbenchError

__all__ = ["LOWER_IS_BETTER", "Leaderboard", "Standing", "leaderboard", "rng_for", "summary"]

#: Metrics where less is better (the others: more is better).
LOWER_IS_BETTER = frozenset(
    {"tin_private", "path_length", "jerk", "plan_time_mean_ms", "avg_acceleration", "collisions"}
)
#: Metrics shown by default (name, label, unit).
BOARD_METRICS: tuple[tuple[str, str, str], ...] = (
    ("sr", "SR", "%"),
    ("asr", "ASR", "%"),
    ("tvr", "TVR", "%"),
    ("tin_tperson", "TinTPerson", "%"),
    ("jerk", "Jerk", "m/s³"),
    ("plan_time_mean_ms", "Plan time", "ms"),
)


def rng_for(label: str) -> np.random.Generator:
    """The bootstrap generator of one statistic: seeded by its label, so regenerating a page
    gives the same digits whatever else changed."""
    return np.random.default_rng(zlib.crc32(label.encode()))


def summary(rows: Sequence[dict[str, Any]], metric: str, label: str, n_boot: int = 2000, level: float = 0.95) -> Any:
    """:func:`followbench.metrics.aggregate.summarize` of the rows' metric, seeded by ``label``."""
    from followbench.metrics.aggregate import summarize

    return summarize(list(iter_values(rows, metric)), rng_for(f"{label}|{metric}"), n_boot=n_boot, level=level)


@dataclass(frozen=True, slots=True)
class Standing:
    """One planner's line of a :class:`Leaderboard`."""

    rank: int
    planner: str
    n: int
    summaries: dict[str, Any]
    beats: tuple[str, ...]
    vs_leader: PairedTest | None
    p_vs_leader: float | None


@dataclass(slots=True)
class Leaderboard:
    """Planners ranked on ``metric``; ``pairs`` holds every pairwise test (A, B, test, Holm p)."""

    metric: str
    alpha: float
    standings: list[Standing]
    pairs: list[tuple[str, str, PairedTest, float]] = field(default_factory=list)
    shown: tuple[tuple[str, str, str], ...] = BOARD_METRICS

    def as_dict(self) -> dict[str, Any]:
        return {
            "metric": self.metric,
            "alpha": self.alpha,
            "standings": [
                {
                    "rank": s.rank,
                    "planner": s.planner,
                    "episodes": s.n,
                    **{m: {"mean": x.mean, "ci_low": x.ci_low, "ci_high": x.ci_high} for m, x in s.summaries.items()},
                    "significantly_better_than": list(s.beats),
                    "vs_leader": None
                    if s.vs_leader is None
                    else {
                        "pairs": s.vs_leader.n_pairs,
                        "mean_diff": s.vs_leader.mean_diff,
                        "ci_low": s.vs_leader.ci_low,
                        "ci_high": s.vs_leader.ci_high,
                        "test": s.vs_leader.test,
                        "p_holm": s.p_vs_leader,
                    },
                }
                for s in self.standings
            ],
            "pairs": [
                {"a": a, "b": b, "pairs": t.n_pairs, "mean_diff": t.mean_diff, "test": t.test, "p": t.p, "p_holm": p}
                for a, b, t, p in self.pairs
            ],
        }


def _pair(rows_a: list[dict[str, Any]], rows_b: list[dict[str, Any]], metric: str) -> tuple[list[float], list[float]]:
    """Values of A and B on their common episodes (sorted by identity; missing values dropped)."""
    va = {identity(r, ("planner",)): v for r, v in zip(rows_a, iter_values(rows_a, metric), strict=True)}
    vb = {identity(r, ("planner",)): v for r, v in zip(rows_b, iter_values(rows_b, metric), strict=True)}
    common = sorted(set(va) & set(vb), key=repr)
    xs, ys = [], []
    for k in common:
        if va[k] is not None and vb[k] is not None:
            xs.append(va[k])
            ys.append(vb[k])
    return xs, ys  # type: ignore[return-value]


def leaderboard(
    rows: Sequence[dict[str, Any]],
    metric: str = "sr",
    *,
    alpha: float = 0.05,
    n_boot: int = 2000,
    label: str = "board",
    shown: tuple[tuple[str, str, str], ...] = BOARD_METRICS,
) -> Leaderboard:
    """Rank the planners of ``rows`` (one metric profile and compat mode: the caller selects)."""
    by: dict[str, list[dict[str, Any]]] = defaultdict(list)
    for r in rows:
        by[r["planner"]].append(r)
    if not by:
        raise FollowbenchError("leaderboard: no episodes to rank")
    names = sorted(by)
    sign = -1.0 if metric in LOWER_IS_BETTER else 1.0
    summ = {p: {m: summary(by[p], m, f"{label}|{p}", n_boot) for m, _, _ in shown} for p in names}
    main = {p: summary(by[p], metric, f"{label}|{p}", n_boot) for p in names}
    tests: list[tuple[str, str, PairedTest]] = []
    for a, b in itertools.combinations(names, 2):
        xs, ys = _pair(by[a], by[b], metric)
        tests.append((a, b, paired_test(xs, ys, rng_for(f"{label}|{a}|{b}|{metric}"), n_boot=n_boot)))
    adj = holm([t.p for _, _, t in tests])
    better: dict[str, set[str]] = defaultdict(set)  # planner -> planners significantly better than it
    beats: dict[str, set[str]] = defaultdict(set)
    pairs = []
    for (a, b, t), p_adj in zip(tests, adj, strict=True):
        pairs.append((a, b, t, p_adj))
        if t.n_pairs and p_adj < alpha and t.mean_diff is not None and t.mean_diff != 0.0:
            win, lose = (a, b) if sign * t.mean_diff > 0 else (b, a)
            better[lose].add(win)
            beats[win].add(lose)

    def mean_key(p: str) -> float:
        m = main[p].mean
        return -sign * m if m is not None else float("inf")

    order = sorted(names, key=lambda p: (len(better[p]), mean_key(p), p))
    leader = order[0]
    lookup = {(a, b): (t, p) for a, b, t, p in pairs}
    standings = []
    for p in order:
        vs: PairedTest | None = None
        pv: float | None = None
        if p != leader:
            if (p, leader) in lookup:
                vs, pv = lookup[(p, leader)]
            else:
                t, pv = lookup[(leader, p)]
                vs = _flip(t)
        standings.append(
            Standing(1 + len(better[p]), p, len(by[p]), {**summ[p], metric: main[p]}, tuple(sorted(beats[p])), vs, pv)
        )
    return Leaderboard(metric, alpha, standings, pairs, shown)


def _flip(t: PairedTest) -> PairedTest:
    """The test of B vs A from that of A vs B."""
    neg = lambda v: None if v is None else -v  # noqa: E731
    return PairedTest(
        t.n_pairs,
        t.mean_b,
        t.mean_a,
        neg(t.mean_diff),
        neg(t.ci_high),
        neg(t.ci_low),
        t.ci_level,
        t.test,
        t.p,
        t.b_only,
        t.a_only,
    )
