"""Benchmarks of the sweep machinery (``fb bench``).

1. Overhead of the sweep machinery (job keys, row building, store writes, scheduling) over
   a bare loop of ``make_planner`` / ``make_world`` / ``run_episode`` / ``results_dict`` for
   a cheap planner (target: < 5 %); logging (.npz per episode) reported separately.
2. Throughput of the process pool at 1 and 2 workers (target: 2 workers >= 90 % of 2x).
3. Episodes per second per core on the ``quick`` suite with the example planner.
4. Projected wall time of the paper's full protocol (Table V suites bundled with
   followbench-scenarios) per planner on this machine, from a sample of each suite's
   episode configurations (seed 0) timed here.

Run: ``python benchmarks/bench_sweep.py [--sample N] [--workers N]`` (``nox -s bench``).
Needs followbench-scenarios and the example planner ``myplanner``.
"""

from __future__ import annotations

import argparse
import os
import random
import tempfile
import time
from collections import defaultdict
from pathlib import Path
from typing import Any

TABLE_V = ("trajectories", "dynamic-f", "dynamic-h", "layout-f", "layout-h", "layout-o")


def _jobs(suite: str, planners: list[str] | None = None, **kw: Any) -> list[Any]:
    from followbench.bench.sweep import jobs_from_suite
    from followbench.suite import load_suite

    return jobs_from_suite(load_suite(suite), planners, **kw)


def bare(jobs: list[Any], clock: Any = time.perf_counter) -> float:
    """The same episodes without the sweep machinery."""
    from followbench.metrics import results_dict
    from followbench.runner import RunOptions, make_planner, make_world, run_episode
    from followbench.sim.simulator import ReferenceSimulator

    t0 = clock()
    for j in jobs:
        p = make_planner(j.planner, dict(j.planner_params))
        w = make_world(j.scenario, dict(j.scenario_params), j.seed)
        log = run_episode(
            p.obj,
            w.obj,
            j.seed,
            simulator=ReferenceSimulator(),
            options=RunOptions(max_steps=j.max_steps),
            header={"planner": p.info},
        )
        results_dict(log, j.profile)
    return clock() - t0


def swept(jobs: list[Any], executor: Any, log_dir: str | None = None, clock: Any = time.perf_counter) -> float:
    return swept_rows(jobs, executor, log_dir, clock)[0]


def swept_rows(
    jobs: list[Any], executor: Any, log_dir: str | None = None, clock: Any = time.perf_counter
) -> tuple[float, list[dict[str, Any]]]:
    from followbench.bench.store import ResultStore
    from followbench.bench.sweep import run_sweep

    with tempfile.TemporaryDirectory() as tmp, ResultStore(Path(tmp) / "r.sqlite") as store:
        t0 = clock()
        s = run_sweep(jobs, store, executor, log_dir=log_dir and str(Path(tmp) / log_dir))
        dt = clock() - t0
        assert s.done == len(jobs), s
        rows = store.rows()
    return dt, rows


def overhead(reps: int) -> None:
    from followbench.bench.executors import InlineExecutor

    jobs = [j for j in _jobs("quick", ["myplanner"], max_steps=150) if j.family == "trajectory"]
    bare(jobs[:2])  # warm caches (imports, routes)
    swept(jobs[:2], InlineExecutor())
    # CPU time of this process (everything runs inline): robust to other load on the machine
    cpu = time.process_time
    # interleaved rounds (bare, swept, logged), the least-disturbed of each: a burst of the
    # host's noise hits one round of every variant rather than all rounds of one
    tbs, tss, tls = [], [], []
    for _ in range(reps):
        tbs.append(bare(jobs, cpu))
        tss.append(swept(jobs, InlineExecutor(), clock=cpu))
        tls.append(swept(jobs, InlineExecutor(), log_dir="logs", clock=cpu))
    tb, ts, tl = min(tbs), min(tss), min(tls)
    per = tb / len(jobs)
    print(
        f"[1] overhead, {len(jobs)} cheap episodes (myplanner, trajectory scenes, 150 steps, "
        f"{per * 1e3:.1f} ms CPU/episode bare; {_load()}):"
    )
    print(
        f"    CPU time: bare loop {tb:.3f} s | sweep (store, rows, keys) {ts:.3f} s -> overhead "
        f"{100 * (ts - tb) / tb:+.1f} % (target < 5 %) | with .npz logs {tl:.3f} s ({100 * (tl - tb) / tb:+.1f} %)"
    )


