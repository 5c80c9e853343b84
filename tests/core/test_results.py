"""The results machinery (issue 19): paired statistics against hand-worked and scipy values, suite
membership, the claims' verdicts and the leaderboard on real episodes, ``fb report --results`` /
``--leaderboard`` and ``fb bench --dry-run``'s estimate end to end, and docs/results.md regenerated
from the committed inputs."""

from __future__ import annotations

import glob
import json
import re
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from scipy.stats import binomtest, wilcoxon

from followbench.bench.claims import claim_cells, evaluate_claim, load_claims, suite_views
from followbench.bench.estimate import CostTable, estimate_sweep, measure_costs
from followbench.bench.inputs import export_compact, load_inputs, members, merge_compact, suite_cells
from followbench.bench.jobs import JobFactory, run_job
from followbench.bench.leaderboard import leaderboard
from followbench.bench.stats import holm, mcnemar_exact, paired_test, wilcoxon_signed_rank
from followbench.bench.store import ResultStore
from followbench.cli.main import cli
from followbench.errors import FollowbenchError
from followbench.suite import load_suite

pytest.importorskip("followbench_scenarios")
pytest.importorskip("followbench_planners")

ROOT = Path(__file__).resolve().parents[2]


# ---------------------------------------------------------------------- statistics


@pytest.mark.parametrize(("b", "c"), [(0, 5), (3, 9), (10, 10), (1, 0), (17, 40), (0, 0)])
def test_mcnemar_is_the_binomial_test_of_the_discordant_pairs(b: int, c: int) -> None:
    ref = 1.0 if b + c == 0 else binomtest(min(b, c), b + c, 0.5).pvalue
    assert mcnemar_exact(b, c) == pytest.approx(ref, rel=1e-12)


def test_mcnemar_hand_worked() -> None:
    assert mcnemar_exact(0, 5) == pytest.approx(2 / 32)  # 2 * P[X = 0], X ~ Bin(5, 1/2)
    assert mcnemar_exact(1, 5) == pytest.approx(2 * 7 / 64)  # 2 * (1 + 6) / 2^6
    assert mcnemar_exact(4, 4) == 1.0


def test_wilcoxon_hand_worked_and_scipy() -> None:
    assert wilcoxon_signed_rank([1, 2, 3, 4, 5]) == pytest.approx(2 / 32)  # all 5 ranks positive: exact
    assert wilcoxon_signed_rank([0.0, 0.0]) == 1.0
    d = np.random.default_rng(3).normal(0.4, 1.0, 60)
    assert wilcoxon_signed_rank(d) == pytest.approx(wilcoxon(d).pvalue)


def test_holm_hand_worked() -> None:
    # sorted 0.01 x 3 = 0.03, 0.03 x 2 = 0.06, 0.04 x 1 = 0.04 -> monotone 0.06
    assert holm([0.01, 0.04, 0.03]) == pytest.approx([0.03, 0.06, 0.06])
    assert holm([0.5, 0.9]) == pytest.approx([1.0, 1.0])  # 0.5 x 2 = 1, then max(1, 0.9 x 1)
    assert holm([0.04, 0.001]) == pytest.approx([0.04, 0.002])
    assert holm([]) == []


def test_paired_test_picks_mcnemar_for_sr_and_wilcoxon_otherwise() -> None:
    rng = np.random.default_rng(0)
    a = [100.0] * 8 + [0.0] * 2
    b = [0.0] * 8 + [0.0, 100.0]
    t = paired_test(a, b, rng)
    assert (t.test, t.a_only, t.b_only) == ("mcnemar", 8, 1)
    assert t.p == pytest.approx(binomtest(1, 9, 0.5).pvalue)
    assert t.mean_diff == pytest.approx(70.0)
    t2 = paired_test([1.0, 2.5, 3.0], [0.5, 2.0, 4.0], rng)
    assert t2.test == "wilcoxon" and t2.n_pairs == 3


# ---------------------------------------------------------------------- suites


def _cells(name: str) -> set[tuple]:
    s = load_suite(name)
    return {(e.scenario, tuple(sorted(e.params)), e.follow, e.seed) for e in s.episodes()}


def test_paper_table5_is_the_union_of_the_dimensions_and_s20_its_first_20_seeds() -> None:
    dims = ("trajectories", "dynamic-h", "layout-h", "layout-o", "dynamic-f", "layout-f")
    union = set().union(*(_cells(d) for d in dims))
    full = _cells("paper-table5")
    assert full == union
    assert _cells("paper-table5-s20") == {c for c in full if c[3] < 20}
    assert load_suite("paper-table5").n_episodes() == 17616  # as the paper counts them
    assert _cells("paper-cistats") == _cells("cistats")


# ---------------------------------------------------------------------- real episodes


