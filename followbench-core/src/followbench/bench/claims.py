"""The paper's claims as data, and their verdicts computed from our episodes.

A claims file (YAML, e.g. ``results/claims.yaml``) is a list of entries::

    - id: back-beats-side
      claim: Back following beats side following for every planner   # short form
      quote: "In Dynamic and Layout scenarios, back-following consistently outperforms ..."
      where: "Sec. VI-B, Fig. expHumanOccupancy"
      suite: [dynamic-h, layout-h, layout-o]   # bundled suites whose episodes are the scope
      where_rows: {family: [crowd, layout]}    # optional filters (a list: any of)
      per: [planner]                           # the claim must hold in every group
      test: better                             # better | close | trend | below | paper
      metric: [sr, asr, tvr]
      a: {follow: back}                        # better / close: arm A ...
      b: {follow: side}                        # ... against arm B (a list value: one comparison each)
      direction: higher                        # better: A's metric is higher (or lower) than B's
      margin: 5                                # close: |A - B| within this (the metric's unit)
      var: humans                              # trend: the axis (humans, level, distance, x)
      threshold: 30                            # below: every group's mean under this
      note: ...                                # optional: shown under the claim's comparisons
      why: results-why.md#a-heading            # optional: where the measured mechanism behind a
                                               # verdict that differs from the paper's is written

Row fields usable in ``where_rows``, ``per`` and the arms: ``planner``, ``family``, ``scenario``
(without version), ``follow``, ``distance``, ``humans``, ``level`` and ``x`` (the position and
value on the suite entry's varied axis, :class:`followbench.bench.inputs.Member`).

Tests (``alpha`` 0.05, family-wise over all comparisons of one claim):

* ``better``: paired comparisons on the same episodes (:func:`followbench.bench.stats.paired_test`:
  McNemar for SR, Wilcoxon otherwise), Holm-adjusted; a comparison has a direction only when the
  test's statistic and the mean difference agree (:func:`followbench.bench.stats.agrees`).
  **holds**: every comparison significant in the claimed direction; **does not hold**: at least
  one significant the other way; else **inconclusive**.
* ``close``: equivalence within ``margin``: the paired mean difference's bootstrap CI at level
  1 - 2 alpha / m (two one-sided tests, Bonferroni over m comparisons) inside ±margin: holds; a CI
  entirely outside: does not hold; else inconclusive.
* ``trend``: the least-squares slope of the metric over ``var``, per group, with a bootstrap CI
  (episodes resampled within each value of ``var``) at level 1 - alpha / m: every slope's CI in the
  claimed direction (``direction: decreasing``) holds; one entirely on the other side: does not hold.
* ``below``: every group's mean with its bootstrap CI at level 1 - alpha / m under ``threshold``:
  holds; one CI entirely above: does not hold.
* ``paper``: our numbers against the paper's published ones (``paper`` file, tab:ciStats): SR by
  Fisher's exact test of the two success counts, means by Welch's t-test from (mean, std, n), Holm
  over the numbers: holds when none differs significantly, does not hold when one does. Only the
  paper's entries inside ``where_rows`` (planner, scenario) are the claim's numbers.

A claim whose comparisons have no episodes is **not testable: no data**; one with some data but
not all cannot hold (its verdict is inconclusive unless the data present already refute it), and
says which data are missing.
"""

from __future__ import annotations

import itertools
import math
from collections import defaultdict
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from followbench.bench.inputs import Member, base_scenario, identity, iter_values
from followbench.bench.leaderboard import rng_for, summary
from followbench.bench.stats import agrees, holm, paired_test
from followbench.errors import FollowbenchError

__all__ = ["Claim", "ClaimResult", "evaluate_claim", "load_claims", "view"]

