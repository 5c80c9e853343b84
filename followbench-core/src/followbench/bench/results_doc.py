"""The results page (``docs/results.md``): the paper's experiments from our episodes.

:func:`build_results_doc` reads results stores and/or compact exports
(:mod:`followbench.bench.inputs`), selects the episodes of each of the paper's suites
(``paper-cistats``; the Table V dimensions ``trajectories``, ``dynamic-h``, ``layout-h``,
``layout-o``, ``dynamic-f``, ``layout-f``, whose union is ``paper-table5``), and writes, per
compat mode and metric profile present (our defaults with profile ``paper``; ``--compat released``
with ``followbench-v1``):

* which planners have how many of each suite's episodes, and for those missing, the ``fb bench``
  command that makes them;
* the paper's claims (a claims file, :mod:`followbench.bench.claims`) with verdicts computed from
  our numbers;
* tab:ciStats beside the paper's numbers, and a leaderboard (:mod:`followbench.bench.leaderboard`);
  tab:planTime beside our planning times;
* per family (Fig. expAverage) and per Table V dimension and level (Figs. expHumanOccupancy,
  expFollowDist): SR, ASR, SSR, TVR, TinTPerson, TinPrivate, path length, jerk and planning time,
  mean and 95 % percentile-bootstrap CI (seeded by the cell's label: regenerating gives the same
  bytes);
* the figures, as PNG files in ``figures_dir`` (linked relative to the page).
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from followbench.bench.claims import ClaimResult, claim_cells, evaluate_claim, load_claims, suite_views
from followbench.bench.inputs import Member, base_scenario, identity, load_inputs, members, suite_cells
from followbench.bench.leaderboard import Leaderboard, leaderboard, summary
from followbench.errors import FollowbenchError

__all__ = ["DIMENSIONS", "RESULT_METRICS", "ResultsDoc", "board_markdown", "build_results_doc", "mode_label"]

#: (metric, label, unit) of the results tables.
RESULT_METRICS: tuple[tuple[str, str, str], ...] = (
    ("sr", "SR", "%"),
    ("asr", "ASR", "%"),
    ("ssr", "SSR", "%"),
    ("tvr", "TVR", "%"),
    ("tin_tperson", "TinTPerson", "%"),
    ("tin_private", "TinPrivate", "%"),
    ("path_length", "PL", "m"),
    ("jerk", "Jerk", "m/s³"),
    ("plan_time_mean_ms", "Plan time", "ms"),
)
#: Table V's dimensions: (bundled suite, the paper's name, what varies).
DIMENSIONS: tuple[tuple[str, str, str], ...] = (
    ("trajectories", "Target Trajectory", "the eight target paths"),
    ("dynamic-h", "Dynamic (H)", "humans 5-30 in four crowd flows"),
    ("layout-h", "Layout (H)", "humans per layout, levels 1-4"),
    ("layout-o", "Layout (O)", "passage width / obstacles per layout, levels 1-4"),
    ("dynamic-f", "Dynamic (F)", "following distance 1.0-2.5 m, 20 humans"),
    ("layout-f", "Layout (F)", "following distance 1.0-2.5 m in the layouts"),
)
CISTATS = "paper-cistats"
#: The reduced Table V protocol the page asks for (20 seeds per cell).
S20 = "paper-table5-s20"
FAMILIES = ("trajectory", "crowd", "layout")
#: The paper's planners and ours, in the paper's order (planners outside it follow, sorted).
PLANNER_ORDER = ("sfm", "dwa", "dwa-traj", "mpc", "mpc-traj", "mpc-ds", "bso-hfc", "rl", "adap-rpf")
DEFAULT_MODE = ("followbench", "paper")


def mode_label(mode: tuple[str, str]) -> str:
    compat, profile = mode
    return f"our defaults (profile {profile})" if compat == "followbench" else f"compat {compat} (profile {profile})"


def _mode_slug(mode: tuple[str, str]) -> str:
    return "" if mode == DEFAULT_MODE else f"-{mode[0]}-{mode[1]}"


def _porder(names: Sequence[str]) -> list[str]:
    rank = {p: i for i, p in enumerate(PLANNER_ORDER)}
    return sorted(set(names), key=lambda p: (rank.get(p, len(rank)), p))


def _f(x: float | None) -> str:
    if x is None or not math.isfinite(x):
        return "n/a"
    a = abs(x)
    return f"{x:.1f}" if a >= 10 else (f"{x:.2f}" if a >= 0.1 else f"{x:.3f}")


def _pub(x: Any) -> str:
    """A published number as the paper prints it (``23.96``, ``47.0``), not re-rounded."""
    return repr(float(x))


def _ci(s: Any) -> str:
    if s is None or s.mean is None:
        return "–"
    if s.ci_low is None:
        return _f(s.mean)
    return f"{_f(s.mean)} [{_f(s.ci_low)}, {_f(s.ci_high)}]"


def _table(head: Sequence[str], body: Sequence[Sequence[Any]]) -> list[str]:
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join("---" for _ in head) + "|"]
    lines += ["| " + " | ".join(str(c).replace("|", "\\|") for c in row) + " |" for row in body]
    return lines


@dataclass(slots=True)
class ResultsDoc:
    """What :func:`build_results_doc` wrote."""

    path: Path
    n_rows: int
    figures: list[Path] = field(default_factory=list)
    claims: list[tuple[str, str, str]] = field(default_factory=list)  # (claim id, mode, verdict)
    missing: list[str] = field(default_factory=list)  # the fb bench commands still to run

    def as_dict(self) -> dict[str, Any]:
        return {
            "path": str(self.path),
            "n_rows": self.n_rows,
            "figures": [str(p) for p in self.figures],
            "claims": [{"id": i, "mode": m, "verdict": v} for i, m, v in self.claims],
            "missing": self.missing,
        }


def board_markdown(board: Leaderboard) -> list[str]:
    """A leaderboard as a Markdown table."""
    head = ["rank", "planner", "episodes", *(f"{lab} ({u})" for _, lab, u in board.shown)]
    head += [f"Δ{board.metric.upper()} vs leader [CI], p_Holm", "significantly better than"]
    body = []
    for s in board.standings:
        vs = "–"
        if s.vs_leader is not None and s.vs_leader.n_pairs:
            t = s.vs_leader
            p = "< 0.001" if (s.p_vs_leader or 0) < 0.001 else f"{s.p_vs_leader:.3f}"
            vs = f"{t.mean_diff:+.1f} [{_f(t.ci_low)}, {_f(t.ci_high)}] ({t.n_pairs} pairs), {p}"
        elif s.vs_leader is not None:
            vs = "no common episodes" if s.rank is not None else "no common episodes with any other planner: not ranked"
        body.append(
            [
                "–" if s.rank is None else s.rank,
                s.planner,
                s.n,
                *(_ci(s.summaries.get(m)) for m, _, _ in board.shown),
                vs,
                ", ".join(s.beats) or "–",
            ]
        )
    return _table(head, body)


class _Ctx:
    def __init__(self, rows: list[dict[str, Any]], n_boot: int) -> None:
        from followbench.suite import load_suite

        self.n_boot = n_boot
        self.rows = rows
        self.suites = {n: load_suite(n) for n in (CISTATS, "paper-table5", S20, *(d for d, _, _ in DIMENSIONS))}
        by_mode: dict[tuple[str, str], list[dict[str, Any]]] = defaultdict(list)
        for r in rows:
            by_mode[(str(r.get("compat") or "followbench"), str(r.get("profile")))].append(r)
        self.modes = sorted(by_mode, key=lambda m: (m != DEFAULT_MODE, m[0] != "released", m))
        if DEFAULT_MODE not in self.modes:
            self.modes.insert(0, DEFAULT_MODE)
        self.members: dict[tuple[str, str], dict[str, list[Member]]] = {
            mode: {n: members(s, by_mode.get(mode, [])) for n, s in self.suites.items()} for mode in self.modes
        }
        self.expected = {n: _n_unique(s) for n, s in self.suites.items()}
        self.cells = {n: suite_cells(s) for n, s in self.suites.items()}
        self._full: dict[tuple[tuple[str, str], str], list[Member]] = {}
        self._per_position: dict[str, list[int]] = {}

    def per_position(self, suite: str) -> list[int]:
        """Distinct episodes of ``suite`` at each seed position (``fb bench --seeds k:k+1``)."""
        if suite not in self._per_position:
            s = self.suites[suite]
            n = max(map(len, _seed_lists(s)))
            self._per_position[suite] = [_n_unique(s, slice(k, k + 1)) for k in range(n)]
        return self._per_position[suite]

    def complete(self, mode: tuple[str, str], suite: str) -> tuple[list[str], dict[str, int]]:
        """Planners with episodes in every cell of ``suite``, and the others' count of covered cells."""
        have: dict[str, set[Any]] = defaultdict(set)
        for m in self.members[mode][suite]:
            have[m.row["planner"]].add(m.cell)
        n = len(self.cells[suite])
        full = [p for p in _porder(list(have)) if len(have[p]) == n]
        part = {p: len(have[p]) for p in _porder(list(have)) if len(have[p]) < n}
        return full, part

    def full(self, mode: tuple[str, str], suite: str) -> list[Member]:
        """Members of ``suite`` of the planners with episodes in all its cells."""
        key = (mode, suite)
        if key not in self._full:
            keep = set(self.complete(mode, suite)[0])
            self._full[key] = [m for m in self.members[mode][suite] if m.row["planner"] in keep]
        return self._full[key]

    def partial_note(self, mode: tuple[str, str], suite: str, shown: str) -> list[str]:
        _, part = self.complete(mode, suite)
        if not part:
            return []
        n = len(self.cells[suite])
        who = ", ".join(f"{p} ({k} of {n} cells)" for p, k in part.items())
        cmd = _command("paper-table5-s20" if suite != CISTATS else CISTATS, list(part), mode)
        return [
            f"Not in {shown} (episodes in part of the suite's cells only, so their pooled numbers would not be "
            f"comparable): {who}. Complete them with `{cmd}`.",
            "",
        ]

    def distinct(self, mode: tuple[str, str], suite: str) -> dict[str, int]:
        """Planner -> its number of distinct episodes of ``suite`` (as :func:`_n_unique` counts them)."""
        seen: dict[str, set[Any]] = defaultdict(set)
        for m in self.members[mode][suite]:
            r = m.row
            seen[r["planner"]].add(identity(r, ("planner",)))
        return {p: len(v) for p, v in seen.items()}

    def rows_of(self, mode: tuple[str, str], suite: str) -> list[dict[str, Any]]:
        return [m.row for m in self.members[mode][suite]]