@pytest.fixture(scope="module")
def store(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """sfm and dwa on Perpendicular Crossing with 20 humans (a tab:ciStats cell), back 1.5 m, 4 seeds,
    5 steps each, in both compat modes."""
    path = tmp_path_factory.mktemp("results") / "s.sqlite"
    f = JobFactory()
    jobs = [
        f.make(p, "perpendicular", seed, scenario_params={"humans": 20}, max_steps=5, compat=c)
        for p in ("sfm", "dwa")
        for seed in range(4)
        for c in ("followbench", "released")
    ]
    with ResultStore(path) as st:
        st.insert(run_job(j) for j in jobs)
    return path


def test_export_round_trips_and_members_find_the_cell(store: Path, tmp_path: Path) -> None:
    n = export_compact(store, tmp_path / "x.csv.gz")
    assert n == 16
    a = {r["key"]: r for r in load_inputs([store])}
    b = {r["key"]: r for r in load_inputs([tmp_path / "x.csv.gz"])}
    assert a.keys() == b.keys()
    for k in a:
        for m in ("sr", "tvr", "jerk", "path_length"):
            assert a[k]["metrics"].get(m) == b[k]["metrics"].get(m)  # repr floats: exact
        # the simulator travels with the row (--compat released runs released-sim)
        assert (
            b[k]["simulator"] == a[k]["simulator"] == ("released-sim" if a[k]["compat"] == "released" else "reference")
        )
    suite = load_suite("paper-cistats")
    mem = members(suite, list(b.values()))
    assert len(mem) == 16 and {m.cell for m in mem} <= set(suite_cells(suite))
    assert members(load_suite("layout-f"), list(b.values())) == []


def test_merged_shards_have_the_bytes_of_one_store(store: Path, tmp_path: Path) -> None:
    """A sweep run as two shards into two stores (here: the rows split by seed), merged by
    ``fb export --compact A B``, gives the bytes of the whole store's export, whichever order the
    inputs come in and whether a shard is a store or its export; an export merged alone is itself."""
    whole = tmp_path / "whole.csv.gz"
    export_compact(store, whole)
    with ResultStore(store, create=False, readonly=True) as st:
        rows = st.rows()
    shard_paths = []
    for name, keep in (("a", lambda r: r["seed"] < 2), ("b", lambda r: r["seed"] >= 2)):
        p = tmp_path / f"{name}.sqlite"
        with ResultStore(p) as st:
            st.insert(_as_stored(r) for r in rows if keep(r))
        shard_paths.append(p)
    a, b = shard_paths
    export_compact(b, tmp_path / "b.csv.gz")
    for inputs in ([a, b], [b, a], [a, tmp_path / "b.csv.gz"], [tmp_path / "b.csv.gz", a, b]):
        out = tmp_path / "m.csv.gz"
        r = CliRunner().invoke(cli, ["export", *map(str, inputs), "--compact", "--out", str(out)])
        assert r.exit_code == 0 and "wrote 16 rows" in r.output, r.output
        assert out.read_bytes() == whole.read_bytes()
    assert merge_compact([whole], tmp_path / "self.csv.gz") == 16
    assert (tmp_path / "self.csv.gz").read_bytes() == whole.read_bytes()
    merge_compact([whole], whole)  # the output may be an input
    assert (tmp_path / "self.csv.gz").read_bytes() == whole.read_bytes()


def _as_stored(row: dict) -> dict:
    """A row read from a store, as :meth:`ResultStore.insert` takes it."""
    out = dict(row)
    for k in ("metrics", "planner_params", "scenario_params", "versions"):
        if isinstance(out.get(k), dict):
            out[k] = json.dumps(out[k])
    return out


def test_merge_refuses_another_outcome_and_other_columns(store: Path, tmp_path: Path) -> None:
    """Timing cells may differ between two runs of one episode (the first input's are kept); an
    outcome may not; an export with other columns (an older version's) is refused by name."""
    import csv
    import gzip
    import io

    whole = tmp_path / "w.csv"
    export_compact(store, whole)
    lines = whole.read_text().splitlines(keepends=True)
    head = next(csv.reader([lines[0]]))
    rec = next(csv.reader([lines[1]]))

    def variant(col: str, value: str, name: str) -> Path:
        r = list(rec)
        r[head.index(col)] = value
        buf = io.StringIO()
        csv.writer(buf, lineterminator="\n").writerow(r)
        p = tmp_path / name
        p.write_text(lines[0] + buf.getvalue())
        return p

    slower = variant("cpu_s", "99.0", "slow.csv")
    assert merge_compact([whole, slower], tmp_path / "m.csv") == 16
    assert (tmp_path / "m.csv").read_bytes() == whole.read_bytes()
    other = variant("steps", str(int(rec[head.index("steps")]) + 1), "other.csv")
    r = CliRunner().invoke(cli, ["export", str(whole), str(other), "--compact", "--out", str(tmp_path / "x.csv")])
    assert r.exit_code == 2 and f"episode {rec[0]} has another outcome" in r.output and "(steps)" in r.output
    old = tmp_path / "old.csv.gz"
    sim = head.index("simulator")
    text = "".join(",".join(c for i, c in enumerate(next(csv.reader([ln]))) if i != sim) + "\n" for ln in lines[:3])
    old.write_bytes(gzip.compress(text.encode()))
    r = CliRunner().invoke(cli, ["export", str(old), "--compact", "--out", str(tmp_path / "y.csv")])
    assert r.exit_code == 2 and "no column(s) simulator" in r.output and len(r.output.strip().splitlines()) == 1
    r = CliRunner().invoke(cli, ["export", str(whole), str(slower)])
    assert r.exit_code == 2 and "merged by --compact only" in r.output
    r = CliRunner().invoke(cli, ["export", str(whole), str(slower), "--compact"])
    assert r.exit_code == 2 and "need --out" in r.output


def test_claims_on_real_rows(store: Path, tmp_path: Path) -> None:
    # compat released: its profile gives 5-step episodes an SR (the paper profile has no verdict so early)
    rows = [r for r in load_inputs([store]) if r["compat"] == "released"]
    suites = {"paper-cistats": load_suite("paper-cistats")}
    views = suite_views({"paper-cistats": members(suites["paper-cistats"], rows)}, ["paper-cistats"])
    (tmp_path / "c.yaml").write_text(
        """
- {id: sfm-vs-dwa, claim: c, quote: q, where: w, suite: paper-cistats, test: better, metric: [sr, tvr],
   a: {planner: sfm}, b: {planner: dwa}}
- {id: under-101, claim: c, quote: q, where: w, suite: paper-cistats, test: below, threshold: 101, metric: sr,
   per: [planner]}
- {id: under-0, claim: c, quote: q, where: w, suite: paper-cistats, test: below, threshold: -1, metric: sr}
- {id: close, claim: c, quote: q, where: w, suite: paper-cistats, test: close, margin: 1000, metric: tvr,
   a: {planner: sfm}, b: {planner: dwa}}
""",
        encoding="utf-8",
    )
    c = {x.id: x for x in load_claims(tmp_path / "c.yaml")}
    res = evaluate_claim(c["sfm-vs-dwa"], views)
    assert res.verdict == "inconclusive" and len(res.details) == 2  # 4 pairs cannot be significant
    assert evaluate_claim(c["under-101"], views).verdict == "holds"
    assert evaluate_claim(c["under-0"], views).verdict == "does not hold"
    assert evaluate_claim(c["close"], views).verdict == "holds"
    # the cluttered cell has no episodes: with the suite's cells, nothing is decided
    gated = evaluate_claim(c["under-101"], views, cells=claim_cells(suites, ["paper-cistats"]))
    assert gated.verdict == "not testable: incomplete data"
    assert evaluate_claim(c["sfm-vs-dwa"], []).verdict == "not testable: no data"


def test_claims_file_errors(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("- {id: a, claim: c, quote: q, where: w, suite: s, test: better, metric: sr, colour: red}\n")
    with pytest.raises(FollowbenchError, match=r"claims\[0\]: unknown key"):
        load_claims(bad)
    bad.write_text("- {id: a, claim: c, quote: q, where: w, suite: s, test: better, metric: sr}\n")
    with pytest.raises(FollowbenchError, match="needs 'a'"):
        load_claims(bad)


def test_leaderboard_ranks_by_significance(store: Path) -> None:
    rows = [r for r in load_inputs([store]) if r["compat"] == "released"]
    board = leaderboard(rows, "sr", n_boot=200)
    assert {s.planner for s in board.standings} == {"sfm", "dwa"}
    assert all(s.rank == 1 for s in board.standings)  # 4 pairs: no significant difference
    (_, _, t, p) = board.pairs[0]
    assert t.n_pairs == 4 and p == pytest.approx(t.p)  # one pair: Holm leaves it as is


def test_the_committed_claims_file_parses() -> None:
    claims = load_claims(ROOT / "results" / "claims.yaml")
    assert len(claims) >= 12
    for c in claims:
        for s in c.suites:
            load_suite(s)


def _slug(heading: str) -> str:
    """The anchor MyST (myst_heading_anchors) and GitHub give a heading."""
    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


def test_every_refuted_claim_links_its_measured_mechanism() -> None:
    """The issue's bar: where a verdict does not hold, in either mode, the claim names where the mechanism
    is measured (the ablation that moves it), and the link resolves."""
    claims = {c.id: c for c in load_claims(ROOT / "results" / "claims.yaml")}
    page = (ROOT / "docs" / "results.md").read_text(encoding="utf-8")
    rows = re.findall(r"^\| \*\*([\w.-]+)\*\*: (.*)$", page, flags=re.M)
    assert {cid for cid, _ in rows} == set(claims)
    for cid, line in rows:
        verdicts = re.findall(r"\| \*\*(holds|does not hold|inconclusive|not testable[^*]*)\*\*:", line)
        assert len(verdicts) == 2, line
        if "does not hold" in verdicts:
            assert claims[cid].why, f"{cid} does not hold ({verdicts}) and has no why:"
    for c in claims.values():
        if not c.why:
            continue
        target, _, anchor = c.why.partition("#")
        doc = ROOT / "docs" / target
        assert doc.is_file(), c.why
        heads = {_slug(h) for h in re.findall(r"^#{1,4} (.+)$", doc.read_text(encoding="utf-8"), flags=re.M)}
        assert not anchor or anchor in heads, f"{c.id}: no heading {anchor!r} in {target}"


# ---------------------------------------------------------------------- CLI


def test_fb_report_leaderboard_and_results(store: Path, tmp_path: Path) -> None:
    r = CliRunner().invoke(
        cli, ["report", "--leaderboard", str(store), "--suite", "paper-cistats", "--markdown", str(tmp_path / "b.md")]
    )
    assert r.exit_code == 0, r.output
    assert "sfm" in r.output and "dwa" in r.output
    assert (tmp_path / "b.md").read_text().startswith("| rank | planner |")
    r = CliRunner().invoke(cli, ["report", "--leaderboard", str(store), "--compat", "released", "--json"])
    assert r.exit_code == 0 and json.loads(r.output)["standings"][0]["episodes"] == 4
    out = tmp_path / "doc" / "results.md"
    r = CliRunner().invoke(
        cli,
        ["report", "--results", str(out), "--claims", str(ROOT / "results" / "claims.yaml"), str(store), "--json"],
    )
    assert r.exit_code == 0, r.output
    info = json.loads(r.output)
    assert info["n_rows"] == 16 and info["figures"] == []  # one cell of two: no planner complete
    text = out.read_text()
    assert "## The paper's claims, checked" in text and "not testable" in text
    assert "fb bench paper-table5-s20 --planners" in text  # says what to run


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["report", "--leaderboard", "missing.sqlite"], "missing.sqlite: no such file"),
        (["report", "--leaderboard", "{store}", "--suite", "layout-f"], "no episodes to rank"),
        (["report", "--leaderboard", "{store}", "--metric", "nope"], "no row has metric 'nope'"),
        (["report", "{store}", "{store}"], "takes one store"),
        (["report", "--results", "x.md", "--claims", "none.yaml", "{store}"], "none.yaml: no such file"),
    ],
)
def test_fb_report_errors_are_one_line_exit_2(store: Path, tmp_path: Path, args: list[str], message: str) -> None:
    r = CliRunner().invoke(cli, [a.replace("{store}", str(store)) for a in args])
    assert r.exit_code == 2, r.output
    assert message in r.output and len(r.output.strip().splitlines()) == 1


