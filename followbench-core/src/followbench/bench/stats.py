"""Paired significance tests for comparing planners on the same episodes.

Two planners run on the same (scene, parameters, seed, following configuration) see the
same crowd, so their outcomes are *paired*: the tests here use the pairing, which is far more
powerful than comparing two independent means.

* :func:`mcnemar_exact`: a binary outcome (SR is 0 or 100 per episode): the exact McNemar
  test, i.e. a two-sided binomial test of the discordant pairs (A succeeded and B did not,
  or the reverse) against p = 1/2. Concordant pairs carry no information about the difference.
* :func:`wilcoxon_signed_rank`: a continuous metric (TVR, jerk, ...): the Wilcoxon
  signed-rank test of the per-episode differences (zero differences dropped, the
  ``wilcox`` convention; exact for small samples without ties, else the normal
  approximation with tie correction: :func:`scipy.stats.wilcoxon`).
* :func:`paired_test`: picks one of the two by the values (all in {0, 100}: McNemar) and adds
  the mean difference with a seeded percentile-bootstrap CI.
* :func:`holm`: Holm's step-down adjustment of a family of p-values (controls the
  family-wise error rate at any dependence between the tests).

Every function is deterministic given its inputs (bootstraps take a seeded generator).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

__all__ = ["PairedTest", "agrees", "holm", "mcnemar_exact", "paired_test", "wilcoxon_signed_rank"]


def mcnemar_exact(b: int, c: int) -> float:
    """Two-sided exact McNemar p-value for ``b`` pairs where only A succeeded and ``c`` where
    only B did: ``min(1, 2 P[X <= min(b, c)])`` with ``X ~ Binomial(b + c, 1/2)`` (1.0 when
    there is no discordant pair)."""
    if b < 0 or c < 0:
        raise ValueError(f"discordant counts must be >= 0, got {b}, {c}")
    n = b + c
    if n == 0:
        return 1.0
    k = min(b, c)
    # exact integer arithmetic, then one correctly rounded int / int division (a float in
    # between would overflow from n = 1024 discordant pairs on)
    term = tail = 1  # C(n, 0); then C(n, i) = C(n, i - 1) (n - i + 1) / i, exact
    for i in range(1, k + 1):
        term = term * (n - i + 1) // i
        tail += term
    return min(1.0, (2 * tail) / 2**n)


def wilcoxon_signed_rank(diffs: Sequence[float]) -> float:
    """Two-sided Wilcoxon signed-rank p-value of the paired differences ``diffs`` (zeros
    dropped; 1.0 when every difference is zero)."""
    d = np.asarray(diffs, dtype=float)
    d = d[np.isfinite(d)]
    if d.size == 0 or not np.any(d != 0.0):
        return 1.0
    from scipy.stats import wilcoxon

    res = wilcoxon(d, zero_method="wilcox", alternative="two-sided")
    return float(res.pvalue)


def holm(pvalues: Sequence[float]) -> list[float]:
    """Holm step-down adjusted p-values, in the order given: the i-th smallest p is multiplied
    by ``m - i`` (i from 0), made monotone (non-decreasing in that order) and capped at 1."""
    m = len(pvalues)
    order = sorted(range(m), key=lambda i: (pvalues[i], i))
    out = [1.0] * m
    running = 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (m - rank) * float(pvalues[i])))
        out[i] = running
    return out


@dataclass(frozen=True, slots=True)
class PairedTest:
    """A paired comparison of A and B on ``n_pairs`` common episodes: ``mean_diff`` is the
    mean of A - B (in the metric's unit) with a ``ci_level`` percentile-bootstrap CI, ``test``
    ``mcnemar`` (then ``a_only`` / ``b_only`` are the discordant counts) or ``wilcoxon``, and
    the raw two-sided ``p`` (adjust a family of them with :func:`holm`)."""

    n_pairs: int
    mean_a: float | None
    mean_b: float | None
    mean_diff: float | None
    ci_low: float | None
    ci_high: float | None
    ci_level: float
    test: str
    p: float
    a_only: int = 0
    b_only: int = 0
    #: The direction the test's statistic points: +1 when A tends to be higher (McNemar: more
    #: A-only successes; Wilcoxon: the positive differences' rank sum is the larger), -1 the
    #: other way, 0 neither. A difference is significant in a direction only when this and the
    #: sign of ``mean_diff`` agree (the signed-rank test is about the pseudo-median, which a
    #: skewed difference can put on the other side of zero from the mean).
    sign: int = 0


def _is_binary(x: np.ndarray) -> bool:
    return bool(np.all((x == 0.0) | (x == 100.0)))


def paired_test(
    a: Sequence[float], b: Sequence[float], rng: np.random.Generator, *, n_boot: int = 2000, level: float = 0.95
) -> PairedTest:
    """Compare paired values ``a[i]`` and ``b[i]`` (the same episode for A and B; pairs with a
    missing value must be dropped by the caller). SR-like values (every one 0 or 100) get the
    exact McNemar test, others the Wilcoxon signed-rank test."""
    from followbench.metrics.aggregate import bootstrap_ci

    x = np.asarray(a, dtype=float)
    y = np.asarray(b, dtype=float)
    if x.shape != y.shape:
        raise ValueError(f"paired values need equal lengths, got {x.size} and {y.size}")
    n = int(x.size)
    if n == 0:
        return PairedTest(0, None, None, None, None, None, level, "none", 1.0)
    d = x - y
    lo, hi = bootstrap_ci(d, rng, n_boot=n_boot, level=level)
    if _is_binary(x) and _is_binary(y):
        b_ = int(np.sum((x == 100.0) & (y == 0.0)))
        c_ = int(np.sum((x == 0.0) & (y == 100.0)))
        return PairedTest(
            n,
            float(x.mean()),
            float(y.mean()),
            float(d.mean()),
            lo,
            hi,
            level,
            "mcnemar",
            mcnemar_exact(b_, c_),
            b_,
            c_,
            int(np.sign(b_ - c_)),
        )
    return PairedTest(
        n,
        float(x.mean()),
        float(y.mean()),
        float(d.mean()),
        lo,
        hi,
        level,
        "wilcoxon",
        wilcoxon_signed_rank(d),
        sign=_rank_sign(d),
    )


def _rank_sign(d: np.ndarray) -> int:
    """The sign of ``R+ - R-`` of the signed-rank test (zeros dropped, ties get mean ranks)."""
    nz = d[np.isfinite(d) & (d != 0.0)]
    if nz.size == 0:
        return 0
    from scipy.stats import rankdata

    r = rankdata(np.abs(nz))
    return int(np.sign(float(r[nz > 0].sum() - r[nz < 0].sum())))


def agrees(t: PairedTest) -> int:
    """+1 / -1 when the test's direction and the mean difference's sign agree, else 0."""
    if t.mean_diff is None or t.mean_diff == 0.0 or t.sign == 0:
        return 0
    s = 1 if t.mean_diff > 0 else -1
    return s if s == t.sign else 0