def _n_unique(suite: Any, first_seeds: Any = None) -> int:
    """Distinct episodes of a suite (an episode listed by two entries counts once); ``first_seeds``
    as :meth:`followbench.suite.Suite.episodes` takes it."""
    seen = set()
    for e in suite.episodes(first_seeds=first_seeds):
        seen.add((base_scenario(e.scenario), tuple(sorted(e.params)), e.follow, e.seed))
    return len(seen)


def _seed_lists(suite: Any) -> list[list[int]]:
    return [list(e.seeds if e.seeds is not None else suite.seeds) for e in suite.scenarios]


def _leading_positions(ctx: _Ctx, mode: tuple[str, str], name: str, planner: str) -> int:
    """How many leading seed positions of suite ``name`` (``fb bench --seeds``: position k of every
    entry's seed list) hold every distinct episode for ``planner``."""
    lists, want = _seed_lists(ctx.suites[name]), ctx.per_position(name)
    have: dict[int, set[Any]] = defaultdict(set)
    for m in ctx.members[mode][name]:
        if m.row["planner"] == planner:
            have[lists[m.entry].index(m.row["seed"])].add(identity(m.row, ("planner",)))
    k = 0
    while k < len(want) and len(have[k]) >= want[k]:
        k += 1
    return k


def _command(suite: str, planners: Sequence[str], mode: tuple[str, str], first: int = 0, n_positions: int = 0) -> str:
    """``fb bench`` of ``suite``; from seed position ``first`` on (a shard ``--seeds first:n_positions``)."""
    compat = " --compat released" if mode[0] == "released" else ""
    seeds = f" --seeds {first}:{n_positions}" if 0 < first < n_positions else ""
    return f"fb bench {suite} --planners {','.join(planners)}{seeds} --workers 2{compat} --store STORE"