HOLDS, FAILS, INCONCLUSIVE, NO_DATA = "holds", "does not hold", "inconclusive", "not testable: no data"
INCOMPLETE = "not testable: incomplete data"
TESTS = ("better", "close", "trend", "below", "paper")
FIELDS = ("planner", "family", "scenario", "follow", "distance", "humans", "level", "x")
#: The directions each test takes (``close`` and ``paper`` take none).
DIRECTIONS = {"better": ("higher", "lower"), "trend": ("decreasing", "increasing")}


def _metric_names() -> set[str]:
    """Names a claim's ``metric`` may take: the built-in metrics and any metric plugin's."""
    from followbench.metrics.compute import metric_names

    names = set(metric_names())
    try:
        from followbench.plugins.registry import get_registry

        names |= set(get_registry().names("metric"))
    except Exception:  # noqa: BLE001 - plugins that fail to load add no names
        pass
    return names


_KEYS = (
    "id",
    "claim",
    "quote",
    "where",
    "suite",
    "where_rows",
    "per",
    "test",
    "metric",
    "a",
    "b",
    "direction",
    "margin",
    "var",
    "threshold",
    "alpha",
    "note",
    "why",
)


@dataclass(frozen=True, slots=True)
class Claim:
    """One entry of a claims file (see the module docstring)."""

    id: str
    claim: str
    quote: str
    where: str
    suites: tuple[str, ...]
    test: str
    metrics: tuple[str, ...]
    where_rows: dict[str, Any] = field(default_factory=dict)
    per: tuple[str, ...] = ()
    a: dict[str, Any] = field(default_factory=dict)
    b: dict[str, Any] = field(default_factory=dict)
    direction: str = "higher"
    margin: float | None = None
    var: str | None = None
    threshold: float | None = None
    alpha: float = 0.05
    note: str = ""
    #: Where the measured mechanism behind a verdict that differs from the paper is written up:
    #: a Markdown link target relative to the results page (``results-why.md#anchor``).
    why: str = ""


@dataclass(slots=True)
class ClaimResult:
    """A verdict with its numbers: ``summary`` is one line for a table, ``details`` one line per
    comparison or group."""

    claim: Claim
    verdict: str
    summary: str
    details: list[str] = field(default_factory=list)


def _as_tuple(v: Any) -> tuple[Any, ...]:
    if v is None:
        return ()
    return tuple(v) if isinstance(v, list) else (v,)


