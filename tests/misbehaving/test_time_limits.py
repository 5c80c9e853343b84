"""Class 2: the per-call and per-episode wall-time limits are enforced.

In this process (``fb run --inline``, the inline executor) the limit interrupts a call
that runs Python code or sleeps. In the process executor and ``fb run`` a supervisor also
enforces them from outside: a planner that defeats the interruption (blocks SIGALRM,
swallows it) has its worker killed and replaced; its episode is stored as
``planner_error`` with the reason, its chunk-mates run once, on.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import pytest

from followbench.bench.executors import ProcessExecutor
from followbench.bench.jobs import JobFactory, make_job, run_job
from followbench.bench.store import ResultStore
from followbench.bench.sweep import run_sweep
from followbench.guard import TimeLimits, hard_limit_s

from .conftest import fb


def test_in_process_the_limit_interrupts_a_call_that_blocks(mb: Path) -> None:
    for how in ("sleep", "busy"):
        t0 = time.monotonic()
        row = run_job(make_job("mb", "mb-walk", 0, planner_params={"how": how}), limits=TimeLimits(call_s=0.3))
        assert time.monotonic() - t0 < 10.0
        assert row["termination"] == "planner_error" and row["steps"] == 2
        assert row["error"] == "plan() did not return within the per-call limit of 0.3 s"
        assert json.loads(row["metrics"])["sr"] == 0.0


def test_in_process_the_episode_limit(mb: Path) -> None:
    slow = make_job("mb", "mb-walk", 0, planner_params={"how": "slow", "slow_s": 0.1})
    row = run_job(slow, limits=TimeLimits(call_s=5.0, episode_s=1.0))
    assert row["termination"] == "timeout" and 3 <= row["steps"] < 20, row
    assert row["error"].startswith("the episode exceeded its wall-time limit of 1 s")
    for how, where in (("reset_sleep", "reset()"), ("init_sleep", "the planner's constructor")):
        t0 = time.monotonic()
        row = run_job(make_job("mb", "mb-walk", 0, planner_params={"how": how}), limits=TimeLimits(episode_s=1.0))
        assert time.monotonic() - t0 < 10.0
        assert row["termination"] == "timeout" and row["success"] == 0
        assert row["error"] == f"the episode exceeded its wall-time limit of 1 s (in {where})"


def test_the_supervisor_stops_what_the_in_process_limit_cannot(mb: Path, tmp_path: Path) -> None:
    """block_alarm and swallow defeat the in-process limit; sleep does not. One worker, one
    chunk: each stuck episode costs its own row, the steady ones around it run once."""
    mark = tmp_path / "runs.txt"
    f = JobFactory()
    steady = [f.make("mb-steady", "mb-walk", 0, planner_params={"tag": i, "mark": str(mark)}) for i in range(4)]
    stuck = {
        how: f.make("mb", "mb-walk", 0, planner_params={"how": how, "mark": str(mark)})
        for how in ("block_alarm", "swallow", "sleep")
    }
    jobs = [steady[0], stuck["block_alarm"], steady[1], stuck["swallow"], steady[2], stuck["sleep"], steady[3]]
    limits = TimeLimits(call_s=0.3)
    t0 = time.monotonic()
    with ResultStore(tmp_path / "r.sqlite") as store:
        summary = run_sweep(jobs, store, ProcessExecutor(1, chunksize=len(jobs)), limits=limits)
        rows = {r["key"]: r for r in store.rows()}
    assert time.monotonic() - t0 < 120.0
    assert summary.done == len(jobs) == len(rows)
    assert all(rows[j.key]["termination"] == "completed" for j in steady)
    for how in ("block_alarm", "swallow"):
        row = rows[stuck[how].key]
        assert row["termination"] == "planner_error" and row["success"] == 0 and row["steps"] == 2
        assert row["error"].startswith("plan() did not return within the per-call limit of 0.3 s (its worker process")
        assert row["metrics"] == {"sr": 0.0, "termination": "planner_error"}
    soft = rows[stuck["sleep"].key]  # interrupted in its worker, which lived on: the row has its log's metrics
    assert soft["error"] == "plan() did not return within the per-call limit of 0.3 s"
    assert "tvr" in soft["metrics"]
    runs = mark.read_text().split("\n")[:-1]
    assert sorted(line.split()[1] for line in runs) == sorted(
        ["steady0", "steady1", "steady2", "steady3", "block_alarm", "swallow", "sleep"]
    )  # nothing ran twice
    assert len({line.split()[0] for line in runs}) == 3  # two workers were replaced
    assert hard_limit_s(0.3) < 2.5


@pytest.mark.parametrize("how", ["block_alarm", pytest.param("sleep", marks=pytest.mark.slow)])
def test_fb_run_does_not_hang(mb: Path, tmp_path: Path, how: str) -> None:
    t0 = time.monotonic()
    res = fb(
        "run",
        "--planner",
        "mb",
        "--scenario",
        "mb-walk",
        "-p",
        f"how={how}",
        "--call-timeout",
        "0.5",
        "--out",
        str(tmp_path),
        "--json",
        timeout=120,
    )
    assert time.monotonic() - t0 < 60.0
    assert res.returncode == 1, res.stderr
    assert json.loads(res.stdout)["episode"]["termination"] == "planner_error"
    last = res.stderr.strip().splitlines()[-1]
    assert last.startswith("planner error: plan() did not return within the per-call limit of 0.5 s"), last
    assert ("its worker process was stopped" in last) == (how == "block_alarm")