def _coverage(ctx: _Ctx, planners: list[str], out: ResultsDoc) -> list[str]:
    lines = [
        "## What the inputs hold",
        "",
        "Episodes per planner of each suite (distinct episodes; Table V suites at 20 seeds hold 20 % of the "
        "full protocol's). A dash: none yet.",
        "",
    ]
    suites = [CISTATS, *(d for d, _, _ in DIMENSIONS)]
    for mode in ctx.modes:
        lines += [f"**{mode_label(mode)}**", ""]
        body = []
        for p in planners:
            cells = []
            for s in suites:
                n = sum(1 for m in ctx.members[mode][s] if m.row["planner"] == p)
                cells.append(f"{n}" if n else "–")
            body.append([p, *cells])
        lines += _table(["planner", *(f"{s} (of {ctx.expected[s]})" for s in suites)], body)
        lines.append("")
    todo = []
    for mode in ctx.modes:
        for s in (CISTATS, S20):  # a planner is done with a suite when it has every one of its episodes
            n_have = ctx.distinct(mode, s)
            need = [p for p in planners if n_have.get(p, 0) < ctx.expected[s]]
            if need:
                # the positions every planner still lacking episodes has in full, left out (a shard)
                first = min(_leading_positions(ctx, mode, s, p) for p in need)
                cmd = _command(s, need, mode, first, len(ctx.per_position(s)))
                short = [f"{p} {n_have[p]}" for p in need if n_have.get(p)]
                if short:
                    cmd += f"  # {ctx.expected[s]} episodes each; so far {', '.join(short)}"
                todo.append(cmd)
    out.missing = todo
    if todo:
        lines += [
            "Still to run (each into a store of its own, then exported into `results/`; see results/README.md):",
            "",
        ]
        lines += ["```bash", *todo, "```", ""]
    return lines


