"""Sweeps: job keys, suite -> jobs, the driver, and identical results across executors.

The planner and scenario come from a fake installed distribution (``fb_bench_toy``) on
``sys.path``, so these tests need only followbench-core; process-pool workers find it
through the same entry points (``spawn`` passes ``sys.path`` on).
"""

from __future__ import annotations

import importlib.metadata as md
import json
import os
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from followbench.bench.executors import InlineExecutor, ProcessExecutor, make_executor
from followbench.bench.jobs import TIMING_METRICS, JobFactory, make_job, run_job
from followbench.bench.store import ResultStore
from followbench.bench.sweep import jobs_from_suite, run_sweep
from followbench.errors import ParamError, UnknownNameError
from followbench.plugins import registry as registry_mod
from followbench.suite import parse_suite

TOY_PLUGIN = '''
import dataclasses
import os
from followbench.plugins import hookimpl
from followbench.params import ParamSpec
from followbench.scenario import Layout, ScenarioBase, humans_param, person
from followbench.types import Command, PlanDebug
import numpy as np


class Toy(ScenarioBase):
    """Target walks +x; humans walk -x towards it; positions jittered by the seed."""
    name = "toy"
    version = 1
    family = "crowd"
    scenario_params = (humans_param(2, 0, 3),
                       ParamSpec(name="length", type="float", default=6.0, low=2.0, high=12.0, help="m"))

    def layout(self, params, rng):
        y0 = 5.0 + float(rng.uniform(-0.5, 0.5))
        target = person(0, (4.0, y0), [(4.0 + params["length"], y0)], plan_path=False, after_last="stop",
                        yields_to_robot=False)
        humans = tuple(person(i + 1, (14.5, 2.0 + 3.0 * i + float(rng.uniform(0, 0.5))), [(1.0, 2.0 + 3.0 * i)],
                              plan_path=False) for i in range(params["humans"]))
        return Layout(bounds=(0.0, 0.0, 16.0, 10.0), obstacles=(), target=target, target_heading=0.0,
                      humans=humans)

    def build(self, params, rng):  # short episodes with a known N_min: fast tests, every metric available
        return dataclasses.replace(super().build(params, rng), n_min_steps=30, time_limit_steps=40)


class Chaser:
    """Steers at the target; the seed's planner stream perturbs the speed; can misbehave."""
    name = "chaser"
    version = "1.2"
    params = (ParamSpec(name="gain", type="float", default=1.0, low=0.1, high=3.0, help="1/s"),
              ParamSpec(name="fail_at", type="int", default=0, low=0, high=10000, help="raise at this step"),
              ParamSpec(name="die_at", type="int", default=0, low=0, high=10000, help="os._exit at this step"))

    def __init__(self, gain=1.0, fail_at=0, die_at=0):
        self.gain, self.fail_at, self.die_at = gain, fail_at, die_at

    def reset(self, context, rng):
        self.rng, self.k = rng, 0

    def plan(self, obs):
        self.k += 1
        if self.k == self.fail_at:
            raise RuntimeError("chaser gave up")
        if self.k == self.die_at:
            os._exit(3)
        t, r = obs.target, obs.robot
        if t is None:
            return Command(v=0.0, w=0.0, debug=PlanDebug(mode="search"))
        dx, dy = t.x - r.x, t.y - r.y
        err = (np.arctan2(dy, dx) - r.theta + np.pi) % (2 * np.pi) - np.pi
        v = min(1.0, self.gain * max(0.0, np.hypot(dx, dy) - 1.0)) * (0.9 + 0.1 * float(self.rng.random()))
        path = np.array([[r.x, r.y], [t.x, t.y]])
        return Command(v=float(v), w=float(2.0 * err), debug=PlanDebug(mode="follow", path=path))


@hookimpl
def followbench_register_scenarios(registry):
    registry.register("toy-v1", "fb_bench_toy:Toy", summary="toy crowd")


@hookimpl
def followbench_register_planners(registry):
    registry.register("chaser", "fb_bench_toy:Chaser", summary="chases the target")
'''