def test_dry_run_estimates_from_the_store_the_table_or_not_at_all(store: Path) -> None:
    r = CliRunner().invoke(
        cli,
        ["bench", "paper-cistats", "--planners", "sfm,myplanner", "--workers", "2", "--dry-run", "--json",
         "--store", str(store)],
    )  # fmt: skip
    assert r.exit_code == 0, r.output
    est = {p["planner"]: p for p in json.loads(r.output)["estimate"]["planners"]}
    # perpendicular: the store's own (5-step) rows; cluttered: the committed table
    assert est["sfm"]["sources"] == {"store: scene and humans": 100, "table (episode_costs.csv): scene and humans": 100}
    assert est["myplanner"]["estimated"] == 0 and est["myplanner"]["cpu_s"] is None
    assert json.loads(r.output)["estimate"]["complete"] is False


def test_estimate_lookup_order(store: Path) -> None:
    rows = ResultStore(store, create=False, readonly=True).rows()
    costs = measure_costs(rows)
    table = CostTable(costs, "t")
    mean_sfm = np.mean([r["cpu_s"] for r in rows if r["planner"] == "sfm" and r["compat"] == "followbench"])
    hit = table.lookup("sfm", "followbench", "perpendicular", "crowd", 20)
    assert hit is not None and hit[1] == "scene and humans" and hit[0] == pytest.approx(mean_sfm)
    assert table.lookup("sfm", "followbench", "perpendicular", "crowd", 5)[1] == "scene"  # type: ignore[index]
    assert table.lookup("sfm", "followbench", "random", "crowd", 5)[1] == "family"  # type: ignore[index]
    assert table.lookup("sfm", "followbench", "corridor", "layout", 5) is None
    job = JobFactory().make("sfm", "perpendicular", 7, scenario_params={"humans": 20})
    e = estimate_sweep([job], [], workers=2, table=table)
    assert e.cpu_s == pytest.approx(mean_sfm) and e.wall_s == pytest.approx(mean_sfm / 2)