def _cistats(ctx: _Ctx, paper: dict[str, Any], figures: dict[str, Path], rel: str) -> list[str]:
    lines = ["## tab:ciStats: Perpendicular Crossing (20 humans) and Cluttered Space (20 obstacles, 30 humans)", ""]
    lines += [
        "Suite `paper-cistats`: back following at 1.5 m, 100 seeds per scene. Cells: mean [95 % bootstrap CI]; "
        "TinTPerson and Jerk also ± std, as the paper reports them. The paper's rows (MPC family only) are "
        "beside ours.",
        "",
    ]
    names = paper.get("names", {})
    ref = {(e["planner"], e["scene"]): e for e in paper.get("cistats", [])}
    for mode in ctx.modes:
        rows = ctx.rows_of(mode, CISTATS)
        lines += [f"### {mode_label(mode)}", ""]
        if not rows:
            lines += [f"No episodes yet: run `{_command(CISTATS, ['PLANNERS'], mode)}`.", ""]
            continue
        body = []
        by = defaultdict(list)
        for r in rows:
            by[(base_scenario(r["scenario"]), r["planner"])].append(r)
        scenes = [s for s in ("perpendicular", "cluttered") if any(k[0] == s for k in by)]
        for scene in scenes:
            for p in _porder([k[1] for k in by if k[0] == scene]):
                rs = by[(scene, p)]
                lab = f"cistats|{mode}|{scene}|{p}"
                sr, tp, jk = (summary(rs, m, lab, ctx.n_boot) for m in ("sr", "tin_tperson", "jerk"))
                asr, ssr = (summary(rs, m, lab, ctx.n_boot) for m in ("asr", "ssr"))
                body.append(
                    [
                        scene,
                        p,
                        len(rs),
                        _ci(sr),
                        _ci(asr),
                        _ci(ssr),
                        f"{_ci(tp)} ± {_f(tp.std)}",
                        f"{_ci(jk)} ± {_f(jk.std)}",
                    ]
                )
                e = ref.get((p, scene))
                if e is not None:
                    body.append(
                        [
                            scene,
                            f"paper: {names.get(p, p)}",
                            e.get("n", 100),
                            _pub(e["sr"]),
                            "",
                            "",
                            f"{_pub(e['tin_tperson'][0])} ± {_pub(e['tin_tperson'][1])}",
                            f"{_pub(e['jerk'][0])} ± {_pub(e['jerk'][1])}",
                        ]
                    )
        lines += _table(
            ["scene", "planner", "n", "SR (%)", "ASR (%)", "SSR (%)", "TinTPerson (%)", "Jerk (m/s³)"], body
        )
        lines += ["", f"Leaderboard on `paper-cistats` ({mode_label(mode)}), ranked on SR:", ""]
        lines += board_markdown(leaderboard(rows, "sr", n_boot=ctx.n_boot, label=f"board|{CISTATS}|{mode}"))
        lines.append("")
        fig = figures.get(f"cistats{_mode_slug(mode)}")
        if fig is not None:
            lines += [f"![tab:ciStats, {mode_label(mode)}]({rel}/{fig.name})", ""]
    return lines


