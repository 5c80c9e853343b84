"""The paper's Table tab:ciStats for the MPC family, with our defaults and with ``--compat released``.

The suite is the bundled ``benchmarks/suites/cistats.yaml`` (Perpendicular Crossing with 20 humans,
Cluttered Space with 20 obstacles and 30 humans, back following at 1.5 m, 100 seeds). Run it
(resumable: rerun the same command to continue; ``--seeds N`` runs the first N seeds only)::

    fb bench benchmarks/suites/cistats.yaml --planners mpc,mpc-traj,mpc-ds --workers 2 \\
        --store cistats-mpc.sqlite
    fb bench benchmarks/suites/cistats.yaml --planners mpc,mpc-traj,mpc-ds --workers 2 \\
        --compat released --store cistats-mpc-released.sqlite

then print the table (SR, TinTPerson and Jerk as mean +- std [95 % percentile-bootstrap CI of the
mean, 2000 resamples], as ``fb report``; the failure breakdown; the paper's figures beside)::

    python benchmarks/cistats_mpc.py cistats-mpc.sqlite cistats-mpc-released.sqlite [--seeds N]

The A/B of docs/planners-mpc.md (the released ``mpc`` in Cluttered Space with mpc-ds's released
DBSCAN, eps 0.5 / min_samples 3, every other value released; resumable)::

    python benchmarks/cistats_mpc.py --ab-eps STORE [--ab-seeds 10]

The simulator ablation of docs/planners-mpc.md ("The sensing order and the contact rule"): the
released rows again in the released simulator variants (``fb list simulators``), first 30 seeds::

    for sim in released-sensing released-contact released-sim; do
      fb bench benchmarks/suites/cistats.yaml --planners mpc,mpc-traj,mpc-ds --workers 2 --compat released \
          --simulator $sim --seeds 30 --store cistats-mpc-$sim.sqlite
    done
    python benchmarks/cistats_mpc.py cistats-mpc-released.sqlite cistats-mpc-released-*.sqlite --seeds 30

The crowd ablation of docs/planners-mpc.md ("The release's crowds"): the crossing with the release's
crowds (what ``--compat released`` runs since 2026-12-17), then with the fork's crowd behaviours,
each a suite of ``{scenario: perpendicular, params: {humans: 20, routes: released, ...}}`` with
``robot_avoidance: released`` and / or ``people_accel: instant``, with and without
``--simulator released-sim``::

    fb bench SUITE --planners mpc,mpc-traj,mpc-ds --workers 2 --compat released --store STORE
    python benchmarks/cistats_mpc.py cistats-mpc-released.sqlite STORE... [--seeds 50]

Rows are grouped by planner, mode, simulator (the simulator's name is part of every stored row) and
crowd behaviour (:func:`crowds`: the crossing's crowds, ours or the release's, and the fork's
``people_accel`` / ``robot_avoidance`` where a row ran them).
``--seeds N`` restricts every row to the seeds 0..N-1 that every planner and mode finished, so that
the rows of a run still in progress compare the same episodes. The default rows use the ``paper``
metric profile, the released rows the release's ``followbench-v1`` (what ``--compat released``
selects).
"""

from __future__ import annotations

import argparse
import zlib
from collections import defaultdict
from typing import Any

import numpy as np

from followbench.bench.store import ResultStore
from followbench.metrics.aggregate import summarize

PLANNERS = ("mpc", "mpc-traj", "mpc-ds")
SCENES = (
    ("perpendicular-v1", "Perpendicular Crossing, 20 humans"),
    ("cluttered-v1", "Cluttered Space, 20 obst., 30 humans"),
)
#: paper Table tab:ciStats: SR (%), TinTPerson (% mean +- std), Jerk (m/s^3 mean +- std)
PAPER: dict[tuple[str, str], tuple[str, str, str]] = {
    ("perpendicular-v1", "mpc"): ("47", "41.2 ± 34.9", "23.96 ± 11.03"),
    ("perpendicular-v1", "mpc-traj"): ("52", "45.7 ± 37.4", "28.96 ± 14.62"),
    ("perpendicular-v1", "mpc-ds"): ("51", "44.1 ± 34.8", "23.66 ± 11.71"),
    ("cluttered-v1", "mpc"): ("44", "36.0 ± 23.8", "19.63 ± 6.51"),
    ("cluttered-v1", "mpc-traj"): ("52", "49.6 ± 31.1", "25.39 ± 10.49"),
    ("cluttered-v1", "mpc-ds"): ("45", "36.0 ± 24.1", "19.94 ± 7.16"),
}