# ---------------------------------------------------------------------- the committed page


def test_docs_results_md_regenerates_from_the_committed_inputs(tmp_path: Path) -> None:
    from followbench.bench.results_doc import build_results_doc, results_command

    inputs = sorted(glob.glob(str(ROOT / "results" / "*.csv.gz")))
    assert inputs, "results/*.csv.gz missing"
    rel = [str(Path(p).relative_to(ROOT)) for p in inputs]
    cmd = results_command("docs/results.md", rel, "results/claims.yaml", "results/paper.yaml")
    out = tmp_path / "results.md"
    doc = build_results_doc(
        inputs,
        out,
        claims=ROOT / "results" / "claims.yaml",
        paper=ROOT / "results" / "paper.yaml",
        figures=False,
        command=cmd,
    )
    committed = (ROOT / "docs" / "results.md").read_text(encoding="utf-8")
    assert out.read_text(encoding="utf-8") == committed, "docs/results.md is stale: regenerate it with " + cmd
    for fig in doc.figures:  # every linked figure is committed
        assert (ROOT / "docs" / "results" / fig.name).is_file()


# ---------------------------------------------------------------------- review fixes (regressions)


def test_mcnemar_exact_for_more_than_1023_discordant_pairs() -> None:
    # 2.0 * tail overflowed a float from n = 1024 on (a pooled Table V comparison has thousands)
    for b, c in [(1000, 1100), (600, 424), (3000, 3000), (0, 1074)]:
        ref = binomtest(min(b, c), b + c, 0.5).pvalue
        assert mcnemar_exact(b, c) == pytest.approx(ref, rel=1e-9, abs=1e-300)
    assert mcnemar_exact(3000, 3000) == 1.0