def _plan_time(ctx: _Ctx, paper: dict[str, Any]) -> list[str]:
    ref = paper.get("plan_time_ms") or {}
    lines = ["## tab:planTime: planning time", ""]
    lines += [
        "Our `plan_time_mean_ms` (the wall time of `plan()`, mean per episode) over the `paper-cistats` episodes "
        "of each planner: mean [95 % bootstrap CI] ± std across episodes, beside the paper's tab:planTime (mean "
        '± "variance", as the paper labels it; an Intel i9-12900K). Ours come from the 2-core development '
        "machine (results/README.md), where other processes may run beside a sweep and stretch wall time: compare "
        "the planners' order and ratios, not the milliseconds.",
        "",
    ]
    names = paper.get("names", {})
    for mode in ctx.modes:
        by: dict[str, list[dict[str, Any]]] = defaultdict(list)
        for r in ctx.rows_of(mode, CISTATS):
            by[r["planner"]].append(r)
        planners = _porder([*by, *ref])
        body = []
        for pl in planners:
            rs = by.get(pl, [])
            sm = summary(rs, "plan_time_mean_ms", f"plantime|{mode}|{pl}", ctx.n_boot) if rs else None
            ours = f"{_ci(sm)} ± {_f(sm.std)}" if sm is not None and sm.mean is not None else "–"
            e = ref.get(pl)
            theirs = f"{_pub(e[0])} ± {_pub(e[1])}" if e is not None else "–"
            body.append([pl, names.get(pl, pl), len(rs) or "–", ours, theirs])
        lines += [f"**{mode_label(mode)}**", ""]
        lines += _table(["planner", "paper's name", "episodes", "ours (ms)", "paper (ms)"], body)
        lines.append("")
    return lines


def _metric_table(
    groups: list[tuple[list[str], list[dict[str, Any]]]], head: list[str], lab: str, n_boot: int
) -> list[str]:
    body = []
    for key, rs in groups:
        body.append(
            [*key, len(rs), *(_ci(summary(rs, m, f"{lab}|{'|'.join(key)}", n_boot)) for m, _, _ in RESULT_METRICS)]
        )
    return _table([*head, "n", *(f"{lab_} ({u})" for _, lab_, u in RESULT_METRICS)], body)


def _families(ctx: _Ctx, figures: dict[str, Path], rel: str) -> list[str]:
    lines = ["## Fig. expAverage: every scenario, per family", ""]
    lines += [
        "All Table V episodes (`paper-table5`, or its 20-seed subset `paper-table5-s20`) per scenario family: "
        "trajectory (the eight target paths), crowd (the four crowd flows, Dynamic H and F), layout (corridor, "
        "intersection, doorway, cluttered: Layout H, O and F). Cells: mean [95 % bootstrap CI].",
        "",
    ]
    for mode in ctx.modes:
        full, _ = ctx.complete(mode, "paper-table5")
        rows = [r for r in ctx.rows_of(mode, "paper-table5") if r["planner"] in full]
        lines += [f"### {mode_label(mode)}", ""]
        lines += ctx.partial_note(mode, "paper-table5", "this section")
        if not rows:
            lines += [f"No Table V episodes yet: run `{_command('paper-table5-s20', ['PLANNERS'], mode)}`.", ""]
            continue
        by = defaultdict(list)
        for r in rows:
            by[(str(r.get("family")), r["planner"])].append(r)
        groups = [
            ([fam, p], by[(fam, p)])
            for fam in FAMILIES
            for p in _porder([k[1] for k in by if k[0] == fam])
            if by.get((fam, p))
        ]
        lines += _metric_table(groups, ["family", "planner"], f"fam|{mode}", ctx.n_boot)
        lines.append("")
        for fam in FAMILIES:
            fam_rows = [r for r in rows if r.get("family") == fam]
            if len({r["planner"] for r in fam_rows}) >= 2:
                lines += [f"Leaderboard, family {fam}, ranked on SR:", ""]
                lines += board_markdown(leaderboard(fam_rows, "sr", n_boot=ctx.n_boot, label=f"board|fam|{fam}|{mode}"))
                lines.append("")
        fig = figures.get(f"expAverage{_mode_slug(mode)}")
        if fig is not None:
            lines += [f"![Fig. expAverage, {mode_label(mode)}]({rel}/{fig.name})", ""]
    return lines