def load_claims(path: str | Path) -> list[Claim]:
    """Parse a claims file; :class:`FollowbenchError` naming the entry and key on any defect."""
    import yaml

    p = Path(path)
    try:
        data = yaml.safe_load(p.read_text(encoding="utf-8"))
    except OSError as exc:
        raise FollowbenchError(f"{path}: cannot read ({exc.strerror or exc})") from None
    except yaml.YAMLError as exc:
        raise FollowbenchError(f"{path}: not valid YAML ({str(exc).splitlines()[0]})") from None
    if not isinstance(data, list):
        raise FollowbenchError(f"{path}: expected a list of claims")
    out = []
    ids: set[str] = set()
    for i, e in enumerate(data):
        where = f"{path}: claims[{i}]"
        if not isinstance(e, dict):
            raise FollowbenchError(f"{where}: expected a mapping")
        unknown = sorted(set(map(str, e)) - set(_KEYS))
        if unknown:
            raise FollowbenchError(f"{where}: unknown key(s) {unknown}")
        for k in ("id", "claim", "quote", "where", "suite", "test", "metric"):
            if k not in e:
                raise FollowbenchError(f"{where}: missing key {k!r}")
        if e["test"] not in TESTS:
            raise FollowbenchError(f"{where}.test: {e['test']!r} is not one of {', '.join(TESTS)}")
        if e["id"] in ids:
            raise FollowbenchError(f"{where}.id: {e['id']!r} is used twice")
        ids.add(e["id"])
        for k in ("per",):
            for f in _as_tuple(e.get(k)):
                if f not in FIELDS:
                    raise FollowbenchError(f"{where}.{k}: unknown field {f!r} (known: {', '.join(FIELDS)})")
        for k in ("where_rows", "a", "b"):
            for f in e.get(k) or {}:
                if f not in FIELDS:
                    raise FollowbenchError(f"{where}.{k}: unknown field {f!r} (known: {', '.join(FIELDS)})")
        c = Claim(
            id=str(e["id"]),
            claim=str(e["claim"]),
            quote=str(e["quote"]).strip(),
            where=str(e["where"]),
            suites=tuple(str(s) for s in _as_tuple(e["suite"])),
            test=str(e["test"]),
            metrics=tuple(str(m) for m in _as_tuple(e["metric"])),
            where_rows=dict(e.get("where_rows") or {}),
            per=tuple(str(f) for f in _as_tuple(e.get("per"))),
            a=dict(e.get("a") or {}),
            b=dict(e.get("b") or {}),
            direction=str(e.get("direction", "decreasing" if e["test"] == "trend" else "higher")),
            margin=None if e.get("margin") is None else float(e["margin"]),
            var=None if e.get("var") is None else str(e["var"]),
            threshold=None if e.get("threshold") is None else float(e["threshold"]),
            alpha=float(e.get("alpha", 0.05)),
            note=str(e.get("note", "")),
            why=str(e.get("why", "")).strip(),
        )
        if c.why and (any(ch.isspace() for ch in c.why) or "://" in c.why):
            raise FollowbenchError(
                f"{where}.why: expected a link target such as results-why.md#a-heading, got {c.why!r}"
            )
        known = _metric_names()
        for m in c.metrics:
            if m not in known:
                raise FollowbenchError(f"{where}.metric: unknown metric {m!r} (known: {', '.join(sorted(known))})")
        ways = DIRECTIONS.get(c.test)
        if ways is not None and c.direction not in ways:
            raise FollowbenchError(
                f"{where}.direction: {c.direction!r} is not one of {', '.join(ways)} (test {c.test})"
            )
        if c.var is not None and c.var not in FIELDS[-4:]:
            raise FollowbenchError(f"{where}.var: {c.var!r} is not one of {', '.join(FIELDS[-4:])}")
        need = {"better": ("a", "b"), "close": ("a", "b", "margin"), "trend": ("var",), "below": ("threshold",)}
        for k in need.get(c.test, ()):
            if not getattr(c, k):
                raise FollowbenchError(f"{where}: test {c.test} needs {k!r}")
        out.append(c)
    return out


# ---------------------------------------------------------------------- rows


def claim_cells(suites: dict[str, Any], names: Sequence[str]) -> dict[tuple[Any, ...], dict[str, Any]]:
    """(suite, cell) -> fields of every cell of the named suites (a cell listed by two suites
    counts once per suite)."""
    from followbench.bench.inputs import suite_cells

    return {(n, k): f for n in names for k, f in suite_cells(suites[n]).items()}


def view(m: Member) -> dict[str, Any]:
    """The fields a claim can filter and group on, of one suite member."""
    r = m.row
    humans = r.get("n_humans")
    if humans is None:
        humans = (r.get("scenario_params") or {}).get("humans")
    return {
        "planner": r["planner"],
        "family": r.get("family"),
        "scenario": base_scenario(r["scenario"]),
        "follow": r.get("follow"),
        "distance": r.get("distance"),
        "humans": humans,
        "level": m.level,
        "x": m.x,
        "row": r,
    }


def _eq(a: Any, b: Any) -> bool:
    if isinstance(a, (int, float)) and isinstance(b, (int, float)):
        return abs(float(a) - float(b)) < 1e-9
    return bool(a == b)


def _matches(v: dict[str, Any], cond: dict[str, Any]) -> bool:
    return all(any(_eq(v.get(k), x) for x in _as_tuple(want)) for k, want in cond.items())


def _arms(arm: dict[str, Any]) -> list[dict[str, Any]]:
    keys = list(arm)
    return [dict(zip(keys, combo, strict=True)) for combo in itertools.product(*(_as_tuple(arm[k]) for k in keys))]