def cell(values: list[Any], scale: float, digits: int, label: str, n_boot: int, std: bool = True) -> str:
    """mean +- std [95 % CI of the mean] of the numeric ``values`` times ``scale``."""
    s = summarize(values, np.random.default_rng(zlib.crc32(label.encode())), n_boot=n_boot)
    if s.mean is None:
        return "n/a"
    out = f"{scale * s.mean:.{digits}f}"
    if std and s.std is not None:
        out += f" ± {scale * s.std:.{digits}f}"
    if s.ci_low is not None and s.ci_high is not None:
        out += f" [{scale * s.ci_low:.{digits}f}, {scale * s.ci_high:.{digits}f}]"
    return out


def failures(rows: list[dict[str, Any]]) -> str:
    """How the unsuccessful episodes ended: first contact by kind, else a failed search / other."""
    c: dict[str, int] = defaultdict(int)
    for r in rows:
        m = r["metrics"]
        if r.get("success"):
            continue
        if r["termination"] == "collision":
            hits = [k for k in ("obstacle", "human", "target") if (m.get(f"collisions_{k}") or 0) > 0]
            c[f"coll. {hits[0] if hits else 'obstacle'}"] += 1
        elif m.get("ssr") == 0.0:
            c["search"] += 1
        else:
            c["not in view at the end" if r["termination"] == "completed" else str(r["termination"])] += 1
    order = ("coll. obstacle", "coll. human", "coll. target", "search")
    keys = [k for k in order if c.get(k)] + sorted(k for k in c if k not in order)
    return ", ".join(f"{c[k]} {k}" for k in keys) or "none"


def crowds(r: dict[str, Any]) -> str:
    """Which crowds a crossing row ran: ``released`` (``routes=released``, in ``--compat released``
    since 2026-12-17) or ``ours`` (our generator; every row stored before ``routes`` existed),
    with ``+ instant accel`` / ``+ released avoidance`` where ``people_accel`` /
    ``robot_avoidance`` are the fork's; in the clutter ``-`` for our room and ``released room``
    for ``layout=released`` (in ``--compat released`` since 2026-12-17)."""
    params = r.get("scenario_params") or {}
    extra = ""
    if params.get("people_accel") == "instant":
        extra += " + instant accel"
    if params.get("robot_avoidance") == "released":
        extra += " + released avoidance"
    if r["scenario"] != "perpendicular-v1":
        return ("released room" if params.get("layout") == "released" else "-") + extra
    return ("released" if params.get("routes") == "released" else "ours") + extra


def load(stores: list[str]) -> dict[tuple[str, str, str, str, str], list[dict[str, Any]]]:
    """Rows by (scene, planner, compat, simulator, crowds) from every store (each row in its own profile)."""
    groups: dict[tuple[str, str, str, str, str], list[dict[str, Any]]] = defaultdict(list)
    for path in stores:
        with ResultStore(path, create=False, readonly=True) as st:
            for r in st.rows():
                if r["planner"] in PLANNERS:
                    key = (
                        r["scenario"],
                        r["planner"],
                        r.get("compat") or "followbench",
                        r.get("simulator") or "reference",
                        crowds(r),
                    )
                    groups[key].append(r)
    return groups