def _dimensions(ctx: _Ctx, figures: dict[str, Path], rel: str) -> list[str]:
    lines = ["## Table V, per dimension", ""]
    lines += [
        "Each dimension's episodes (its bundled suite; any seeds present), per planner and following mode "
        "(all metrics, pooled over the dimension), then SR per level of the varied quantity.",
        "",
    ]
    for suite, title, what in DIMENSIONS:
        lines += [f"### {title} (`{suite}`: {what})", ""]
        for mode in ctx.modes:
            full, _ = ctx.complete(mode, suite)
            mem = [m for m in ctx.members[mode][suite] if m.row["planner"] in full]
            lines += [f"**{mode_label(mode)}**", ""]
            lines += ctx.partial_note(mode, suite, "these tables")
            if not mem:
                lines += [
                    f"No episodes yet: run `{_command('paper-table5-s20', ['PLANNERS'], mode)}` "
                    f"(or `{_command(suite, ['PLANNERS'], mode)}` for this dimension alone).",
                    "",
                ]
                continue
            by = defaultdict(list)
            for m in mem:
                by[(m.row["planner"], str(m.row.get("follow")))].append(m.row)
            groups = [
                ([p, f], by[(p, f)]) for p in _porder([k[0] for k in by]) for f in ("back", "side") if by.get((p, f))
            ]
            lines += _metric_table(groups, ["planner", "follow"], f"dim|{suite}|{mode}", ctx.n_boot)
            lines.append("")
            levels = sorted({(m.level, m.var) for m in mem if m.level is not None}, key=lambda t: (t[0], str(t[1])))
            if levels:
                var = levels[0][1]
                lv = sorted({m.level for m in mem if m.level is not None})
                xs: dict[int, set[str]] = defaultdict(set)
                for m in mem:
                    if m.level is not None:
                        xs[m.level].add(f"{m.x:g}")
                by_l = defaultdict(list)
                for m in mem:
                    by_l[(m.row["planner"], str(m.row.get("follow")), m.level)].append(m.row)
                body = []
                for p, f in ((k[0], k[1]) for k, _ in groups):
                    cells = [
                        _ci(summary(by_l[(p, f, lev)], "sr", f"lvl|{suite}|{mode}|{p}|{f}|{lev}", ctx.n_boot))
                        for lev in lv
                    ]
                    body.append([p, f, *cells])
                head = ["planner", "follow", *(f"{var} {'/'.join(sorted(xs[lev], key=float))}" for lev in lv)]
                if suite in ("layout-h", "layout-o"):
                    head = [
                        "planner",
                        "follow",
                        *(f"level {lev} ({var} {'/'.join(sorted(xs[lev], key=float))})" for lev in lv),
                    ]
                lines += ["SR (%) per level:", "", *_table(head, body), ""]
        fig_key = {"dynamic-h": "expHumanOccupancy", "dynamic-f": "expFollowDist"}.get(suite)
        for mode in ctx.modes:
            fig = figures.get(f"{fig_key}{_mode_slug(mode)}") if fig_key else None
            if fig is not None:
                lines += [f"![{fig_key}, {mode_label(mode)}]({rel}/{fig.name})", ""]
    return lines