def _label(d: dict[str, Any]) -> str:
    return ", ".join(f"{v}" if k == "planner" else f"{k} {v}" for k, v in d.items())


def _fmt(x: float | None, digits: int = 1) -> str:
    if x is None or not math.isfinite(x):
        return "n/a"
    return f"{x:+.{digits}f}" if digits < 0 else f"{x:.{digits}f}"


def _p(p: float) -> str:
    return "< 0.001" if p < 0.001 else f"{p:.3f}"


def _groups(views: list[dict[str, Any]], per: tuple[str, ...]) -> list[tuple[tuple[Any, ...], list[dict[str, Any]]]]:
    g: dict[tuple[Any, ...], list[dict[str, Any]]] = defaultdict(list)
    for v in views:
        g[tuple(v.get(f) for f in per)].append(v)
    return sorted(g.items(), key=lambda kv: tuple(str(x) for x in kv[0]))


def _glabel(per: tuple[str, ...], key: tuple[Any, ...]) -> str:
    return "; ".join(f"{f} {k}" for f, k in zip(per, key, strict=True)) if per and key else "all"


# ---------------------------------------------------------------------- evaluation


def evaluate_claim(
    claim: Claim,
    views: list[dict[str, Any]],
    *,
    paper: dict[str, Any] | None = None,
    n_boot: int = 2000,
    mode: str = "",
    cells: dict[tuple[Any, ...], dict[str, Any]] | None = None,
) -> ClaimResult:
    """The verdict of ``claim`` on ``views`` (:func:`view` of the members of the claim's suites,
    one compat mode and profile). ``cells``: the cells of the claim's suites ((suite, cell) ->
    fields, :func:`followbench.bench.inputs.suite_cells`); when given, a claim is tested only when
    each planner it involves has episodes in every cell in its scope (a claim about a pooled or
    every-planner quantity cannot be decided from part of the protocol): else its verdict is
    ``not testable: incomplete data``."""
    views = [v for v in views if _matches(v, claim.where_rows)]
    label = f"claim|{claim.id}|{mode}"
    if cells is not None:
        gap = _coverage_gap(claim, views, cells, paper or {})
        if gap is not None:
            return ClaimResult(claim, NO_DATA if not views else INCOMPLETE, gap[0], gap[1])
    if claim.test in ("better", "close"):
        return _compare(claim, views, n_boot, label)
    if claim.test == "trend":
        return _trend(claim, views, n_boot, label)
    if claim.test == "below":
        return _below(claim, views, n_boot, label)
    return _paper(claim, views, paper or {})


def _coverage_gap(
    claim: Claim, views: list[dict[str, Any]], cells: dict[tuple[Any, ...], dict[str, Any]], paper: dict[str, Any]
) -> tuple[str, list[str]] | None:
    cond = {k: v for k, v in claim.where_rows.items() if k != "planner"}
    need = [k for k, f in cells.items() if _matches(f, cond)]
    named = [p for arm in (claim.a, claim.b, claim.where_rows) for p in _as_tuple(arm.get("planner"))]
    if claim.test == "paper":
        named = [e["planner"] for e in _paper_entries(claim, paper)]
    planners = list(dict.fromkeys(named)) or sorted({v["planner"] for v in views})
    have: dict[str, set[tuple[Any, ...]]] = defaultdict(set)
    for v in views:
        have[v["planner"]] |= v["cells"]
    short = [(p, sum(1 for k in need if k not in have[p])) for p in planners]
    short = [(p, n) for p, n in short if n]
    if not short and planners:
        return None
    if not planners:
        return "no episodes", []
    by_n: dict[int, list[str]] = defaultdict(list)
    for p, n in short:
        by_n[len(need) - n].append(p)
    text = f"of the {len(need)} cells in scope, " + "; ".join(
        f"{', '.join(ps)} {'ha' + ('ve' if len(ps) > 1 else 's')} episodes in {k}" for k, ps in sorted(by_n.items())
    )
    return text, [f"– {p}: no episodes in {n} of the {len(need)} cells of {', '.join(claim.suites)}" for p, n in short]


