"""Planners side by side on the same episodes of results inputs, with exact McNemar tests.

    python benchmarks/paired.py results/t5s20.csv.gz --planners mpc,mpc-ds,mpc-traj \\
        --where family=layout --where follow=side [--by scenario] [--compat followbench] \\
        [--suite paper-table5-s20 --seeds 10]

Rows of every input (stores or compact exports) are paired across planners by episode (scene,
parameters, seed, following mode: ``followbench.bench.inputs.identity``). For each ``--by`` group
and overall, and each pair of planners, prints the share of episodes with SR = 100 (success),
SSR = 100 (the target never lost for too long) and ASR = 100 (no collision), and the exact
McNemar p of each difference. ``--where`` keeps rows whose family / scenario / follow / seed /
scene parameter equals the value; ``--suite S --seeds N`` (or a shard ``A:B``, as ``fb bench``
takes it) keeps the rows of those seeds of the suite's entries (the rows of its jobs' keys), so a
figure measured on the first N seeds stays reproducible as more seeds join an export. Nothing is
run.
"""

from __future__ import annotations

import argparse
import itertools
import sys
from collections import defaultdict
from pathlib import Path
from typing import Any

import followbench  # noqa: F401  (before numpy: portable numerics)
from followbench.bench.inputs import identity, load_inputs
from followbench.bench.stats import mcnemar_exact
from followbench.bench.sweep import jobs_from_suite
from followbench.errors import ParamError
from followbench.suite import load_suite

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _results_args import add_row_selection, guarded, key_values  # noqa: E402  (a sibling file)

FLAGS = (("SR", "success"), ("SSR", "ssr"), ("ASR", "asr"))


def _attr(row: dict[str, Any], name: str) -> str:
    if name in row and name != "scenario_params":
        return str(row[name])
    return str((row.get("scenario_params") or {}).get(name))


def _flag(row: dict[str, Any], what: str) -> bool:
    if what == "success":
        return bool(row["success"])
    return (row["metrics"].get(what) or 0.0) == 100.0


def main(argv: list[str] | None = None) -> int:
    return guarded(_main, argv)


def _main(argv: list[str] | None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    add_row_selection(ap, suite_required=False, compat_default="followbench", compat_choices=None)
    a = ap.parse_args(argv)
    planners = a.planners.split(",")
    keys: set[str] | None = None
    if a.seeds is not None:
        if a.suite is None:
            raise ParamError("--seeds needs --suite (the suite whose seed positions they are)")
        keys = {j.key for j in jobs_from_suite(load_suite(a.suite), planners, seeds=a.seeds, compat=a.compat)}
    where = key_values(a.where, "--where")
    by = [b for b in a.by.split(",") if b]
    episodes: dict[tuple[Any, ...], dict[str, dict[str, Any]]] = defaultdict(dict)
    for r in load_inputs(a.inputs):
        if (
            r["planner"] in planners
            and r["compat"] == a.compat
            and (keys is None or r["key"] in keys)
            and all(_attr(r, k) == v for k, v in where.items())
        ):
            episodes[identity(r, drop=("planner",))][r["planner"]] = r
    groups: dict[tuple[str, ...], list[dict[str, dict[str, Any]]]] = defaultdict(list)
    for ep in episodes.values():
        if len(ep) == len(planners):
            first = ep[planners[0]]
            groups[tuple(_attr(first, b) for b in by)].append(ep)
            groups[("all",)].append(ep)
    for key in sorted(groups, key=lambda k: (k == ("all",), k)):
        eps = groups[key]
        print(f"{' '.join(key)} ({len(eps)} episodes)")
        for name, what in FLAGS:
            shares = {p: 100.0 * sum(_flag(e[p], what) for e in eps) / len(eps) for p in planners}
            tests = []
            for p, q in itertools.combinations(planners, 2):
                b = sum(_flag(e[p], what) and not _flag(e[q], what) for e in eps)
                c = sum(_flag(e[q], what) and not _flag(e[p], what) for e in eps)
                tests.append(f"{p} vs {q} p {mcnemar_exact(b, c):.2g}")
            cells = ", ".join(f"{p} {shares[p]:.1f}" for p in planners)
            print(f"  {name} = 100 %: {cells}; {'; '.join(tests)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