def test_wilcoxon_direction_is_the_rank_sums_and_must_agree_with_the_mean() -> None:
    from followbench.bench.stats import agrees

    # nine differences of +1 (ranks 1-9, mean rank 5: R+ = 45) and one of -10 (rank 10: R- = 10):
    # the signed-rank statistic points up, the mean difference (-0.1) down: no direction
    t = paired_test([1.0] * 9 + [0.0], [0.0] * 9 + [10.0], np.random.default_rng(0), n_boot=100)
    assert t.test == "wilcoxon" and t.sign == 1 and t.mean_diff == pytest.approx(-0.1)
    assert agrees(t) == 0
    t2 = paired_test([100.0] * 8 + [0.0, 0.0], [0.0] * 9 + [100.0], np.random.default_rng(0), n_boot=100)
    assert (t2.sign, agrees(t2)) == (1, 1)  # McNemar: 8 A-only against 1 B-only


def _committed(compat: str = "followbench") -> list[dict]:
    paths = sorted(glob.glob(str(ROOT / "results" / "*.csv.gz")))
    return [r for r in load_inputs(paths) if r["compat"] == compat]


def test_leaderboard_does_not_rank_a_planner_without_common_episodes() -> None:
    # the tab:ciStats cells only (back following at 1.5 m; Cluttered Space with 20 obstacles and 30 humans,
    # Perpendicular Crossing with 20 humans): other committed inputs hold other cells of the same scenes
    rows = [
        r
        for r in _committed()
        if r["scenario_params"].get("follow") == "back"
        and r["scenario_params"].get("distance") == 1.5
        and (r["n_humans"], r["scenario_params"].get("obstacles")) in ((30, 20), (20, None))
    ]
    sel = [
        r
        for r in rows
        if (r["planner"] in ("sfm", "dwa") and r["scenario"].startswith("cluttered"))
        or (r["planner"] == "adap-rpf" and r["scenario"].startswith("perpendicular"))
    ]
    board = leaderboard(sel, "sr", n_boot=200)
    st = {s.planner: s for s in board.standings}
    # adap-rpf ran other episodes: its 100 % SR there says nothing against sfm or dwa
    assert st["adap-rpf"].rank is None and board.standings[-1].planner == "adap-rpf"
    assert board.standings[0].planner == "sfm" and st["sfm"].rank == 1 and st["dwa"].rank == 2
    by_pair = {(a, b): (t, p) for a, b, t, p in board.pairs}
    t, p = by_pair[("dwa", "sfm")]
    assert t.n_pairs == 100 and p == pytest.approx(t.p)  # the one real test: Holm over a family of one
    assert by_pair[("adap-rpf", "sfm")][1] is None
    from followbench.bench.results_doc import board_markdown

    assert "not ranked" in "\n".join(board_markdown(board))


def test_leaderboard_takes_the_better_direction_from_the_metric() -> None:
    from followbench.bench.leaderboard import higher_is_better

    assert higher_is_better("losses") is False and higher_is_better("plan_time_p95_ms") is False
    assert higher_is_better("tvr") is True and higher_is_better("avg_acceleration") is None
    rows = [r for r in _committed() if r["planner"] in ("sfm", "dwa", "dwa-traj")]
    board = leaderboard(rows, "plan_time_mean_ms", n_boot=200)
    means = {s.planner: s.summaries["plan_time_mean_ms"].mean for s in board.standings}
    for a, b, t, p in board.pairs:  # every significant pair: the faster planner beats the slower one
        if p is not None and p < 0.05:
            win, lose = (a, b) if t.mean_diff < 0 else (b, a)
            assert lose in next(s.beats for s in board.standings if s.planner == win)
            assert means[win] < means[lose]
    with pytest.raises(FollowbenchError, match="no better direction"):
        leaderboard(rows, "avg_velocity", n_boot=200)


