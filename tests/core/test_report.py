"""``fb report``: tables, figures, replays and index.html from a store of toy episodes."""

from __future__ import annotations

import csv
from collections.abc import Iterator
from pathlib import Path

import pytest
from click.testing import CliRunner

from followbench.bench.executors import InlineExecutor
from followbench.bench.jobs import JobFactory
from followbench.bench.report import build_report, worst_failures
from followbench.bench.store import ResultStore
from followbench.bench.sweep import run_sweep
from followbench.cli.main import cli
from followbench.plugins import registry as registry_mod

from .test_sweep import install_toy


@pytest.fixture(scope="module")
def store(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path]:
    """Toy episodes over humans {0, 1, 2} and distances {1.0, 1.5}, back and side, 2 seeds,
    plus planner errors; logs kept."""
    tmp = tmp_path_factory.mktemp("report")
    mp = pytest.MonkeyPatch()
    install_toy(tmp / "site", mp)
    try:
        f = JobFactory()
        jobs = [
            f.make("chaser", "toy", seed, scenario_params={"humans": h, "follow": mode, "distance": d})
            for h in (0, 1, 2)
            for d in (1.0, 1.5)
            for mode in ("back", "side")
            for seed in (0, 1)
        ]
        jobs += [f.make("chaser", "toy", seed, planner_params={"fail_at": 5 + seed}) for seed in (0, 1)]
        with ResultStore(tmp / "results.sqlite") as s:
            run_sweep(jobs, s, InlineExecutor(), log_dir=str(tmp / "logs"))
        yield tmp / "results.sqlite"
    finally:
        mp.undo()
        registry_mod.reset_registry()


def test_report_writes_tables_figures_replays_and_index(store: Path, tmp_path: Path) -> None:
    out = tmp_path / "rep"
    res = build_report(store, out, n_boot=200)
    names = {p.name for p in res.figures}
    for stem in (
        "bars_sr",
        "bars_overview",
        "bars_plan_time_mean_ms",
        "curve_humans",
        "curve_distance",
        "back_vs_side",
    ):
        assert f"{stem}.png" in names and f"{stem}.svg" in names
    assert "curve_occupancy.png" not in names  # the toy has no width/gap/obstacles
    assert all(p.stat().st_size > 1000 for p in res.figures)
    md = (out / "table_family.md").read_text()
    assert "| planner | family | n | SR (%) | ASR (%) | TVR (%) | TinTPerson (%) | TinPrivate (%) | PL (m)" in md
    assert "| chaser | crowd | 26 |" in md and "| chaser | all | 26 |" in md and " ± " in md
    with open(out / "table_family.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    sr = next(r for r in rows if r["family"] == "crowd" and r["metric"] == "sr")
    assert int(sr["n"]) == 26 and float(sr["ci_low"]) <= float(sr["mean"]) <= float(sr["ci_high"])
    term = (out / "terminations.md").read_text()
    assert "planner_error" in term
    assert set(res.replays) == {"chaser"} and res.replays["chaser"].stat().st_size > 10_000
    index = (out / "index.html").read_text()
    assert "replays/chaser.gif" in index and "bars_sr.png" in index and "Per planner and scenario family" in index
    again = build_report(store, tmp_path / "rep2", n_boot=200, replays=False)  # deterministic bootstrap
    assert (tmp_path / "rep2" / "table_family.csv").read_text() == (out / "table_family.csv").read_text()
    assert not again.replays


def test_worst_failure_prefers_collisions_then_earliest(store: Path) -> None:
    with ResultStore(store, create=False) as s:
        rows = s.rows()
    worst = worst_failures(rows)["chaser"]
    fails = [r for r in rows if r["success"] == 0]
    if any(r["termination"] == "collision" for r in fails):
        assert worst["termination"] == "collision"
    else:
        assert worst["termination"] == "planner_error" and worst["steps"] == 4


def test_report_cli_and_profile_errors(store: Path, tmp_path: Path) -> None:
    runner = CliRunner()
    res = runner.invoke(cli, ["report", str(store), "--out", str(tmp_path / "r"), "--no-replays", "--boot", "100"])
    assert res.exit_code == 0, res.output
    assert "wrote" in res.output and (tmp_path / "r" / "index.html").exists()
    res = runner.invoke(cli, ["report", str(store), "--out", str(tmp_path / "r"), "--profile", "followbench-v1"])
    assert res.exit_code == 2 and "no rows with metric profile 'followbench-v1' (it has: paper)" in res.output


def test_no_replays_without_kept_logs_says_to_pass_logs(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """`fb report` prints these as `warning: ...` (ReportResult.warnings)."""
    from followbench.bench.report import _replays

    install_toy(tmp_path / "site", monkeypatch)
    try:
        f = JobFactory()
        jobs = [f.make("chaser", "toy", seed, planner_params={"fail_at": 3}) for seed in (0, 1)]
        jobs.append(f.make("chaser", "toy", 0))
        with ResultStore(tmp_path / "nologs.sqlite") as s:
            run_sweep(jobs, s, InlineExecutor())
            no_logs = s.rows()
        with ResultStore(tmp_path / "moved.sqlite") as s:
            run_sweep(jobs, s, InlineExecutor(), log_dir=str(tmp_path / "logs"))
            moved = s.rows()
    finally:
        registry_mod.reset_registry()
    warnings: list[str] = []
    assert _replays(no_logs, tmp_path / "r1", warnings) == {}
    assert warnings == [
        "no replays: none of the 2 unsuccessful episode(s) kept its episode log; run fb bench with --logs DIR "
        "to keep logs (into a new --store: episodes already in a store are not run again)"
    ]
    for p in (tmp_path / "logs").rglob("*.npz"):
        p.unlink()
    warnings = []
    assert _replays(moved, tmp_path / "r2", warnings) == {}
    assert len(warnings) == 1 and warnings[0].startswith(
        "no replays: the episode logs of the 2 unsuccessful episode(s) are not where the store says"
    )
    warnings = []
    assert _replays([r for r in no_logs if r["success"] == 1], tmp_path / "r3", warnings) == {}
    assert warnings == []  # nothing failed: nothing to replay, nothing to say