def _verdict(ok: int, bad: int, missing: list[str], total: int) -> str:
    if total == 0 or len(missing) == total:
        return NO_DATA
    if bad:
        return FAILS
    if ok == total:
        return HOLDS
    return INCONCLUSIVE


def _tail(ok: int, bad: int, missing: list[str], total: int, what: str) -> str:
    text = f"{ok} of {total} {what} in the claimed direction, {bad} against"
    if missing:
        shown = ", ".join(missing[:4]) + (f" and {len(missing) - 4} more" if len(missing) > 4 else "")
        text += f"; no data: {shown}"
    return text


def _compare(claim: Claim, views: list[dict[str, Any]], n_boot: int, label: str) -> ClaimResult:
    drop = set(claim.a) | set(claim.b)
    comps: list[tuple[str, str, Any]] = []  # (group label, "A vs B, metric", test or None)
    groups = _groups(views, claim.per) or [((), [])]
    for key, vs in groups:
        glab = _glabel(claim.per, key)
        for a_arm in _arms(claim.a):
            for b_arm in _arms(claim.b):
                if a_arm == b_arm:
                    continue
                ra = [v for v in vs if _matches(v, a_arm)]
                rb = [v for v in vs if _matches(v, b_arm)]
                for m in claim.metrics:
                    va = {identity(v["row"], drop): x for v, x in zip(ra, iter_values([v["row"] for v in ra], m))}
                    vb = {identity(v["row"], drop): x for v, x in zip(rb, iter_values([v["row"] for v in rb], m))}
                    common = sorted((k for k in set(va) & set(vb) if va[k] is not None and vb[k] is not None), key=repr)
                    name = f"{_label(a_arm)} vs {_label(b_arm)}, {m}"
                    if not common:
                        comps.append((glab, name, None))
                        continue
                    xs = [va[k] for k in common]
                    ys = [vb[k] for k in common]
                    comps.append((glab, name, (xs, ys)))
    present = [c for c in comps if c[2] is not None]
    m_ = max(1, len(present))
    level = 1.0 - 2.0 * claim.alpha / m_ if claim.test == "close" else 0.95
    tests = [
        (g, n, paired_test(xy[0], xy[1], rng_for(f"{label}|{g}|{n}"), n_boot=n_boot, level=level))
        for g, n, xy in present
    ]
    adj = holm([t.p for _, _, t in tests]) if tests else []
    ok = bad = 0
    details = []
    sign = -1.0 if claim.direction == "lower" else 1.0
    for (g, n, t), p in zip(tests, adj, strict=True):
        d = t.mean_diff or 0.0
        if claim.test == "better":
            way = agrees(t)  # the test's direction, when the mean difference's sign agrees
            sig = p < claim.alpha and way != 0
            good = sig and sign * way > 0
            worse = sig and sign * way < 0
            mark = "✓" if good else ("✗" if worse else "~")
            text = (
                f"{mark} {g}: {n}: {t.mean_a:.2f} vs {t.mean_b:.2f}, Δ {d:+.2f} [{_fmt(t.ci_low, 2)}, "
                f"{_fmt(t.ci_high, 2)}], {t.n_pairs} pairs, {t.test} p_Holm {_p(p)}"
            )
        else:
            lo, hi = t.ci_low, t.ci_high
            mg = claim.margin or 0.0
            if lo is None or hi is None:
                good = worse = False
            else:
                good = -mg <= lo and hi <= mg
                worse = lo > mg or hi < -mg
            mark = "✓" if good else ("✗" if worse else "~")
            text = (
                f"{mark} {g}: {n}: {t.mean_a:.2f} vs {t.mean_b:.2f}, Δ {d:+.2f}, {100 * level:.1f} % CI "
                f"[{_fmt(lo, 2)}, {_fmt(hi, 2)}] (margin ±{mg:g}), {t.n_pairs} pairs"
            )
        ok += good
        bad += worse
        details.append(text)
    missing = [f"{g}: {n}" for g, n, xy in comps if xy is None]
    details += [f"– {x}: no paired episodes" for x in missing]
    verdict = _verdict(ok, bad, missing, len(comps))
    return ClaimResult(claim, verdict, _tail(ok, bad, missing, len(comps), "comparisons"), details)


