"""An ablation on a suite, paired with a baseline store's episodes.

    python benchmarks/ablation.py SUITE --planner mpc-traj --set nis_threshold=1000000 \\
        [--compat released] [--seeds 3] [--where family=layout --where follow=side] \\
        --baseline BASE.sqlite --store VARIANT.sqlite [--workers 2] [--by scenario,follow]

    # one released behaviour of the world on top of our defaults
    python benchmarks/ablation.py SUITE --planner mpc --scene robot=released \\
        --baseline BASE.sqlite --store VARIANT.sqlite

``--baseline`` may also be a compact export (results/*.csv.gz), whose rows hold no collision
kinds (those columns show -). ``--seeds`` takes ``N`` or a shard ``A:B`` as ``fb bench`` does.
``--baseline-set KEY=VALUE`` is a planner parameter of both sides: an ablation on top of an
earlier variant, whose store is then the baseline (``--set`` wins on the variant's side).

Every job of SUITE for PLANNER (``fb bench``'s jobs: ``followbench.bench.sweep.jobs_from_suite``)
is built twice: as the baseline (as ``fb bench`` runs it, so its key is the baseline store's) and
as the variant (a new key). The variant takes the ``--set`` planner parameters, the ``--scene``
scenario parameters (on top of the suite entry's and the mode's values), ``--profile`` (metric
profile) and ``--simulator``, at least one of them. ``--planner-mode followbench`` gives its planner
its own default for every parameter the mode would set to a released value (with ``--compat
released``: the released world with our planner); ``--planner-mode released`` gives it every
released value (our world with the released planner); ``--set`` wins over both.

``--where`` keeps the jobs whose family / scenario / seed / follow / distance / scenario parameter
equals the value (read from the baseline job). The variant jobs run into ``--store`` (resumable,
like ``fb bench``); then every job found in both stores is paired and the script prints, per
``--by`` group and overall, baseline vs variant SR, ASR, TVR, TinTPerson, TinPrivate, jerk and the
share of episodes with an obstacle / human / target collision, with the paired test of
``followbench.bench.stats.paired_test`` (exact McNemar for SR-like values, Wilcoxon otherwise).
Nothing is run for the baseline: run it first with ``fb bench``. ``--others mpc,mpc-ds`` adds the
means of those planners' rows of the baseline store on the same episodes.

This is how docs/results-why.md measures the mechanism behind a claim that does not hold.
"""

from __future__ import annotations

import argparse
import sys
from collections import defaultdict
from pathlib import Path
from typing import Any

import followbench  # noqa: F401  (before numpy: portable numerics, followbench._numerics)

# isort: split
import numpy as np

from followbench.bench.executors import make_executor
from followbench.bench.inputs import load_inputs
from followbench.bench.stats import paired_test
from followbench.bench.store import ResultStore
from followbench.bench.sweep import jobs_from_suite, run_sweep
from followbench.errors import ParamError
from followbench.suite import load_suite

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _results_args import guarded, key_values, seeds  # noqa: E402  (a sibling file)

METRICS = ("sr", "asr", "tvr", "tin_tperson", "tin_private", "jerk")
COLLISIONS = ("collisions_obstacle", "collisions_human", "collisions_target")


def _attr(job: Any, name: str) -> Any:
    if name == "family":
        return job.family
    if name == "scenario":
        return job.scenario
    if name == "seed":
        return job.seed
    return dict(job.scenario_params).get(name)


def _matches(job: Any, where: dict[str, str]) -> bool:
    return all(str(_attr(job, k)) == v for k, v in where.items())


def _value(row: dict[str, Any], metric: str) -> float | None:
    v = (row.get("metrics") or {}).get(metric)
    if v is None:
        return None
    return (100.0 if v > 0 else 0.0) if metric in COLLISIONS else float(v)


def compare(pairs: list[tuple[dict[str, Any], dict[str, Any]]], label: str, rng: np.random.Generator) -> None:
    cells = [f"{label} ({len(pairs)} pairs)"]
    for metric in METRICS + COLLISIONS:
        both = [(_value(b, metric), _value(v, metric)) for b, v in pairs]
        vals = [(x, y) for x, y in both if x is not None and y is not None]
        if not vals:
            cells.append(f"{metric} -")
            continue
        t = paired_test([y for _, y in vals], [x for x, _ in vals], rng, n_boot=1000)
        cells.append(f"{metric} {t.mean_b:.1f} -> {t.mean_a:.1f} (p {t.p:.3f})")
    print(" | ".join(cells))


def summary(rows: list[dict[str, Any]], label: str) -> None:
    """Means of the same metrics (no test): another planner's rows on the same episodes."""
    cells = [f"{label} ({len(rows)} episodes)"]
    for metric in METRICS + COLLISIONS:
        vals = [x for x in (_value(r, metric) for r in rows) if x is not None]
        cells.append(f"{metric} {np.mean(vals):.1f}" if vals else f"{metric} -")
    print(" | ".join(cells))


def main(argv: list[str] | None = None) -> int:
    return guarded(_main, argv)


def planner_mode_values(planner: str, mode: str) -> dict[str, Any]:
    """Every parameter of ``planner`` that declares a released value, at its default (``followbench``)
    or at that released value (``released``)."""
    from followbench.plugins import get_registry
    from followbench.runner import planner_params_spec

    specs = planner_params_spec(get_registry().get("planner", planner).load())
    return {s.name: (s.released if mode == "released" else s.default) for s in specs if s.has_released}