CLAIMS_BOTH_WAYS = """
- {id: better-holds, claim: c, quote: q, where: w, suite: paper-cistats, test: better, metric: sr,
   where_rows: {scenario: cluttered}, a: {planner: sfm}, b: {planner: dwa}}
- {id: better-fails, claim: c, quote: q, where: w, suite: paper-cistats, test: better, metric: sr,
   where_rows: {scenario: cluttered}, a: {planner: dwa}, b: {planner: sfm}}
- {id: trend-holds, claim: c, quote: q, where: w, suite: paper-cistats, test: trend, var: humans, metric: sr,
   where_rows: {planner: sfm}, direction: decreasing}
- {id: trend-fails, claim: c, quote: q, where: w, suite: paper-cistats, test: trend, var: humans, metric: sr,
   where_rows: {planner: sfm}, direction: increasing}
- {id: close-holds, claim: c, quote: q, where: w, suite: paper-cistats, test: close, margin: 5, metric: sr,
   where_rows: {scenario: perpendicular}, a: {planner: mpc-ds}, b: {planner: mpc}}
- {id: close-fails, claim: c, quote: q, where: w, suite: paper-cistats, test: close, margin: 5, metric: sr,
   where_rows: {scenario: cluttered}, a: {planner: sfm}, b: {planner: dwa}}
- {id: below-holds, claim: c, quote: q, where: w, suite: paper-cistats, test: below, threshold: 30, metric: sr,
   where_rows: {planner: dwa, scenario: cluttered}}
- {id: below-fails, claim: c, quote: q, where: w, suite: paper-cistats, test: below, threshold: 30, metric: sr,
   where_rows: {planner: sfm, scenario: perpendicular}}
- {id: paper-scoped, claim: c, quote: q, where: w, suite: paper-cistats, test: paper, metric: [sr, jerk],
   where_rows: {planner: mpc, scenario: cluttered}}
"""


def test_every_test_gives_either_verdict_on_the_committed_exports(tmp_path: Path) -> None:
    """Each test kind on the committed tab:ciStats episodes, once where the data support the claim
    and once where they refute it (the numbers: docs/results.md, tab:ciStats)."""
    (tmp_path / "c.yaml").write_text(CLAIMS_BOTH_WAYS, encoding="utf-8")
    claims = {c.id: c for c in load_claims(tmp_path / "c.yaml")}
    suites = {"paper-cistats": load_suite("paper-cistats")}
    views = suite_views({"paper-cistats": members(suites["paper-cistats"], _committed())}, ["paper-cistats"])
    paper = __import__("yaml").safe_load((ROOT / "results" / "paper.yaml").read_text())
    got = {i: evaluate_claim(c, views, paper=paper, n_boot=500).verdict for i, c in claims.items()}
    # cluttered SR sfm 48 % against dwa 16 % (100 pairs); SR of sfm 95 % at 20 humans, 48 % at 30;
    # perpendicular SR of mpc-ds and mpc 100 % and 98.7 %; dwa's cluttered SR 16 % [9, 23]
    assert got["better-holds"] == got["trend-holds"] == got["close-holds"] == got["below-holds"] == "holds"
    assert got["better-fails"] == got["trend-fails"] == got["close-fails"] == got["below-fails"] == "does not hold"
    # our defaults: mpc's cluttered SR 89 % and jerk 6.48 against the paper's 44 % and 19.63: refuted; only the
    # paper's entries in the claim's scope count (the others are not "missing")
    assert got["paper-scoped"] == "does not hold"
    res = evaluate_claim(claims["paper-scoped"], views, paper=paper, n_boot=500)
    assert len(res.details) == 2 and all("mpc cluttered" in d for d in res.details)
    # compat released: mpc's cluttered SR 45 % and jerk 20.23 ± 11.19 against 44 % and 19.63 ± 6.51
    rel = suite_views({"paper-cistats": members(suites["paper-cistats"], _committed("released"))}, ["paper-cistats"])
    assert evaluate_claim(claims["paper-scoped"], rel, paper=paper, n_boot=500).verdict == "holds"


@pytest.mark.parametrize(
    ("entry", "message"),
    [
        ("metric: srr", "unknown metric 'srr'"),
        ("metric: sr, direction: decreasing", "direction: 'decreasing' is not one of higher, lower"),
        ("metric: sr, var: seed", "var: 'seed' is not one of"),
        ("metric: sr, why: see the planners page", "why: expected a link target"),
        ("metric: sr, why: 'https://example.org/x'", "why: expected a link target"),
    ],
)
def test_claims_file_rejects_typos_that_would_give_no_data(tmp_path: Path, entry: str, message: str) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text(
        f"- {{id: a, claim: c, quote: q, where: w, suite: s, test: better, a: {{planner: x}}, b: {{planner: y}}, "
        f"{entry}}}\n"
    )
    with pytest.raises(FollowbenchError, match=message):
        load_claims(bad)


def _export_rows(name: str) -> tuple[list[str], list[dict[str, str]]]:
    """The header and rows (as text) of the committed export results/``name``."""
    import csv
    import gzip

    with gzip.open(ROOT / "results" / name, "rt", newline="") as f:
        reader = csv.DictReader(f)
        return list(reader.fieldnames or ()), list(reader)