def _slope_ci(x: np.ndarray, y: np.ndarray, rng: np.random.Generator, n_boot: int, level: float) -> tuple[float, ...]:
    def slope(xx: np.ndarray, yy: np.ndarray) -> np.ndarray:
        xm = xx.mean(axis=-1, keepdims=True)
        ym = yy.mean(axis=-1, keepdims=True)
        den = ((xx - xm) ** 2).sum(axis=-1)
        return np.asarray(((xx - xm) * (yy - ym)).sum(axis=-1) / np.where(den > 0, den, np.nan))

    s0 = float(slope(x, y))
    idx_parts = []
    for v in np.unique(x):
        where = np.flatnonzero(x == v)
        idx_parts.append(where[rng.integers(0, where.size, size=(n_boot, where.size))])
    idx = np.concatenate(idx_parts, axis=1)
    boots = slope(x[idx], y[idx])
    lo, hi = np.nanpercentile(boots, [50.0 * (1.0 - level), 50.0 * (1.0 + level)])
    return s0, float(lo), float(hi)


def _trend(claim: Claim, views: list[dict[str, Any]], n_boot: int, label: str) -> ClaimResult:
    items = []
    for key, vs in _groups(views, claim.per):
        for m in claim.metrics:
            pts = [
                (float(v[claim.var or "x"]), y)
                for v, y in zip(vs, iter_values([v["row"] for v in vs], m))
                if y is not None and v.get(claim.var or "x") is not None
            ]
            items.append((_glabel(claim.per, key), m, pts))
    usable = [it for it in items if len({x for x, _ in it[2]}) >= 2]
    level = 1.0 - claim.alpha / max(1, len(usable))
    down = claim.direction != "increasing"
    ok = bad = 0
    details = []
    missing = []
    for g, m, pts in items:
        xs = sorted({x for x, _ in pts})
        if len(xs) < 2:
            missing.append(f"{g}: {m}")
            continue
        x = np.array([p[0] for p in pts])
        y = np.array([p[1] for p in pts])
        s, lo, hi = _slope_ci(x, y, rng_for(f"{label}|{g}|{m}"), n_boot, level)
        good = hi < 0 if down else lo > 0
        worse = lo > 0 if down else hi < 0
        ok += good
        bad += worse
        means = ", ".join(f"{xv:g}: {y[x == xv].mean():.1f}" for xv in xs)
        details.append(
            f"{'✓' if good else ('✗' if worse else '~')} {g}: {m} slope {s:+.3f} per {claim.var} "
            f"[{lo:+.3f}, {hi:+.3f}] ({100 * level:.1f} % CI), means by {claim.var}: {means}"
        )
    details += [f"– {x}: fewer than two values of {claim.var}" for x in missing]
    total = len(items)
    return ClaimResult(claim, _verdict(ok, bad, missing, total), _tail(ok, bad, missing, total, "groups"), details)


def _below(claim: Claim, views: list[dict[str, Any]], n_boot: int, label: str) -> ClaimResult:
    groups = _groups(views, claim.per)
    n = max(1, len(groups) * len(claim.metrics))
    level = 1.0 - claim.alpha / n
    thr = claim.threshold if claim.threshold is not None else 0.0
    ok = bad = 0
    details = []
    for key, vs in groups:
        for m in claim.metrics:
            s = summary([v["row"] for v in vs], m, f"{label}|{key}", n_boot, level=level)
            if s.mean is None or s.ci_high is None:
                continue
            good = s.ci_high < thr
            worse = s.ci_low > thr
            ok += good
            bad += worse
            details.append(
                f"{'✓' if good else ('✗' if worse else '~')} {_glabel(claim.per, key)}: {m} {s.mean:.1f} "
                f"[{s.ci_low:.1f}, {s.ci_high:.1f}] ({100 * level:.1f} % CI; threshold {thr:g}), {s.n_valid} episodes"
            )
    total = len(details)
    return ClaimResult(claim, _verdict(ok, bad, [], total), _tail(ok, bad, [], total, "groups"), details)


