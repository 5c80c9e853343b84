"""Run stored episodes again here and say whether this machine gives the same rows.

    python benchmarks/reproduce_rows.py results/t5s20.csv.gz --suite paper-table5-s20 \\
        [--seeds 5,6] [--min-steps 500] [--per-planner 1] [--planners mpc,sfm] [--compat released]

For each planner, the cheapest stored episodes (by ``cpu_s``) of the given seeds with more than
``--min-steps`` steps (long episodes show a divergence best) are rebuilt from the suite (the same
key), run in this process, and compared with the stored row exactly: termination, steps and every
metric of the compact export but the timing ones. Prints one line per episode (``same`` or what
differs) and the numerics of this process (docs/sweeps.md, "Portable numerics"); exits 1 if any
episode differs.
"""

from __future__ import annotations

import argparse
import sys

import followbench  # noqa: F401  (first: portable numerics apply before numpy loads)


def main(argv: list[str] | None = None) -> int:
    from followbench import _numerics
    from followbench.bench.inputs import COMPACT_METRICS, load_inputs
    from followbench.bench.jobs import run_job
    from followbench.bench.sweep import jobs_from_suite
    from followbench.suite import load_suite

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("inputs", nargs="+", help="results stores or compact exports")
    ap.add_argument("--suite", required=True, help="the suite the episodes are rebuilt from")
    ap.add_argument("--seeds", default=None, help="comma-separated seed values (default: any)")
    ap.add_argument("--min-steps", type=int, default=500)
    ap.add_argument("--per-planner", type=int, default=1)
    ap.add_argument("--planners", default=None)
    ap.add_argument("--compat", default=None, choices=["followbench", "released"])
    a = ap.parse_args(argv)

    rows = load_inputs(a.inputs)
    seeds = None if a.seeds is None else {int(s) for s in a.seeds.split(",")}
    compat = a.compat or "followbench"
    wanted = None if a.planners is None else set(a.planners.split(","))
    picked: dict[str, list[dict]] = {}
    for r in sorted(rows, key=lambda r: (r.get("cpu_s") or 0.0, r["key"])):
        if r.get("compat") != compat or (wanted is not None and r["planner"] not in wanted):
            continue
        if (seeds is not None and r["seed"] not in seeds) or (r.get("steps") or 0) <= a.min_steps:
            continue
        got = picked.setdefault(r["planner"], [])
        if len(got) < a.per_planner:
            got.append(r)
    by_key = {r["key"]: r for rs in picked.values() for r in rs}
    jobs = [j for j in jobs_from_suite(load_suite(a.suite), sorted(picked), compat=a.compat) if j.key in by_key]
    print(f"numerics: {_numerics.status()}; {len(jobs)} of {len(by_key)} picked episodes found in {a.suite}")
    differ = 0
    import json

    for j in jobs:
        stored = by_key[j.key]
        row = run_job(j)
        metrics = json.loads(row["metrics"] or "{}")
        bad = [c for c in ("termination", "steps") if row[c] != stored.get(c)]
        for m in COMPACT_METRICS:
            if m == "plan_time_mean_ms":
                continue
            want, have = stored["metrics"].get(m), metrics.get(m)
            if want is None and have is None:
                continue
            if want is None or have is None or float(have) != float(want):
                bad.append(m)
        differ += bool(bad)
        what = "same" if not bad else "differs: " + ", ".join(bad)
        steps = f"steps {stored['steps']:>4} -> {row['steps']:>4}"
        print(f"{j.planner:10s} {j.scenario:18s} seed {j.seed:<3d} {steps}  {what}")
    print(f"{len(jobs) - differ} of {len(jobs)} episodes gave the stored row")
    return 1 if differ else 0


if __name__ == "__main__":
    sys.exit(main())