def _claims_section(
    ctx: _Ctx, claims_path: str | Path | None, paper: dict[str, Any], out: ResultsDoc
) -> tuple[list[str], list[str]]:
    lines = ["## The paper's claims, checked", ""]
    if claims_path is None:
        return [*lines, "No claims file was given (`--claims results/claims.yaml`).", ""], []
    claims = load_claims(claims_path)
    lines += [
        f"One row per claim of `{Path(claims_path).name}`: the paper's sentence, where it is, the test, and the "
        "verdict computed from our episodes in each mode (holds / does not hold / inconclusive / not testable: no "
        "data; see `followbench.bench.claims` for the tests: paired McNemar or Wilcoxon with Holm's correction, "
        "equivalence within a margin, slopes and thresholds with Bonferroni-adjusted bootstrap CIs). Where our "
        "defaults and the released behaviours disagree, the released-behaviour column is the ablation that "
        "moves the verdict. The comparisons behind each verdict follow the table.",
        "",
    ]
    head = ["claim", "paper", "test", *(mode_label(m) for m in ctx.modes)]
    body = []
    detail = ["## The claims' comparisons", ""]
    for c in claims:
        cells = []
        detail += [f"### {c.id}", "", f"> {c.quote}", "", f"{c.where}. {c.claim.rstrip('.')}.", ""]
        if c.note:
            detail += [c.note, ""]
        if c.why:
            page = c.why.partition("#")[0] or c.why
            detail += [f"Why our verdicts differ from the paper's: the measured mechanism is in [{page}]({c.why}).", ""]
        for mode in ctx.modes:
            views = suite_views(ctx.members[mode], c.suites)
            res: ClaimResult = evaluate_claim(
                c, views, paper=paper, n_boot=ctx.n_boot, mode=f"{mode}", cells=claim_cells(ctx.suites, c.suites)
            )
            out.claims.append((c.id, f"{mode[0]}/{mode[1]}", res.verdict))
            cells.append(f"**{res.verdict}**: {res.summary}")
            detail += [f"{mode_label(mode)}: **{res.verdict}**", ""]
            detail += [f"- {d}" for d in res.details] or ["- no episodes"]
            detail.append("")
        metrics = ", ".join(c.metrics)
        test = f"{c.test} ({metrics}; suite {', '.join(c.suites)})"
        why = f" ([why ours differ]({c.why}))" if c.why else ""
        body.append([f"**{c.id}**: {c.claim}{why}", f"“{_short(c.quote)}” ({c.where})", test, *cells])
    return lines + _table(head, body) + [""], detail


def _short(text: str, n: int = 220) -> str:
    t = " ".join(text.split())
    return t if len(t) <= n else t[: n - 1].rstrip() + "…"


def _load_paper(path: str | Path | None) -> dict[str, Any]:
    if path is None:
        return {}
    import yaml

    try:
        data = yaml.safe_load(Path(path).read_text(encoding="utf-8"))
    except OSError as exc:
        raise FollowbenchError(f"{path}: cannot read ({exc.strerror or exc})") from None
    except yaml.YAMLError as exc:
        raise FollowbenchError(f"{path}: not valid YAML ({str(exc).splitlines()[0]})") from None
    if not isinstance(data, dict):
        raise FollowbenchError(f"{path}: expected a mapping (names, cistats)")
    for i, e in enumerate(data.get("cistats") or []):
        where = f"{path}: cistats[{i}]"
        if not isinstance(e, dict) or not {"planner", "scene", "sr", "tin_tperson", "jerk"} <= set(e):
            raise FollowbenchError(f"{where}: expected a mapping with planner, scene, sr, tin_tperson, jerk")
        if not _number(e["sr"]) or not 0.0 <= float(e["sr"]) <= 100.0:
            raise FollowbenchError(f"{where}.sr: expected a percentage, got {e['sr']!r}")
        for k in ("tin_tperson", "jerk"):
            v = e[k]
            if not (isinstance(v, list) and len(v) == 2 and all(_number(x) for x in v) and float(v[1]) >= 0):
                raise FollowbenchError(f"{where}.{k}: expected [mean, std], got {v!r}")
        n = e.get("n", 100)
        if isinstance(n, bool) or not isinstance(n, int) or n < 2:
            raise FollowbenchError(f"{where}.n: expected a number of trials >= 2, got {n!r}")
    times = data.get("plan_time_ms") or {}
    if not isinstance(times, dict):
        raise FollowbenchError(f"{path}: plan_time_ms: expected a mapping planner -> [mean, spread]")
    for k, v in times.items():
        if not (isinstance(v, list) and len(v) == 2 and all(_number(x) for x in v)):
            raise FollowbenchError(f"{path}: plan_time_ms.{k}: expected [mean, spread], got {v!r}")
    return data


