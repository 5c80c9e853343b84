"""What the stored collision episodes of a compact export hit: obstacle, human or target.

    python benchmarks/collision_kinds.py results/t5s20.csv.gz --suite paper-table5-s20 \\
        --planners mpc,mpc-ds,mpc-traj --where family=layout --where follow=side [--by scenario] \\
        [--seeds 10]

A compact export keeps whether an episode ended in a collision, not with what. This rebuilds
each such episode of the given planners from the suite (the same key), runs it again here and
counts the kinds (``collisions_obstacle`` / ``_human`` / ``_target`` of its metrics) per
``--by`` group and planner. Each rerun is checked against the stored row (termination and
steps); a mismatch is reported, since the kinds then describe another episode (portable
numerics make reruns reproduce: docs/sweeps.md). ``--seeds N`` (or a shard ``A:B``) keeps those
seeds of the suite's entries, as ``fb bench --seeds`` does. Results stores hold the kinds already.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import Counter, defaultdict
from pathlib import Path

import followbench  # noqa: F401  (before numpy: portable numerics)
from followbench.bench.inputs import load_inputs
from followbench.bench.jobs import run_job
from followbench.bench.sweep import jobs_from_suite
from followbench.suite import load_suite

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _results_args import add_row_selection, guarded, key_values  # noqa: E402  (a sibling file)

KINDS = ("obstacle", "human", "target")


def main(argv: list[str] | None = None) -> int:
    return guarded(_main, argv)


def _main(argv: list[str] | None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    add_row_selection(ap, suite_required=True, compat_default=None, compat_choices=("followbench", "released"))
    a = ap.parse_args(argv)
    where = key_values(a.where, "--where")
    by = [b for b in a.by.split(",") if b]
    stored = {r["key"]: r for r in load_inputs(a.inputs) if r["termination"] == "collision"}

    def attr(row: dict, name: str) -> str:
        return str(row[name]) if name in row else str((row.get("scenario_params") or {}).get(name))

    suite_jobs = jobs_from_suite(load_suite(a.suite), a.planners.split(","), seeds=a.seeds, compat=a.compat)
    jobs = [j for j in suite_jobs if j.key in stored and all(attr(stored[j.key], k) == v for k, v in where.items())]
    counts: dict[tuple[str, ...], Counter[str]] = defaultdict(Counter)
    mismatched = 0
    for j in jobs:
        row, old = run_job(j), stored[j.key]
        if row["termination"] != old["termination"] or row["steps"] != old["steps"]:
            mismatched += 1
            print(
                f"{j.key} {j.planner}: stored {old['termination']} at {old['steps']}, here {row['termination']} "
                f"at {row['steps']}",
                file=sys.stderr,
            )
            continue
        metrics = json.loads(row["metrics"] or "{}")
        group = (*(attr(old, b) for b in by), j.planner)
        for kind in KINDS:
            if (metrics.get(f"collisions_{kind}") or 0) > 0:
                counts[group][kind] += 1
        counts[group]["episodes"] += 1
    for group in sorted(counts):
        c = counts[group]
        print(f"{' '.join(group)}: {c['episodes']} collisions: " + ", ".join(f"{k} {c[k]}" for k in KINDS))
    print(f"{len(jobs) - mismatched} of {len(jobs)} collision episodes reproduced their stored row")
    return 1 if mismatched else 0


if __name__ == "__main__":
    sys.exit(main())