def _write_export(path: Path, fields: list[str], rows: list[dict[str, str]]) -> Path:
    """``rows`` written as a compact export (a cut of a committed one) at ``path``."""
    import csv
    import gzip

    with gzip.open(path, "wt", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=fields)
        writer.writeheader()
        writer.writerows(rows)
    return path


def test_still_to_run_counts_episodes_not_only_cells(tmp_path: Path) -> None:
    """An export holding episodes in both tab:ciStats cells but only some of the 200 episodes of a planner
    (here the committed cistats-mpc export cut to a part of its seeds): the page must still ask for them."""
    from followbench.bench.results_doc import build_results_doc

    fields, rows = _export_rows("cistats-mpc.csv.gz")
    keep = {"mpc": 40, "mpc-traj": 30, "mpc-ds": 100}  # seeds kept per planner: 80, 60 and 200 episodes
    part = [r for r in rows if int(r["seed"]) < keep[r["planner"]]]
    cut = _write_export(tmp_path / "cistats-mpc-part.csv.gz", fields, part)
    doc = build_results_doc([cut], tmp_path / "r.md", figures=False, n_boot=200)
    cistats = [c for c in doc.missing if c.startswith("fb bench paper-cistats") and "--compat" not in c]
    assert len(cistats) == 1 and "--planners sfm,dwa,dwa-traj,mpc,mpc-traj," in cistats[0]
    assert "mpc-ds," not in cistats[0]  # complete: not asked for
    assert "so far mpc 80, mpc-traj 60" in cistats[0]
    text = (tmp_path / "r.md").read_text()
    assert "| paper: MPC | 100 | 47.0 |  |  | 41.2 ± 34.9 | 23.96 ± 11.03 |" not in text  # no --paper: no rows


def test_still_to_run_names_the_missing_seed_positions(tmp_path: Path) -> None:
    """Planners with the first seed positions of paper-table5-s20 in full (the committed export cut to
    seeds 0-2, plus one episode of seed 3) are asked for a shard of the rest (`--seeds 3:20`); when one
    of them lacks an episode of position 1, the command starts there."""
    from followbench.bench.results_doc import build_results_doc

    fields, rows = _export_rows("t5s20.csv.gz")
    first3 = [r for r in rows if int(r["seed"]) < 3]
    extra = next(r for r in rows if r["seed"] == "3")
    hole = next(r for r in first3 if r["planner"] == "dwa" and r["seed"] == "1")

    def still_to_run(keep: list[dict[str, str]]) -> str:
        cut = _write_export(tmp_path / "t5s20-part.csv.gz", fields, keep)
        doc = build_results_doc([cut], tmp_path / "r.md", figures=False, n_boot=20)
        (cmd,) = [c for c in doc.missing if c.startswith("fb bench paper-table5-s20") and "--compat" not in c]
        return cmd

    assert " --seeds 3:20 --workers 2 --store STORE" in still_to_run([*first3, extra])
    assert " --seeds 1:20 " in still_to_run([r for r in first3 if r is not hole])


def test_paper_yaml_is_the_papers_tables() -> None:
    """results/paper.yaml against tab:ciStats and tab:planTime of the Follow-Bench paper, transcribed here
    a second time by hand: (SR %, TinTPerson mean, std, Jerk mean, std) and (mean, "variance") ms."""
    import yaml

    data = yaml.safe_load((ROOT / "results" / "paper.yaml").read_text())
    cistats = {
        ("mpc", "perpendicular"): (47.0, 41.2, 34.9, 23.96, 11.03),
        ("mpc-traj", "perpendicular"): (52.0, 45.7, 37.4, 28.96, 14.62),
        ("mpc-ds", "perpendicular"): (51.0, 44.1, 34.8, 23.66, 11.71),
        ("mpc", "cluttered"): (44.0, 36.0, 23.8, 19.63, 6.51),
        ("mpc-traj", "cluttered"): (52.0, 49.6, 31.1, 25.39, 10.49),
        ("mpc-ds", "cluttered"): (45.0, 36.0, 24.1, 19.94, 7.16),
    }
    got = {(e["planner"], e["scene"]): (e["sr"], *e["tin_tperson"], *e["jerk"]) for e in data["cistats"]}
    assert got == cistats and all(e["n"] == 100 for e in data["cistats"])
    assert {k: tuple(v) for k, v in data["plan_time_ms"].items()} == {
        "mpc": (48.4, 37.1),
        "mpc-traj": (94.0, 74.8),
        "mpc-ds": (48.1, 37.1),
        "sfm": (0.1, 0.0),
        "dwa": (3.3, 2.1),
        "dwa-traj": (11.5, 7.1),
        "bso-hfc": (19.76, 32.3),
        "rl": (73.3, 75.4),
    }
    page = (ROOT / "docs" / "results.md").read_text()
    assert "| cluttered | paper: MPC w/ Traj. | 100 | 52.0 |  |  | 49.6 ± 31.1 | 25.39 ± 10.49 |" in page
    # the paper's tab:planTime figure in the last column, whatever our columns hold
    assert re.search(r"^\| bso-hfc \| BSO-HFC \| .+ \| 19\.76 ± 32\.3 \|$", page, re.MULTILINE)