def _paper_entries(claim: Claim, paper: dict[str, Any]) -> list[dict[str, Any]]:
    """The paper's tab:ciStats entries in the claim's scope (its ``where_rows`` on planner and
    scenario): an entry outside it is not a number the claim is about."""
    cond = {k: v for k, v in claim.where_rows.items() if k in ("planner", "scenario")}
    return [e for e in paper.get("cistats") or [] if _matches({"planner": e["planner"], "scenario": e["scene"]}, cond)]


def _paper(claim: Claim, views: list[dict[str, Any]], paper: dict[str, Any]) -> ClaimResult:
    from scipy.stats import fisher_exact, ttest_ind_from_stats

    table = _paper_entries(claim, paper)
    by: dict[tuple[str, str], list[dict[str, Any]]] = defaultdict(list)
    for v in views:
        by[(v["planner"], v["scenario"])].append(v["row"])
    comps: list[tuple[str, float, str]] = []
    missing = []
    for e in table:
        rows = by.get((e["planner"], e["scene"]), [])
        for m in claim.metrics:
            if m not in e:
                continue
            name = f"{e['planner']} {e['scene']} {m}"
            vals = [x for x in iter_values(rows, m) if x is not None]
            if len(vals) < 2:
                missing.append(name)
                continue
            ref = e[m]
            n_ref = int(e.get("n", 100))
            if m == "sr":
                k = round(sum(1 for x in vals if x == 100.0))
                k_ref = round(float(ref) * n_ref / 100.0)
                p = float(fisher_exact([[k, len(vals) - k], [k_ref, n_ref - k_ref]])[1])
                text = f"{name}: ours {100 * k / len(vals):.1f} ({k}/{len(vals)}) vs paper {float(ref):.1f}"
            else:
                mean_ref, std_ref = float(ref[0]), float(ref[1])
                arr = np.asarray(vals)
                p = float(
                    ttest_ind_from_stats(
                        arr.mean(), arr.std(ddof=1), arr.size, mean_ref, std_ref, n_ref, equal_var=False
                    ).pvalue
                )
                text = f"{name}: ours {arr.mean():.2f} ± {arr.std(ddof=1):.2f} vs paper {mean_ref:.2f} ± {std_ref:.2f}"
            comps.append((name, p, text))
    adj = holm([p for _, p, _ in comps]) if comps else []
    ok = bad = 0
    details = []
    for (_, _, text), p in zip(comps, adj, strict=True):
        differs = p < claim.alpha
        ok += not differs
        bad += differs
        details.append(f"{'✗' if differs else '✓'} {text}, p_Holm {_p(p)}")
    details += [f"– {x}: no episodes" for x in missing]
    total = len(comps) + len(missing)
    tail = f"{ok} of {total} numbers consistent with the paper's, {bad} significantly different"
    if missing:
        tail += f"; no data: {len(missing)}"
    return ClaimResult(claim, _verdict(ok, bad, missing, total), tail, details)


def suite_views(members_of: dict[str, list[Member]], suites: Sequence[str]) -> list[dict[str, Any]]:
    """:func:`view` of every member of the named suites, each row once (``cells``: the
    (suite, cell) of each of those suites it belongs to)."""
    seen: dict[str, dict[str, Any]] = {}
    for s in suites:
        for m in members_of.get(s, []):
            v = seen.get(m.row["key"])
            if v is None:
                v = seen[m.row["key"]] = view(m)
                v["cells"] = set()
            v["cells"].update((s, c) for c in (m.cells or (m.cell,)))
    return list(seen.values())
