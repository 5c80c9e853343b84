"""Regenerate the committed table of measured episode costs that ``fb bench --dry-run`` estimates
from (followbench-core/src/followbench/bench/episode_costs.csv; followbench.bench.estimate).

    python benchmarks/episode_costs.py STORE [STORE ...] [--out PATH]

Each store's finished episodes give the mean CPU time (``cpu_s``) per planner, compat mode, scene
and human number; the table keeps one line per store and key (the estimate pools them, weighted
by episodes). Measure on a quiet machine: ``cpu_s`` is robust to load, not immune to it.
"""

from __future__ import annotations

import argparse
import sys
from datetime import UTC, datetime
from pathlib import Path

from followbench.bench.estimate import COSTS_FILE, measure_costs, write_costs
from followbench.bench.store import ResultStore


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("stores", nargs="+")
    ap.add_argument("--out", default=str(COSTS_FILE))
    a = ap.parse_args(argv)
    records = []
    for s in a.stores:
        with ResultStore(s, create=False, readonly=True) as st:
            records += measure_costs(st.rows(), source=Path(s).name)
    header = [
        "Measured CPU time per episode (cpu_s, mean of finished episodes) per planner, compat, scene, humans.",
        "Regenerate: python benchmarks/episode_costs.py " + " ".join(Path(s).name for s in a.stores),
        f"Written {datetime.now(UTC).date().isoformat()} on the 2-core development machine.",
    ]
    write_costs(records, a.out, header)
    print(f"wrote {len(records)} lines to {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
