"""The Ray executor on a local 2-CPU instance gives the same metrics as the inline one.

Run by ``nox -s ray`` (Ray, followbench-core, followbench-scenarios and the example planner
installed); skipped where Ray is not installed. Nothing leaves the machine: local instance,
no dashboard, usage stats off.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import pytest

os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
ray = pytest.importorskip("ray")
pytest.importorskip("followbench_scenarios")
pytest.importorskip("followbench_myplanner")

from followbench.bench.executors import InlineExecutor, RayExecutor  # noqa: E402
from followbench.bench.jobs import TIMING_METRICS  # noqa: E402
from followbench.bench.store import ResultStore  # noqa: E402
from followbench.bench.sweep import jobs_from_suite, run_sweep  # noqa: E402
from followbench.suite import parse_suite  # noqa: E402

SUITE = {
    "name": "ray-test",
    "seeds": 3,
    "planners": ["myplanner"],
    "follow": [{"mode": "back", "distance": 1.5}, {"mode": "side", "distance": 1.5}],
    "scenarios": [
        {"scenario": "two-triangle"},
        {"scenario": "parallel", "params": {"humans": 5}},
        {"scenario": "doorway", "params": {"humans": 2}},
    ],
}


def comparable(rows: list[dict[str, Any]]) -> dict[str, tuple[Any, ...]]:
    out = {}
    for r in rows:
        m = {k: v for k, v in r["metrics"].items() if k not in TIMING_METRICS}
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


def test_ray_two_workers_matches_inline(tmp_path: Path) -> None:
    jobs = jobs_from_suite(parse_suite(SUITE, "ray.yaml"), max_steps=100)
    assert len(jobs) == 18
    results = {}
    for name, ex in (("inline", InlineExecutor()), ("ray", RayExecutor(2, chunksize=2))):
        with ResultStore(tmp_path / f"{name}.sqlite") as store:
            s = run_sweep(jobs, store, ex, log_dir=str(tmp_path / f"logs-{name}"))
            assert s.done == len(jobs) and s.failed == 0, s
            results[name] = store.rows()
    assert comparable(results["ray"]) == comparable(results["inline"])
    workers = {r["worker"] for r in results["ray"]}
    assert all(w.split(":")[1] != str(os.getpid()) for w in workers)  # ran in Ray worker processes
    assert all(Path(r["log_path"]).is_file() for r in results["ray"])
    assert not ray.is_initialized()  # the executor shut down the instance it started


def test_ray_workers_pin_threads(tmp_path: Path) -> None:
    ray.init(num_cpus=2, include_dashboard=False, logging_level="warning")
    try:
        from followbench.bench import _worker

        @ray.remote(num_cpus=1)
        def env() -> dict[str, str | None]:
            return {k: os.environ.get(k) for k in _worker.THREAD_ENV}

        got = ray.get(env.options(runtime_env={"env_vars": dict(_worker.THREAD_ENV)}).remote())
        assert got == _worker.THREAD_ENV
        # an executor on an already initialised Ray reuses it and leaves it running
        jobs = jobs_from_suite(parse_suite(dict(SUITE, seeds=1), "ray.yaml"), max_steps=30)
        with ResultStore(tmp_path / "r.sqlite") as store:
            assert run_sweep(jobs, store, RayExecutor(2)).done == len(jobs)
        assert ray.is_initialized()
    finally:
        ray.shutdown()


SITE = Path(__file__).parents[1] / "misbehaving" / "site"


@pytest.fixture
def misbehaving(monkeypatch: pytest.MonkeyPatch) -> Any:
    """The misbehaving-planner plugin (tests/misbehaving/site), here and in Ray's workers."""
    import importlib.metadata as md

    from followbench.plugins import registry as registry_mod

    monkeypatch.syspath_prepend(str(SITE))
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(SITE), os.environ.get("PYTHONPATH", "")]))
    real = md.entry_points

    def with_plugin(group: str) -> Any:
        return [*real(group=group), *(ep for d in md.distributions(path=[str(SITE)]) for ep in d.entry_points)]

    monkeypatch.setattr(registry_mod.md, "entry_points", with_plugin)
    registry_mod.reset_registry()
    yield
    registry_mod.reset_registry()


def test_ray_tasks_contain_planners_that_block_or_die(misbehaving: Any, tmp_path: Path) -> None:
    """A Ray task runs its chunk in a supervised child process: a planner stuck past the
    per-call limit, or one that kills its process, costs its own episode only."""
    from followbench.bench.jobs import JobFactory
    from followbench.guard import TimeLimits

    f = JobFactory()
    steady = [f.make("mb-steady", "mb-walk", 0, planner_params={"tag": i}) for i in range(3)]
    stuck = f.make("mb", "mb-walk", 0, planner_params={"how": "block_alarm"})
    dies = f.make("mb", "mb-walk", 0, planner_params={"how": "exit_process"})
    jobs = [steady[0], stuck, steady[1], dies, steady[2]]
    with ResultStore(tmp_path / "r.sqlite") as store:
        s = run_sweep(jobs, store, RayExecutor(1, chunksize=len(jobs)), limits=TimeLimits(call_s=0.3))
        rows = {r["key"]: r for r in store.rows()}
    assert s.done == len(jobs) == len(rows)
    assert all(rows[j.key]["termination"] == "completed" for j in steady)
    assert rows[stuck.key]["termination"] == "planner_error"
    assert rows[stuck.key]["error"].startswith("plan() did not return within the per-call limit of 0.3 s (its worker")
    assert rows[dies.key]["error"] == "the worker process died during plan() (exit code 7)"
