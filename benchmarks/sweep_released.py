"""``fb bench`` with every planner parameter at its released value (``compat=released``).

Each planner's parameters that declare a ``released`` value (``ParamSpec.released``,
``followbench.params.compat_values``) are set to it; the jobs, keys, executor and store are
``fb bench``'s, so ``fb report`` reads the store as usual and a rerun resumes.

    python benchmarks/sweep_released.py quick --planners adap-rpf --workers 2 --store released.sqlite
"""

from __future__ import annotations

import argparse
import dataclasses

from followbench.bench.executors import make_executor
from followbench.bench.jobs import KEY_LENGTH
from followbench.bench.store import ResultStore
from followbench.bench.sweep import jobs_from_suite, run_sweep
from followbench.params import compat_values
from followbench.plugins import get_registry
from followbench.serialize import content_hash
from followbench.suite import load_suite


def released_jobs(suite: str, planners: list[str] | None, seeds: int | None) -> list:  # type: ignore[type-arg]
    reg = get_registry()
    out = []
    for job in jobs_from_suite(load_suite(suite), planners, seeds=seeds):
        cls = reg.load("planner", job.planner)
        params = {**dict(job.planner_params), **compat_values(cls.params, "released")}
        job = dataclasses.replace(job, planner_params=tuple(sorted(params.items())))
        out.append(dataclasses.replace(job, key=content_hash(job.identity(), length=KEY_LENGTH)))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("suite")
    ap.add_argument("--planners", default=None, help="comma-separated planner names")
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--seeds", type=int, default=None)
    ap.add_argument("--store", default="released.sqlite")
    args = ap.parse_args()
    jobs = released_jobs(args.suite, args.planners.split(",") if args.planners else None, args.seeds)
    with ResultStore(args.store) as store:
        summary = run_sweep(jobs, store, make_executor("process", args.workers))
    print(summary.as_dict())


if __name__ == "__main__":
    main()
