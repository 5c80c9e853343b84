"""A leaderboard: planners ranked on one metric, with paired significance tests.

Every pair of planners is compared on the episodes both ran (same scene, parameters, seed and
following configuration, :func:`followbench.bench.inputs.identity`): SR with the exact McNemar
test, a continuous metric with the Wilcoxon signed-rank test
(:func:`followbench.bench.stats.paired_test`), and the p-values of all pairs are adjusted
together with Holm's method. A planner's **rank** is 1 + the number of planners that are
significantly better than it (Holm-adjusted p < ``alpha``): planners the data cannot separate
share a rank. A pair without a common episode is no test (it stays out of the Holm family), and
a planner with no common episode with any other is not ranked (rank ``None``, listed last). Which
way is better comes from the metric (``higher_is_better`` of its class, docs/metrics.md); a
metric with no better direction (e.g. ``avg_velocity``) cannot be ranked on. The table lists, per
planner, its mean and 95 % bootstrap CI of each shown metric (over all its episodes: planners that
ran different episodes have means that are not comparable, their paired differences are), whom it
significantly beats, and its paired difference to the leader.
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
from followbench.bench.stats import PairedTest, agrees, holm, paired_test
from followbench.errors import FollowbenchError
from followbench.metrics.compute import _BY_NAME

__all__ = ["LOWER_IS_BETTER", "Leaderboard", "Standing", "higher_is_better", "leaderboard", "rng_for", "summary"]


def higher_is_better(metric: str) -> bool | None:
    """Whether more of ``metric`` is better (``higher_is_better`` of the built-in metric class,
    else of a metric plugin's); ``None`` when neither (a velocity) or the metric is unknown."""
    cls: Any = _BY_NAME.get(metric)
    if cls is None:
        try:
            from followbench.plugins.registry import get_registry

            cls = get_registry().load("metric", metric)
        except Exception:  # noqa: BLE001 - an unknown or broken plugin metric has no direction
            return None
    v = getattr(cls, "higher_is_better", None)
    return v if isinstance(v, bool) else None


#: Built-in metrics where less is better (the others with a direction: more is better).
LOWER_IS_BETTER = frozenset(n for n in _BY_NAME if higher_is_better(n) is False)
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

    #: ``None``: no common episode with any other planner, so not ranked.
    rank: int | None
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
    pairs: list[tuple[str, str, PairedTest, float | None]] = field(default_factory=list)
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
    hib = higher_is_better(metric)
    if hib is None:
        raise FollowbenchError(
            f"leaderboard: metric {metric!r} has no better direction (docs/metrics.md): rank on another"
        )
    sign = 1.0 if hib else -1.0
    summ = {p: {m: summary(by[p], m, f"{label}|{p}", n_boot) for m, _, _ in shown} for p in names}
    main = {p: summary(by[p], metric, f"{label}|{p}", n_boot) for p in names}
    tests: list[tuple[str, str, PairedTest]] = []
    for a, b in itertools.combinations(names, 2):
        xs, ys = _pair(by[a], by[b], metric)
        tests.append((a, b, paired_test(xs, ys, rng_for(f"{label}|{a}|{b}|{metric}"), n_boot=n_boot)))
    real = [i for i, (_, _, t) in enumerate(tests) if t.n_pairs]  # a pair without common episodes is no test
    adj_real = holm([tests[i][2].p for i in real])
    adj: list[float | None] = [None] * len(tests)
    for i, q in zip(real, adj_real, strict=True):
        adj[i] = q
    better: dict[str, set[str]] = defaultdict(set)  # planner -> planners significantly better than it
    beats: dict[str, set[str]] = defaultdict(set)
    compared: set[str] = set()
    pairs: list[tuple[str, str, PairedTest, float | None]] = []
    for (a, b, t), p_adj in zip(tests, adj, strict=True):
        pairs.append((a, b, t, p_adj))
        if p_adj is None:
            continue
        compared |= {a, b}
        way = agrees(t)
        if p_adj < alpha and way:
            win, lose = (a, b) if sign * way > 0 else (b, a)
            better[lose].add(win)
            beats[win].add(lose)

    def mean_key(p: str) -> float:
        m = main[p].mean
        return -sign * m if m is not None else float("inf")

    ranked = [p for p in names if p in compared or len(names) == 1]
    order = sorted(ranked, key=lambda p: (len(better[p]), mean_key(p), p))
    order += sorted((p for p in names if p not in ranked), key=lambda p: (mean_key(p), p))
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
        rank = 1 + len(better[p]) if p in ranked else None
        standings.append(Standing(rank, p, len(by[p]), {**summ[p], metric: main[p]}, tuple(sorted(beats[p])), vs, pv))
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
        -t.sign,
    )