def _load() -> str:
    try:
        return f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs"
    except OSError:
        return "load unknown"


def scaling(n_workers: int) -> dict[int, float]:
    """Throughput at 1 and n workers; utilisation = episode time / (workers x elapsed) shows
    whether the pool keeps its workers busy (independent of how loaded the machine is)."""
    from followbench.bench.executors import ProcessExecutor

    jobs = _jobs("quick", ["myplanner"])
    rates, cpu_rates = {}, {}
    print(f"[2] process pool on quick x myplanner ({len(jobs)} full-length episodes; {_load()}):")
    for w in sorted({1, n_workers}):
        dt, rows = swept_rows(jobs, ProcessExecutor(w))
        rates[w] = len(jobs) / dt
        busy = sum(r["wall_s"] for r in rows) / (w * dt)
        cpu = sum(r["cpu_s"] for r in rows)
        cpu_rates[w] = len(jobs) / cpu
        print(
            f"    {w} worker(s): {rates[w]:.2f} episodes/s ({rates[w] / (w * rates[1]):.0%} of {w} x single-worker), "
            f"workers busy {busy:.0%} of the time, {cpu / len(jobs) * 1e3:.0f} ms CPU per episode"
        )
    return cpu_rates


def per_core(rates: dict[int, float]) -> None:
    from followbench.bench.executors import default_workers

    w = max(rates)
    print(
        f"[3] quick suite, myplanner: {rates[w]:.2f} episodes per worker CPU-second at {w} workers = episodes/s "
        f"per dedicated core ({default_workers()} usable cores)"
    )


def projection(sample: int, workers: int) -> None:
    from followbench.bench.executors import ProcessExecutor
    from followbench.bench.store import ResultStore
    from followbench.bench.sweep import run_sweep
    from followbench.plugins import get_registry
    from followbench.suite import load_suite

    planners = get_registry().names("planner")
    rng = random.Random(0)
    picked: list[Any] = []
    job_suite: dict[str, str] = {}
    counts: dict[str, int] = {}
    for name in TABLE_V:
        suite = load_suite(name)
        per_planner = _jobs(name, planners)
        counts[name] = len(suite)
        configs = defaultdict(list)
        for j in per_planner:
            if j.seed == min(suite.seeds):
                configs[(j.scenario, j.scenario_params)].append(j)
        keys = sorted(configs, key=str)
        for k in rng.sample(keys, min(sample, len(keys))):
            picked += configs[k]
            job_suite.update((j.key, name) for j in configs[k])
    with tempfile.TemporaryDirectory() as tmp, ResultStore(Path(tmp) / "p.sqlite") as store:
        t0 = time.perf_counter()
        run_sweep(picked, store, ProcessExecutor(workers))
        elapsed = time.perf_counter() - t0
        rows = store.rows()
    by = defaultdict(list)
    for r in rows:
        by[(r["planner"], job_suite.get(r["key"], "?"))].append(r["cpu_s"])
    total_eps = sum(counts.values())
    print(
        f"[4] full paper protocol (Table V: {', '.join(f'{n} {c}' for n, c in counts.items())} = {total_eps} "
        f"episodes per planner), projected from {len(picked)} sampled episodes ({elapsed:.0f} s):"
    )
    for p in planners:
        cpu_s = 0.0
        for name in TABLE_V:
            walls = by.get((p, name))
            if walls:
                cpu_s += counts[name] * sum(walls) / len(walls)
        print(
            f"    {p:12s} {cpu_s / 3600:7.2f} core-hours -> {cpu_s / 3600 / workers:6.2f} h on {workers} workers here"
        )


def main() -> None:
    from followbench.bench.executors import default_workers

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=min(2, default_workers()))
    ap.add_argument("--sample", type=int, default=6, help="episode configurations timed per Table V suite")
    ap.add_argument("--reps", type=int, default=5)
    ap.add_argument("--skip-projection", action="store_true")
    ap.add_argument("--only-overhead", action="store_true")
    args = ap.parse_args()
    overhead(args.reps)
    if args.only_overhead:
        return
    rates = scaling(args.workers)
    per_core(rates)
    if not args.skip_projection:
        projection(args.sample, args.workers)


if __name__ == "__main__":
    main()
