"""The paper's Table tab:ciStats for the MPC family, with our defaults or the released values.

    python benchmarks/cistats_mpc.py --store cistats-mpc.sqlite [--workers 2] [--limit N]
    python benchmarks/cistats_mpc.py --released --store cistats-mpc-released.sqlite
    python benchmarks/cistats_mpc.py --table cistats-mpc.sqlite cistats-mpc-released.sqlite

The suite is ``benchmarks/suites/cistats-mpc.yaml`` (Perpendicular Crossing with 20 humans,
Cluttered Space with 20 obstacles and 30 humans, back following at 1.5 m, 100 seeds). Without
``--released`` this is exactly ``fb bench benchmarks/suites/cistats-mpc.yaml`` (same job keys,
same store). ``--released`` runs every planner with the values its parameters declare as
``released=`` (:func:`followbench.params.compat_values`) plus the shared following options'
released values (:data:`SHARED_RELEASED`), the scenario parameter ``robot=released`` and the
metric profile ``followbench-v1``: what ``fb bench ... --compat released`` selects once that
switch is installed. Rerunning a command resumes it. ``--table`` prints SR, TinTPerson and Jerk
(mean +- std [95 % bootstrap CI of the mean], as ``fb report``) beside the paper's figures.
"""

from __future__ import annotations

import argparse
import os
import zlib
from pathlib import Path
from typing import Any

#: the shared following options whose default differs from the release (their ParamSpecs in
#: followbench_planners.common.base): the released back pose along the robot->target line, the
#: target track kept 60 s, the target not avoided, no giving way
SHARED_RELEASED: dict[str, Any] = {
    "goal_variant": "released",
    "track_drop_s": 60.0,
    "avoid_target": False,
    "give_way_horizon_s": 0.0,
}
SUITE = Path(__file__).with_name("suites") / "cistats-mpc.yaml"
#: paper Table tab:ciStats: SR (%), TinTPerson (%), Jerk (m/s^3), per scene
PAPER = {
    ("perpendicular-v1", "mpc"): (47.0, 41.2, 23.96),
    ("perpendicular-v1", "mpc-traj"): (52.0, 45.7, 28.96),
    ("perpendicular-v1", "mpc-ds"): (51.0, 44.1, 23.66),
    ("cluttered-v1", "mpc"): (44.0, 36.0, 19.63),
    ("cluttered-v1", "mpc-traj"): (52.0, 49.6, 25.39),
    ("cluttered-v1", "mpc-ds"): (45.0, 36.0, 19.94),
}


def released_jobs(suite: Any, planners: list[str], seeds: int | None) -> list[Any]:
    from followbench.bench.jobs import JobFactory
    from followbench.bench.sweep import _first_seeds, select_planners
    from followbench.params import compat_values
    from followbench.runner import planner_params_spec

    factory = JobFactory()
    names = select_planners(suite.planners, planners or None, factory.registry)
    keep = None if seeds is None else _first_seeds(suite, seeds)
    jobs: dict[str, Any] = {}
    for ep in suite.episodes():
        if keep is not None and ep.seed not in keep.get(ep.scenario, ()):
            continue
        for name in names:
            spec = planner_params_spec(factory.planner(name)[1])
            declared = {s.name for s in spec}
            params = {k: v for k, v in SHARED_RELEASED.items() if k in declared}
            params.update(compat_values(spec, "released"))
            job = factory.make(
                name,
                ep.scenario,
                ep.seed,
                planner_params=params,
                scenario_params={**ep.scenario_params(), "robot": "released"},
                profile="followbench-v1",
            )
            jobs.setdefault(job.key, job)
    return list(jobs.values())


def run(args: argparse.Namespace) -> None:
    from followbench.bench.executors import make_executor
    from followbench.bench.store import open_store
    from followbench.bench.sweep import jobs_from_suite, run_sweep
    from followbench.suite import load_suite

    suite = load_suite(SUITE)
    planners = [p for p in (args.planners or "").split(",") if p]
    if args.released:
        jobs = released_jobs(suite, planners, args.seeds)
    else:
        jobs = jobs_from_suite(suite, planners or None, seeds=args.seeds)
    with open_store(args.store) as store:
        summary = run_sweep(
            jobs,
            store,
            make_executor("process", args.workers),
            limit=args.limit,
            on_progress=lambda p: print(f"{p.done}/{p.total} done, {p.failed} failed", flush=True),
        )
    print(summary)


def table(stores: list[str], n_boot: int) -> None:
    import numpy as np

    from followbench.bench.report import load_rows
    from followbench.metrics.aggregate import summarize

    def cell(vals: list[Any], scale: float, seed: str) -> str:
        s = summarize(vals, np.random.default_rng(zlib.crc32(seed.encode())), n_boot=n_boot)
        return f"{scale * s.mean:.1f} ± {scale * s.std:.1f} [{scale * s.ci_low:.1f}, {scale * s.ci_high:.1f}]"

    print("| scene | planner | column | n | SR % | TinTPerson % | Jerk m/s^3 | paper SR / TinTPerson / Jerk |")
    print("|---|---|---|---|---|---|---|---|")
    for path in stores:
        rows, profile = load_rows(path)
        by: dict[tuple[str, str], list[dict[str, Any]]] = {}
        for r in rows:
            by.setdefault((r["scenario"], r["planner"]), []).append(r)
        for key in sorted(by, key=lambda k: (k[0] != "perpendicular-v1", ["mpc", "mpc-traj", "mpc-ds"].index(k[1]))):
            rs = by[key]
            robot = rs[0]["scenario_params"].get("robot")
            col = "released" if robot == "released" else "followbench"
            metrics = [[r["metrics"].get(m) for r in rs] for m in ("sr", "tin_tperson", "jerk")]
            paper = PAPER.get(key)
            cells = [
                cell(metrics[0], 100.0, f"{key}|sr"),
                cell(metrics[1], 100.0, f"{key}|tin"),
                cell(metrics[2], 1.0, f"{key}|jerk"),
            ]
            ref = " / ".join(f"{x:g}" for x in paper) if paper else "-"
            print(f"| {key[0]} | {key[1]} | {col} ({profile}) | {len(rs)} | " + " | ".join(cells) + f" | {ref} |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--store", help="results store (SQLite); rerunning resumes")
    ap.add_argument("--released", action="store_true", help="the released values (see the module docstring)")
    ap.add_argument("--planners", help="comma-separated subset of the suite's planners")
    ap.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1))
    ap.add_argument("--seeds", type=int, help="only the first N seeds")
    ap.add_argument("--limit", type=int, help="run at most N new episodes, then stop")
    ap.add_argument("--table", nargs="+", metavar="STORE", help="print the table from these stores")
    ap.add_argument("--boot", type=int, default=2000, help="bootstrap resamples for the CIs")
    args = ap.parse_args()
    if args.table:
        table(args.table, args.boot)
    elif args.store:
        run(args)
    else:
        ap.error("give --store (to run) or --table STORE...")


if __name__ == "__main__":
    main()