def _number(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(float(x))


def results_command(
    out: str | Path, inputs: Sequence[str | Path], claims: str | Path | None = None, paper: str | Path | None = None
) -> str:
    """The ``fb report --results`` command line that writes ``out`` from these files (shown on the page)."""
    opts = [f"{flag} {v}" for flag, v in (("--claims", claims), ("--paper", paper)) if v is not None]
    return " ".join(["fb report --results", str(out), *opts, *(str(p) for p in inputs)])


def build_results_doc(
    inputs: Sequence[str | Path],
    out_path: str | Path,
    *,
    claims: str | Path | None = None,
    paper: str | Path | None = None,
    figures_dir: str | Path | None = None,
    figures: bool = True,
    n_boot: int = 2000,
    command: str | None = None,
) -> ResultsDoc:
    """Write the results page to ``out_path`` (and its figures to ``figures_dir``, default
    ``<out_path's folder>/results``) from ``inputs``; see the module docstring."""
    rows = load_inputs(inputs)
    if not rows:
        raise FollowbenchError(f"{', '.join(map(str, inputs))}: no episodes (nothing to write a results page from)")
    ctx = _Ctx(rows, n_boot)
    paper_data = _load_paper(paper)
    out = Path(out_path)
    fig_dir = Path(figures_dir) if figures_dir is not None else out.parent / "results"
    doc = ResultsDoc(path=out, n_rows=len(rows))
    planners = _porder([*(p for p in PLANNER_ORDER), *(r["planner"] for r in rows)])
    fig_paths: dict[str, Path] = {}
    if figures:
        from followbench.bench.results_figures import draw_figures

        fig_paths = draw_figures(ctx, paper_data, fig_dir)
    else:  # the names the figures would have (for a page compared without redrawing them)
        from followbench.bench.results_figures import figure_names

        fig_paths = {k: fig_dir / f"{k}.png" for k in figure_names(ctx)}
    doc.figures = sorted(fig_paths.values())
    try:
        rel = fig_dir.resolve().relative_to(out.parent.resolve()).as_posix()
    except ValueError:
        rel = fig_dir.resolve().as_posix()
    sources = sorted({str(r.get("source")) for r in rows})
    cmd = command or results_command(out_path, inputs, claims, paper)
    lines = [
        "# Results: the Follow-Bench protocol, reproduced",
        "",
        "<!-- generated by `fb report --results`; do not edit by hand: regenerate with the command below -->",
        "",
        f"Generated by `{cmd}` from {len(rows)} episodes in {len(sources)} input file(s): "
        + ", ".join(f"`{s}`" for s in sources)
        + ". What each input is, and the commands and commits that produced it: `results/README.md`. "
        "Every number below is recomputed from those inputs (bootstrap CIs are seeded by each cell's label, "
        "so the page regenerates byte for byte; `tests/core/test_results.py` checks it).",
        "",
        "Modes: **our defaults** (followbench's fixes of the release, metric profile `paper`) and, where the "
        "inputs have them, **compat released** (every released behaviour, `fb bench --compat released`, "
        "metric profile `followbench-v1`; docs/fidelity.md). Metrics: docs/metrics.md. Episodes of the two "
        "modes are never pooled.",
        "",
    ]
    lines += _coverage(ctx, planners, doc)
    claim_lines, claim_detail = _claims_section(ctx, claims, paper_data, doc)
    lines += claim_lines
    lines += _cistats(ctx, paper_data, fig_paths, rel)
    if paper_data.get("plan_time_ms"):
        lines += _plan_time(ctx, paper_data)
    lines += _families(ctx, fig_paths, rel)
    lines += _dimensions(ctx, fig_paths, rel)
    lines += claim_detail
    while lines and lines[-1] == "":
        lines.pop()
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return doc