TOY_SUITE = {
    "name": "toy-suite",
    "seeds": 3,
    "planners": ["chaser"],
    "follow": [{"mode": "back", "distance": 1.5}, {"mode": "side", "distance": 1.5}],
    "scenarios": [{"scenario": "toy", "grid": {"humans": [0, 2]}}],
}


def install_toy(site: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """Put the toy plugin on ``sys.path`` as a fake installed distribution; discovery here
    sees it and followbench-core only (worker processes see everything installed)."""
    info = site / "fb_bench_toy-0.3.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: fb-bench-toy\nVersion: 0.3\n")
    (info / "entry_points.txt").write_text("[followbench]\ntoy = fb_bench_toy\n")
    (site / "fb_bench_toy.py").write_text(TOY_PLUGIN)
    monkeypatch.syspath_prepend(str(site))

    def toy_and_core(group: str) -> list[Any]:
        dists = [*md.distributions(path=[str(site)]), md.distribution("followbench-core")]
        return [ep for d in dists for ep in d.entry_points if ep.group == group]

    monkeypatch.setattr(registry_mod.md, "entry_points", toy_and_core)
    registry_mod.reset_registry()
    return site


def toy_jobs(suite: dict[str, Any] | None = None, **kw: Any) -> list[Any]:
    return jobs_from_suite(parse_suite(suite or TOY_SUITE, "toy.yaml"), **kw)


def comparable(rows: list[dict[str, Any]]) -> dict[str, tuple[Any, ...]]:
    """key -> what must be identical whatever ran it: termination, steps and every metric
    value except wall-time ones."""
    out = {}
    for r in rows:
        m = r["metrics"] if isinstance(r["metrics"], dict) else json.loads(r["metrics"])
        m = {k: v for k, v in m.items() if k not in TIMING_METRICS}
        out[r["key"]] = (
            r["planner"],
            r["scenario"],
            r["seed"],
            r["termination"],
            r["steps"],
            r["success"],
            json.dumps(m, sort_keys=True),
        )
    return out