@pytest.mark.parametrize(
    ("make", "message"),
    [
        ("empty", "no episodes"),
        ("paper-no-jerk", "cistats[0]: expected a mapping with planner, scene, sr, tin_tperson, jerk"),
        ("paper-bad-std", "cistats[0].jerk: expected [mean, std]"),
    ],
)
def test_fb_report_results_bad_inputs_are_one_line_exit_2(store: Path, tmp_path: Path, make: str, message: str) -> None:
    args = ["report", "--results", str(tmp_path / "r.md"), "--no-figures"]
    if make == "empty":
        ResultStore(tmp_path / "empty.sqlite").close()
        args.append(str(tmp_path / "empty.sqlite"))
    else:
        entry = "{planner: mpc, scene: cluttered, sr: 44.0, tin_tperson: [36.0, 23.8]"
        entry += "}" if make == "paper-no-jerk" else ", jerk: [19.63]}"
        (tmp_path / "p.yaml").write_text(f"cistats:\n  - {entry}\n")
        args += ["--paper", str(tmp_path / "p.yaml"), str(store)]
    r = CliRunner().invoke(cli, args)
    assert r.exit_code == 2, r.output
    assert message in r.output and len(r.output.strip().splitlines()) == 1


def test_dry_run_says_which_compat_mode_has_no_measured_cost(tmp_path: Path) -> None:
    args = ["bench", "paper-cistats", "--planners", "sfm,rl", "--workers", "2", "--dry-run", "--compat", "released"]
    r = CliRunner().invoke(cli, [*args, "--store", str(tmp_path / "none.sqlite")])
    assert r.exit_code == 0, r.output
    # rl's costs are measured with our defaults only: no estimate borrowed from another mode
    assert "rl: 200 episodes, no estimate (no measured cost of this planner with --compat released)" in r.output
    assert "sfm: 200 episodes, CPU" in r.output and "at least" in r.output


def test_a_pooled_suite_counts_an_episode_in_every_cell_it_belongs_to() -> None:
    """paper-table5 repeats the fixed conditions (back / side at 1.5 m) in two or three of its
    dimensions: one episode fills that cell in each (else a claim over the whole protocol could never
    be complete), while the row itself still counts once."""
    suite = load_suite("paper-table5")
    ms = members(suite, [r for r in _committed() if r["planner"] == "mpc"])
    assert ms and all(m.cells[0] == m.cell for m in ms)
    assert len({m.row["key"] for m in ms}) == len(ms)  # each episode once
    assert any(len(m.cells) > 1 for m in ms)  # the tab:ciStats crossing is in Dynamic (H) and Dynamic (F)
    views = suite_views({"paper-table5": ms}, ["paper-table5"])
    assert len(views) == len(ms)
    covered = set().union(*(v["cells"] for v in views))
    assert covered == {("paper-table5", c) for m in ms for c in m.cells}
    assert len(covered) > len({m.cell for m in ms})
    assert covered <= {("paper-table5", c) for c in suite_cells(suite)}


def test_rows_stored_before_a_late_scene_parameter_pair_with_rows_that_record_it() -> None:
    """A planner run again after ``people_accel`` / ``robot_avoidance`` / ``routes`` existed
    records them (at their defaults); the other planners' older rows of the same episodes do not.
    They are the same episodes (the key leaves those parameters out at their defaults), and pair."""
    from followbench.bench.inputs import identity, scene_params

    base = {"planner": "mpc", "scenario": "perpendicular-v1", "seed": 3, "follow": "back", "distance": 1.5}
    old = {**base, "scenario_params": {"humans": 20, "crowd": "orca", "follow": "back", "distance": 1.5}}
    new = {
        **base,
        "planner": "mpc-traj",
        "scenario_params": {**old["scenario_params"], "routes": "followbench", "people_accel": "limited"},
    }
    assert scene_params(new) == {"humans": 20, "crowd": "orca"}
    assert identity(old, ("planner",)) == identity(new, ("planner",))
    # away from its default a late parameter is part of the episode, as in the key
    other = {**new, "scenario_params": {**new["scenario_params"], "routes": "released"}}
    assert identity(other, ("planner",)) != identity(old, ("planner",))
    # a scene that is not installed keeps every parameter it records
    ghost = {**new, "scenario": "not-installed-v1"}
    assert scene_params(ghost)["people_accel"] == "limited"
    board = leaderboard(
        [{**old, "metrics": {"sr": 100.0}, "success": 1}, {**new, "metrics": {"sr": 0.0}, "success": 0}],
        "sr",
        n_boot=50,
    )
    (pair,) = board.pairs
    assert {pair[0], pair[1]} == {"mpc", "mpc-traj"} and pair[2].n_pairs == 1