def _main(argv: list[str] | None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("suite")
    ap.add_argument("--planner", required=True)
    ap.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE", help="planner parameter")
    ap.add_argument(
        "--baseline-set",
        dest="base_sets",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="a planner parameter of the baseline and the variant alike (the baseline store ran it)",
    )
    ap.add_argument("--scene", action="append", default=[], metavar="KEY=VALUE", help="scenario parameter")
    ap.add_argument("--profile", default=None, help="the variant's metric profile")
    ap.add_argument("--simulator", default=None, help="the variant's simulator")
    ap.add_argument(
        "--planner-mode",
        default=None,
        choices=("followbench", "released"),
        help="the variant's planner: every parameter with a released value at its default or released value",
    )
    ap.add_argument("--where", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--compat", default=None, choices=("followbench", "released"))
    ap.add_argument("--seeds", type=seeds, default=None, help="N or A:B (fb bench --seeds)")
    ap.add_argument("--baseline", required=True)
    ap.add_argument("--store", required=True)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--by", default="scenario,follow", help="comma-separated job attributes to group by")
    ap.add_argument("--no-run", action="store_true", help="only compare what the stores hold")
    ap.add_argument(
        "--others",
        default="",
        help="comma-separated planners whose baseline-store rows on the same "
        "episodes are summarised beside (e.g. mpc,mpc-ds)",
    )
    a = ap.parse_args(argv)
    suite = load_suite(a.suite)
    where = key_values(a.where, "--where")
    explicit, scene = key_values(a.sets, "--set"), key_values(a.scene, "--scene")
    base_sets = key_values(a.base_sets, "--baseline-set")
    sets: dict[str, Any] = dict(explicit)
    if a.planner_mode is not None:
        sets = {**planner_mode_values(a.planner, a.planner_mode), **explicit}
    if not (sets or scene or a.profile or a.simulator):
        raise ParamError("no variant: give --set, --scene, --profile, --simulator or --planner-mode")
    variant = {
        **({"baseline": base_sets} if base_sets else {}),
        **({"planner-mode": a.planner_mode} if a.planner_mode else {}),
        **explicit,
        **{f"scene.{k}": v for k, v in scene.items()},
        **({"profile": a.profile} if a.profile else {}),
        **({"simulator": a.simulator} if a.simulator else {}),
    }
    by = [b for b in a.by.split(",") if b]

    def jobs(planner: str) -> list[Any]:
        got = jobs_from_suite(suite, [planner], seeds=a.seeds, compat=a.compat)
        return [j for j in got if _matches(j, where)]

    def paired_jobs(planner: str) -> tuple[list[Any], list[Any]]:
        """The baseline jobs and their variants, in pairs, filtered by the baseline job."""
        base = jobs_from_suite(suite, [planner], seeds=a.seeds, compat=a.compat, planner_params=base_sets or None)
        var = jobs_from_suite(
            suite,
            [planner],
            seeds=a.seeds,
            compat=a.compat,
            planner_params={**base_sets, **sets} or None,
            scenario_params=scene or None,
            profile=a.profile,
            simulator=a.simulator,
        )
        keep = [(b, v) for b, v in zip(base, var, strict=True) if _matches(b, where)]
        return [b for b, _ in keep], [v for _, v in keep]

    def rows(path: str, planner: str) -> dict[str, dict[str, Any]]:
        if path.endswith((".csv", ".csv.gz")):  # a compact export (no collision kinds: shown as -)
            return {r["key"]: r for r in load_inputs([path]) if r["planner"] == planner}
        with ResultStore(path, create=False, readonly=True) as st:
            return {r["key"]: r for r in st.iter_rows(where="WHERE planner = ?", args=(planner,))}

    def group(job: Any) -> tuple[Any, ...]:
        return tuple(_attr(job, k) for k in by)

    base_jobs, var_jobs = paired_jobs(a.planner)
    if not base_jobs:
        raise ParamError("--where keeps no job of the suite")
    same = next((b.key for b, v in zip(base_jobs, var_jobs, strict=True) if b.key == v.key), None)
    if same is not None:
        raise ParamError(f"the variant {variant} is the baseline (episode {same} has the same key)")
    print(f"{a.planner} {variant} on {a.suite} ({len(var_jobs)} jobs, where {where or 'all'})")
    if not a.no_run:
        with ResultStore(a.store) as store:
            run_sweep(var_jobs, store, make_executor("process", a.workers))
    base_rows, var_rows = rows(a.baseline, a.planner), rows(a.store, a.planner)
    groups: dict[tuple[Any, ...], list[tuple[dict[str, Any], dict[str, Any]]]] = defaultdict(list)
    for bj, vj in zip(base_jobs, var_jobs, strict=True):
        if bj.key in base_rows and vj.key in var_rows:
            groups[group(bj)].append((base_rows[bj.key], var_rows[vj.key]))
    rng = np.random.default_rng(0)
    print("baseline -> variant, % of episodes (collisions: % with at least one)")
    for key in sorted(groups, key=str):
        compare(groups[key], " ".join(map(str, key)), rng)
    compare([p for key in sorted(groups, key=str) for p in groups[key]], "all", rng)
    others = [o for o in a.others.split(",") if o]
    if others:
        print("the baseline store's rows of other planners on the same episodes (means)")
    for other in others:
        found = rows(a.baseline, other)
        grouped: dict[tuple[Any, ...], list[dict[str, Any]]] = defaultdict(list)
        for j in jobs(other):
            if j.key in found:
                grouped[group(j)].append(found[j.key])
        for key in sorted(grouped, key=str):
            summary(grouped[key], f"{other} {' '.join(map(str, key))}")
        summary([r for key in sorted(grouped, key=str) for r in grouped[key]], f"{other} all")
    return 0


if __name__ == "__main__":
    sys.exit(main())