@pytest.fixture
def toy(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[Path]:
    yield install_toy(tmp_path / "site", monkeypatch)
    registry_mod.reset_registry()
    sys.modules.pop("fb_bench_toy", None)


# ---------------------------------------------------------------------- keys


def test_key_resolves_defaults_and_depends_on_what_matters(toy: Path) -> None:
    f = JobFactory()
    base = f.make("chaser", "toy", 0)
    assert base.key == f.make("chaser", "toy-v1", 0, scenario_params={"humans": 2}).key  # default == explicit
    assert base.key == f.make("chaser", "toy", 0, planner_params={"gain": "1.0"}).key  # CLI strings coerced
    others = [
        f.make("chaser", "toy", 1),
        f.make("chaser", "toy", 0, scenario_params={"humans": 3}),
        f.make("chaser", "toy", 0, planner_params={"gain": 2}),
        f.make("chaser", "toy", 0, profile="x"),
        f.make("chaser", "toy", 0, realtime=True),
        f.make("chaser", "toy", 0, max_steps=5),
        f.make("chaser", "toy", 0, scenario_params={"follow": "side"}),
    ]
    keys = {j.key for j in others}
    assert len(keys) == len(others) and base.key not in keys
    assert len(base.key) == 24 and base.planner_version == "1.2" and base.family == "crowd"
    assert dict(base.scenario_params)["follow"] == "back" and base.scenario == "toy-v1"


def test_unknown_names_and_params_fail_up_front(toy: Path) -> None:
    with pytest.raises(UnknownNameError, match=r"unknown planner 'chasr'; did you mean 'chaser'"):
        toy_jobs(planners=["chaser", "chasr"])
    bad = dict(TOY_SUITE, planners=["chaser", "chasr"])
    with pytest.raises(UnknownNameError, match=r"suite planners: unknown planner 'chasr'; did you mean 'chaser'"):
        toy_jobs(bad)
    with pytest.raises(UnknownNameError, match=r"toy.yaml: unknown scenario 'tyo'"):
        toy_jobs(dict(TOY_SUITE, scenarios=[{"scenario": "tyo"}]))
    with pytest.raises(ParamError, match=r"'humans'"):
        toy_jobs(dict(TOY_SUITE, scenarios=[{"scenario": "toy", "params": {"humans": 99}}]))
    with pytest.raises(ParamError, match="--seeds"):
        toy_jobs(seeds=0)


def test_jobs_from_suite_order_seeds_and_dedup(toy: Path) -> None:
    jobs = toy_jobs()
    assert len(jobs) == 2 * 2 * 3  # humans x follow x seeds, one planner
    assert len({j.key for j in jobs}) == len(jobs)
    firsts = toy_jobs(seeds=2)
    assert {j.seed for j in firsts} == {0, 1} and len(firsts) == 8
    twice = dict(TOY_SUITE, scenarios=TOY_SUITE["scenarios"] * 2)  # the same episodes listed twice
    assert [j.key for j in toy_jobs(twice)] == [j.key for j in jobs]


def test_seed_shards_partition_the_full_sweep_with_its_keys(toy: Path) -> None:
    """--seeds A:B selects positions of each entry's seed list: shards 0:1 and 1: hold exactly the
    jobs of the full sweep, same keys and order within a shard; an entry with fewer seeds has none
    past its end; the count agrees with the episodes."""
    suite = dict(TOY_SUITE, seeds=[10, 11, 12], scenarios=[*TOY_SUITE["scenarios"], {"scenario": "toy", "seeds": [5]}])
    full = toy_jobs(suite)
    head, tail = toy_jobs(suite, seeds=slice(0, 1)), toy_jobs(suite, seeds=slice(1, None))
    assert sorted(j.key for j in head + tail) == sorted(j.key for j in full)
    assert not {j.key for j in head} & {j.key for j in tail}
    assert {j.seed for j in tail} == {11, 12} and {j.seed for j in head} == {10, 5}
    assert [j.key for j in toy_jobs(suite, seeds=1)] == [j.key for j in head]  # N == 0:N
    assert [j.key for j in tail] == [j.key for j in full if j.key in {t.key for t in tail}]
    parsed = parse_suite(suite, "toy.yaml")
    for sel in (None, 1, 2, slice(0, 1), slice(1, None), slice(2, 3), slice(3, 9)):
        assert parsed.n_episodes(sel) == len(list(parsed.episodes(sel)))
    assert parsed.n_episodes(slice(3, 9)) == 0 and toy_jobs(suite, seeds=slice(3, 9)) == []
    with pytest.raises(ParamError, match="--seeds: seed selection 2:1"):
        toy_jobs(seeds=slice(2, 1))


def test_fb_bench_shards_merge_into_the_export_of_one_store(toy: Path, tmp_path: Path) -> None:
    """End to end: two fb bench shards into two stores, merged by fb export --compact, equal one
    fb bench of the whole suite exported alone (outcome cells; measured times differ run to run)."""
    import csv
    import gzip
    import io

    import yaml
    from click.testing import CliRunner

    from followbench.cli.main import cli

    suite = tmp_path / "toy.yaml"
    suite.write_text(yaml.safe_dump(TOY_SUITE))
    fb = CliRunner().invoke
    base = ["bench", str(suite), "--executor", "inline", "--json"]
    for seeds, store in (("0:2", "a"), ("2:", "b"), ("3", "whole")):
        r = fb(cli, [*base, "--seeds", seeds, "--store", str(tmp_path / f"{store}.sqlite")])
        assert r.exit_code == 0, r.output
    assert json.loads(r.stdout)["done"] == 12
    a, b, whole = (str(tmp_path / f"{n}.sqlite") for n in ("a", "b", "whole"))
    for args in ([a, b, "--out", str(tmp_path / "m.csv.gz")], [whole, "--out", str(tmp_path / "w.csv.gz")]):
        r = fb(cli, ["export", *args, "--compact"])
        assert r.exit_code == 0 and "wrote 12 rows" in r.output, r.output

    def cells(name: str) -> list[list[str]]:
        rows = list(csv.reader(io.StringIO(gzip.decompress((tmp_path / name).read_bytes()).decode())))
        drop = {rows[0].index(c) for c in ("cpu_s", "metric.plan_time_mean_ms")}
        return [[c for i, c in enumerate(r) if i not in drop] for r in rows]

    assert cells("m.csv.gz") == cells("w.csv.gz")
    r = fb(cli, [*base, "--seeds", "3", "--store", a, "--dry-run"])
    assert r.exit_code == 0 and json.loads(r.stdout)["to_run"] == 4  # a holds seeds 0-1 of 3


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("8", 8),
        ("8:20", slice(8, 20)),
        ("7:8", slice(7, 8)),
        ("8:", slice(8, None)),
        (":3", slice(0, 3)),
        (" 2 : 5 ", slice(2, 5)),
    ],
)
def test_parse_seed_selection(text: str, expected: Any) -> None:
    from followbench.suite import parse_seed_selection

    assert parse_seed_selection(text) == expected