def table(stores: list[str], seeds: int | None, n_boot: int) -> str:
    groups = load(stores)
    if seeds is None:  # the seeds every row has
        common = None
        for rs in groups.values():
            got = {int(r["seed"]) for r in rs}
            common = got if common is None else common & got
        keep = common or set()
    else:
        keep = set(range(seeds))
    head = ["scene", "planner", "mode (profile)", "n", "SR %", "TinTPerson %", "Jerk m/s³", "failures", "paper SR"]
    head += ["paper TinTPerson", "paper Jerk"]
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join("---" for _ in head) + "|"]
    sims = sorted({k[3] for k in groups}, key=lambda x: (x != "reference", x))
    kinds = sorted({k[4] for k in groups}, key=lambda x: (x.split(" ")[0] != "-", x.split(" ")[0] != "ours", x))
    for scene, title in SCENES:
        for planner in PLANNERS:
            for compat, kind, sim in ((c, k, m) for c in ("followbench", "released") for k in kinds for m in sims):
                rs = [r for r in groups.get((scene, planner, compat, sim, kind), []) if int(r["seed"]) in keep]
                if not rs:
                    continue
                # the label seeds the bootstrap: rows of our crowds keep the labels (and CIs) they had
                lab = f"{scene}|{planner}|{compat}" + ("" if sim == "reference" else f"|{sim}")
                lab += "" if kind in ("-", "ours") else "|routes" + kind.removeprefix("released")
                sr = cell([r["metrics"].get("sr") for r in rs], 1.0, 0, lab + "|sr", n_boot, False)
                tin = cell([r["metrics"].get("tin_tperson") for r in rs], 1.0, 1, lab + "|tin", n_boot)
                jerk = cell([r["metrics"].get("jerk") for r in rs], 1.0, 2, lab + "|jerk", n_boot)
                mode = "defaults" if compat == "followbench" else "--compat released"
                mode += "" if sim == "reference" else f", --simulator {sim}"
                if compat == "released" and kind != "-":
                    base, _, extra = kind.partition(" + ")
                    mode += {"released": ", the release's crowds", "ours": ", our crowds"}.get(base, "")
                    mode += ", the release's room" if base == "released room" else ""
                    mode += "".join(f", {e}" for e in extra.split(" + ") if e)
                paper = PAPER[(scene, planner)] if compat == "released" else ("", "", "")
                row = [title, planner, f"{mode} ({rs[0]['profile']})", str(len(rs)), sr, tin, jerk, failures(rs)]
                lines.append("| " + " | ".join([*row, *paper]) + " |")
    return "\n".join(lines) + "\n"


def ab_eps(store: str, seeds: int) -> None:
    """The released mpc on Cluttered Space (20 obstacles, 30 humans, back 1.5 m) with DBSCAN eps
    0.5 / min_samples 3; prints collisions and mean TinTPerson beside the same seeds' rows."""
    from followbench.bench.executors import make_executor
    from followbench.bench.jobs import JobFactory
    from followbench.bench.store import open_store
    from followbench.bench.sweep import run_sweep

    f = JobFactory()
    scene = {"obstacles": 20, "humans": 30, "follow": "back", "distance": 1.5}
    pp = {"dbscan_eps_m": 0.5, "dbscan_min_samples": 3}
    jobs = [
        f.make("mpc", "cluttered", s, planner_params=pp, scenario_params=scene, compat="released") for s in range(seeds)
    ]
    with open_store(store) as st:
        run_sweep(jobs, st, make_executor("process", 2))
        rows = [r for r in st.rows() if r["planner"] == "mpc" and int(r["seed"]) < seeds]
    hits = sum(1 for r in rows if r["termination"] == "collision")
    tin = float(np.mean([r["metrics"]["tin_tperson"] for r in rows]))
    print(f"released mpc, eps 0.5 / 3, Cluttered Space seeds 0-{seeds - 1}: {hits} collisions, TinTPerson {tin:.1f} %")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("stores", nargs="*", help="results stores of fb bench (defaults and/or --compat released)")
    ap.add_argument("--ab-eps", metavar="STORE", help="run the eps 0.5 A/B of the released mpc into STORE")
    ap.add_argument("--ab-seeds", type=int, default=10)
    ap.add_argument("--seeds", type=int, help="only seeds 0..N-1 (default: the seeds every row finished)")
    ap.add_argument("--boot", type=int, default=2000, help="bootstrap resamples for the CIs")
    args = ap.parse_args()
    if args.ab_eps:
        ab_eps(args.ab_eps, args.ab_seeds)
    elif args.stores:
        print(table(args.stores, args.seeds, args.boot), end="")
    else:
        ap.error("give results stores (the table) or --ab-eps STORE")


if __name__ == "__main__":
    main()