@pytest.mark.parametrize("text", ["0", "-1", "x", "5:5", "4:2", "-1:3", "1:2:3", "1.5", ""])
def test_fb_bench_seeds_bad_values_exit_2(text: str) -> None:
    from click.testing import CliRunner

    from followbench.cli.main import cli

    r = CliRunner().invoke(cli, ["bench", "quick", "--seeds", text, "--dry-run"])
    assert r.exit_code == 2 and "Invalid value for '--seeds'" in r.output and "Traceback" not in r.output


def test_jobs_from_suite_planner_params_make_a_variant(toy: Path) -> None:
    """An ablation's variant (benchmarks/ablation.py): the same episodes in the same order with the
    parameter set, new keys; the value at its default is the baseline's key; an undeclared name fails."""
    base = toy_jobs()
    variant = toy_jobs(planner_params={"gain": "2.5"})
    assert [(j.scenario_params, j.seed) for j in variant] == [(j.scenario_params, j.seed) for j in base]
    assert all(dict(j.planner_params)["gain"] == 2.5 for j in variant)
    assert not {j.key for j in variant} & {j.key for j in base}
    assert [j.key for j in toy_jobs(planner_params={"gain": 1.0})] == [j.key for j in base]
    with pytest.raises(ParamError, match="gian"):
        toy_jobs(planner_params={"gian": 2})


# ---------------------------------------------------------------------- rows


def test_run_job_row_and_log(toy: Path, tmp_path: Path) -> None:
    job = make_job("chaser", "toy", 4, scenario_params={"humans": 1})
    row = run_job(job, log_dir=tmp_path / "logs")
    assert row["key"] == job.key and row["termination"] in ("completed", "collision")
    assert row["steps"] > 0 and row["error"] is None and row["n_humans"] == 1
    m = json.loads(row["metrics"])
    assert {"sr", "tvr", "tin_private", "path_length", "jerk"} <= set(m)
    assert row["success"] == int(m["sr"] == 100.0)
    assert json.loads(row["versions"])["fb-bench-toy"] == "0.3"
    from followbench.episode import EpisodeLog

    log = EpisodeLog.load(row["log_path"])
    assert log.header["job"]["key"] == job.key and log.n_steps == row["steps"]
    again = run_job(job)
    assert comparable([again]) == comparable([row])  # deterministic given the seed


def test_planner_error_is_a_row(toy: Path) -> None:
    job = make_job("chaser", "toy", 0, planner_params={"fail_at": 3})
    row = run_job(job)
    assert row["termination"] == "planner_error" and "chaser gave up" in row["error"] and row["steps"] == 2
    assert row["success"] == 0


def test_realtime_is_wired_through(toy: Path) -> None:
    from followbench.episode import EpisodeLog

    job = make_job("chaser", "toy", 0, realtime=True, max_steps=10)
    row = run_job(job, log_dir=os.fspath(Path(toy).parent / "rt"))
    assert row["realtime"] == 1 and EpisodeLog.load(row["log_path"]).header["realtime"] is True


# ---------------------------------------------------------------------- driver


def test_sweep_resumes_and_never_duplicates(toy: Path, tmp_path: Path) -> None:
    jobs = toy_jobs()
    with ResultStore(tmp_path / "r.sqlite") as store:
        first = run_sweep(jobs, store, InlineExecutor(), limit=5)
        assert (first.done, first.skipped, first.remaining) == (5, 0, len(jobs) - 5)
        second = run_sweep(jobs, store, InlineExecutor())
        assert (second.done, second.skipped, second.remaining) == (len(jobs) - 5, 5, 0)
        third = run_sweep(jobs + jobs, store, InlineExecutor())
        assert (third.done, third.skipped) == (0, len(jobs))
        assert store.count() == len(jobs)


def test_keyboard_interrupt_stops_cleanly(toy: Path, tmp_path: Path) -> None:
    jobs = toy_jobs()
    calls = []

    def on_progress(p: Any) -> None:
        calls.append(p.done)
        if p.done == 3:
            raise KeyboardInterrupt

    with ResultStore(tmp_path / "r.sqlite") as store:
        s = run_sweep(jobs, store, InlineExecutor(), on_progress=on_progress)
        assert s.interrupted and s.done == 3 and store.count() == 3


def test_retry_errors_reruns_only_infrastructure_errors(toy: Path, tmp_path: Path) -> None:
    jobs = toy_jobs(seeds=1)
    with ResultStore(tmp_path / "r.sqlite") as store:
        run_sweep(jobs, store, InlineExecutor())
        with store._transaction():
            store._conn.execute("UPDATE episodes SET termination='error' WHERE key=?", (jobs[0].key,))
        assert run_sweep(jobs, store, InlineExecutor()).done == 0
        again = run_sweep(jobs, store, InlineExecutor(), retry_errors=True)
        assert again.done == 1 and store.count() == len(jobs)


def test_inline_and_process_pool_give_identical_metrics(toy: Path, tmp_path: Path) -> None:
    jobs = toy_jobs()
    results = {}
    for name, ex in (("inline", InlineExecutor()), ("process", ProcessExecutor(2, chunksize=2))):
        with ResultStore(tmp_path / f"{name}.sqlite") as store:
            s = run_sweep(jobs, store, ex)
            assert s.done == len(jobs) and s.failed == 0
            results[name] = store.rows()
    assert comparable(results["inline"]) == comparable(results["process"])
    workers = {r["worker"] for r in results["process"]}
    assert len(workers) >= 1 and all(str(os.getpid()) not in w.split(":")[1] for w in workers)


def test_process_pool_survives_a_dying_worker(toy: Path, tmp_path: Path) -> None:
    f = JobFactory()
    good = [f.make("chaser", "toy", s, max_steps=10) for s in range(4)]
    deadly = f.make("chaser", "toy", 0, planner_params={"die_at": 2}, max_steps=10)
    jobs = [*good[:2], deadly, *good[2:]]
    with ResultStore(tmp_path / "r.sqlite") as store:
        s = run_sweep(jobs, store, ProcessExecutor(2, chunksize=2))
        rows = {r["key"]: r for r in store.rows()}
    assert s.done == 5 and len(rows) == 5
    # the heartbeat says the worker died inside the planner's plan(): the planner's failure, counted in SR
    dead = rows[deadly.key]
    assert dead["termination"] == "planner_error" and dead["success"] == 0
    assert dead["error"] == "the worker process died during plan() (exit code 3)" and dead["steps"] == 1
    assert dead["metrics"] == {"sr": 0.0, "termination": "planner_error"}
    assert all(rows[j.key]["termination"] not in ("error", "planner_error") for j in good)


def test_make_executor_errors() -> None:
    with pytest.raises(ParamError, match="unknown executor 'threads'"):
        make_executor("threads")
    with pytest.raises(ParamError, match="--address is only for --executor ray"):
        make_executor("process", 2, address="ray://x:1")


def test_ray_missing_is_a_clear_error(monkeypatch: pytest.MonkeyPatch, toy: Path) -> None:
    import builtins

    real_import = builtins.__import__

    def no_ray(name: str, *a: Any, **k: Any) -> Any:
        if name == "ray":
            raise ImportError("No module named 'ray'")
        return real_import(name, *a, **k)

    monkeypatch.setattr(builtins, "__import__", no_ray)
    from followbench.errors import FollowbenchError

    with pytest.raises(FollowbenchError, match=r"needs Ray: pip install 'followbench-core\[ray\]'"):
        list(make_executor("ray", 1).map(toy_jobs(seeds=1)[:1]))
