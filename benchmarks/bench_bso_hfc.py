"""Per-call timing of BSO-HFC (``bso-hfc``) over a recorded episode set, beside the paper's.

Recording: closed-loop episodes of the ``quick`` suite's scenario types (small crowds, back
and side following at 1.5 m, seed 0 by default; ``--scenarios`` picks a subset), run by the
reference simulator with ``bso-hfc`` driving; every observation is kept. Timing: each episode's
observations are replayed open loop into a fresh planner (so every round sees the same
inputs; ``plan()`` depends only on them), ``--rounds`` times. We report the median and p95 of
``plan()`` over every call, the thread CPU time of the same calls (what the planner itself
used; on a shared machine the wall time also holds the time other processes had the core),
and the stage times from ``PlanDebug.info``: map = occupancy grid + EDT; A* = front-end goal
+ Hybrid A* + fallback; optimiser = seed, timing, guidance and L-BFGS-B; tracker = reference
+ QP update + OSQP; the rest (plan() minus the four stages) is the shared perception and
glue. Calls that give way (map + tracker only) or stand still (hold, never seen) are in
plan() and listed separately.

    python benchmarks/bench_bso_hfc.py [--rounds 2] [--seed 0] [--scenarios corridor,cluttered]
    python benchmarks/bench_bso_hfc.py --outcomes released [--workers 2] [-p key=value ...]
    python benchmarks/bench_bso_hfc.py --ftol-check --scenarios corridor,cluttered,doorway,u-turn,circular

``--outcomes followbench|released`` runs the ``quick`` suite's 64 episodes instead (as ``fb bench
quick --planners bso-hfc`` does, profile ``paper``) with the defaults or with every released value
(``compat=released``: ``followbench.params.compat_values``) and prints the episodes ended by a
collision (obstacle / human / target), the mean ASR and TVR: the effect of the fixes together.

Paper (Tab. planTime, i9-12900K, released code): 19.76 +- 32.3 ms (mean +- variance, as printed).
Targets (2-core CI machine): median <= 5 ms, p95 <= 15 ms.

BLAS threads are pinned to one (as ``fb bench`` workers do): a threaded OpenBLAS on a small
machine makes scipy's L-BFGS-B several times slower.
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

import argparse  # noqa: E402
import json  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

from followbench.runner import make_world, run_episode  # noqa: E402
from followbench.types import Command, Observation, PlannerContext  # noqa: E402
from followbench_planners.bso_hfc.planner import MODES, BSOHFCPlanner  # noqa: E402

PAPER_MS = (19.76, 32.3)
TARGET_MEDIAN_MS, TARGET_P95_MS = 5.0, 15.0

#: the quick suite's scenarios and their crowd sizes (followbench-scenarios suites/quick.yaml)
QUICK: dict[str, dict[str, Any]] = {
    "two-triangle": {},
    "two-square": {},
    "u-turn": {},
    "figure-eight": {},
    "l-turn-30": {},
    "l-turn-45": {},
    "l-turn-60": {},
    "back-and-forth": {},
    "parallel": {"humans": 5},
    "perpendicular": {"humans": 5},
    "circular": {"humans": 5},
    "random": {"humans": 5},
    "corridor": {"humans": 4},
    "doorway": {"humans": 2},
    "intersection": {"humans": 2},
    "cluttered": {"humans": 10, "obstacles": 10},
}
STAGES = ("map_ms", "astar_ms", "spline_ms", "mpc_ms")
IDLE = {MODES["hold"], MODES["lost"], MODES["idle"]}


class _Recorder:
    """Drives the episode with a real planner and keeps what it was given."""

    def __init__(self, planner: BSOHFCPlanner) -> None:
        self.planner = planner
        self.context: PlannerContext | None = None
        self.observations: list[Observation] = []

    def reset(self, context: PlannerContext, rng: np.random.Generator) -> None:
        self.context = context
        self.planner.reset(context, rng)

    def plan(self, obs: Observation) -> Command:
        self.observations.append(obs)
        return self.planner.plan(obs)


def record(seed: int, scenarios: list[str]) -> list[tuple[str, PlannerContext, list[Observation]]]:
    out = []
    for name in scenarios:
        for follow in ("back", "side"):
            world = make_world(name, {**QUICK[name], "follow": follow, "distance": 1.5}, seed).obj
            rec = _Recorder(BSOHFCPlanner())
            log = run_episode(rec, world, seed)
            assert rec.context is not None
            end = str(log.header.get("termination", "?"))
            out.append((f"{name}/{follow} ({len(rec.observations)} steps, {end})", rec.context, rec.observations))
    return out


def replay(episodes: list[tuple[str, PlannerContext, list[Observation]]], rounds: int) -> dict[str, Any]:
    total: list[float] = []
    cpu: list[float] = []
    stages: dict[str, list[float]] = {k: [] for k in STAGES}
    rest: list[float] = []
    idle: list[float] = []
    give_way: list[float] = []
    expansions: list[float] = []
    iterations: list[float] = []
    mpc_iter: list[float] = []
    for _ in range(rounds):
        for _, ctx, observations in episodes:
            planner = BSOHFCPlanner()
            planner.reset(ctx, np.random.default_rng(0))
            for obs in observations:
                c0 = time.thread_time_ns()
                t0 = time.perf_counter()
                cmd = planner.plan(obs)
                dt = (time.perf_counter() - t0) * 1e3
                cpu.append((time.thread_time_ns() - c0) * 1e-6)
                total.append(dt)
                info = cmd.debug.info if cmd.debug is not None else {}
                if "spline_ms" in info:
                    for k in STAGES:
                        stages[k].append(info[k])
                    rest.append(dt - sum(info[k] for k in STAGES))
                    expansions.append(info["astar_expansions"])
                    iterations.append(info["spline_iterations"])
                    mpc_iter.append(info["mpc_iterations"])
                elif "map_ms" in info:
                    give_way.append(dt)
                elif info.get("bso_mode", MODES["idle"]) in IDLE:
                    idle.append(dt)
    return {
        "total": total,
        "cpu": cpu,
        "stages": stages,
        "rest": rest,
        "idle": idle,
        "give_way": give_way,
        "expansions": expansions,
        "iterations": iterations,
        "mpc_iter": mpc_iter,
    }


def _run_job(job: Any) -> dict[str, Any]:
    from followbench.bench.jobs import run_job

    return run_job(job)


def outcomes(compat: str, workers: int, extra: dict[str, str] | None = None) -> None:
    from concurrent.futures import ProcessPoolExecutor

    from followbench.bench.jobs import JobFactory
    from followbench.params import compat_values
    from followbench.suite import load_suite

    params: dict[str, Any] = {**compat_values(BSOHFCPlanner.params, compat), **(extra or {})}
    factory = JobFactory()
    jobs = [
        factory.make("bso-hfc", e.scenario, e.seed, planner_params=params, scenario_params=e.scenario_params())
        for e in load_suite("quick").episodes()
    ]
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=workers) as pool:
        rows = list(pool.map(_run_job, jobs, chunksize=1))
    for r in rows:  # run_job stores the metrics as JSON text
        r["metrics"] = json.loads(r["metrics"]) if isinstance(r.get("metrics"), str) else (r.get("metrics") or {})
    failed = [r for r in rows if not r["metrics"]]
    if failed:
        raise SystemExit(f"{len(failed)} episodes did not run: {[(r['scenario'], r['error']) for r in failed][:5]}")
    ended = {k: 0 for k in ("obstacle", "human", "target")}
    for r in rows:
        for k in ended:
            if r["termination"] == "collision" and r["metrics"][f"collisions_{k}"] > 0:
                ended[k] += 1
    other = [(r["scenario"], r["follow"], r["seed"], r["termination"]) for r in rows]
    other = [o for o in other if o[3] not in ("completed", "collision")]
    asr = statistics.fmean(float(r["metrics"]["asr"]) for r in rows)
    tvr = statistics.fmean(float(r["metrics"]["tvr"]) for r in rows)
    print(f"bso-hfc, quick suite, compat={compat} ({len(rows)} episodes, {time.perf_counter() - t0:.0f} s):")
    kinds = " / ".join(str(ended[k]) for k in ("obstacle", "human", "target"))
    print(f"  ended by a collision (obstacle / human / target): {kinds}")
    print(f"  mean ASR {asr:.1f} %, mean TVR {tvr:.1f} %; other terminations: {other or 'none'}")
    if params:
        print("  parameters: " + ", ".join(f"{k}={v}" for k, v in sorted(params.items())))


def ftol_check(episodes: list[tuple[str, PlannerContext, list[Observation]]], tolerances: list[float]) -> None:
    """Re-solve every second optimisation of the recorded episodes with each L-BFGS-B
    tolerance: iterations, CPU time and how far the control points move from the first's."""
    from scipy.optimize import fmin_l_bfgs_b

    from followbench_planners.bso_hfc import bspline

    calls: list[tuple[Any, ...]] = []
    orig = bspline.SplineOptimizer.optimize

    def spy(self: Any, ctrl: Any, guide: Any, grid: Any, dt: float) -> Any:
        calls.append((self, ctrl.copy(), guide.copy(), grid, dt))
        return orig(self, ctrl, guide, grid, dt)

    bspline.SplineOptimizer.optimize = spy  # type: ignore[method-assign]
    try:
        replay(episodes, 1)
    finally:
        bspline.SplineOptimizer.optimize = orig  # type: ignore[method-assign]
    calls = calls[::2]
    base: list[Any] = []
    for ftol in tolerances:
        its, xs = [], []
        c0 = time.thread_time()
        for opt, ctrl, guide, grid, dt in calls:
            prob = opt.problem(ctrl, guide, grid, dt)
            hs = grid.half_size_m
            x, _, d = fmin_l_bfgs_b(
                prob,
                ctrl[opt.free].ravel(),
                bounds=[(-hs, hs)] * (2 * len(opt.free)),
                maxiter=60,
                factr=ftol / np.finfo(float).eps,
            )
            its.append(d["nit"])
            xs.append(x)
        cpu = (time.thread_time() - c0) / len(calls) * 1e3
        line = (
            f"  ftol {ftol:.2e}: {len(calls)} optimisations, iterations median {_p(its, 50):.0f} p95 {_p(its, 95):.0f}"
        )
        line += f", {cpu:.2f} ms CPU each"
        if base:
            diff = [float(np.abs(a - b).max()) for a, b in zip(xs, base, strict=True)]
            line += (
                f"; control points moved vs the first: p95 {_p(diff, 95) * 1e3:.3f} mm, max {max(diff) * 1e3:.1f} mm"
            )
        else:
            base = xs
        print(line)


def _p(values: list[float], q: float) -> float:
    return float(np.percentile(values, q)) if values else float("nan")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--scenarios", default=",".join(QUICK), help="comma-separated subset of the quick suite's")
    ap.add_argument("--outcomes", choices=("followbench", "released"), help="run the quick suite's outcomes instead")
    ap.add_argument("--workers", type=int, default=2, help="processes for --outcomes")
    ap.add_argument("-p", "--param", action="append", default=[], help="planner parameter k=v for --outcomes")
    ap.add_argument(
        "--ftol-check", action="store_true", help="compare L-BFGS-B stopping tolerances on the recorded optimisations"
    )
    args = ap.parse_args()
    if args.outcomes:
        bad = [kv for kv in args.param if "=" not in kv]
        if bad:
            ap.error(f"--param takes key=value, got {bad}")
        outcomes(args.outcomes, args.workers, dict(kv.split("=", 1) for kv in args.param))
        return
    names = [s for s in args.scenarios.split(",") if s]
    unknown = sorted(set(names) - set(QUICK))
    if unknown:
        ap.error(f"unknown scenario(s) {unknown}; choose from {sorted(QUICK)}")
    t0 = time.perf_counter()
    episodes = record(args.seed, names)
    if args.ftol_check:
        print(f"recorded {len(episodes)} episodes ({', '.join(names)}; back and side; seed {args.seed})")
        ftol_check(episodes, [2.220446049250313e-09, 2.220446049250313e-07])
        return
    n = sum(len(o) for _, _, o in episodes)
    print(f"recorded {len(episodes)} episodes, {n} plan() calls, in {time.perf_counter() - t0:.0f} s:")
    for label, _, _ in episodes:
        print(f"  {label}")
    r = replay(episodes, args.rounds)
    tot = r["total"]
    med, p95 = statistics.median(tot), _p(tot, 95)
    print(f"\nplan() over {len(tot)} calls ({args.rounds} rounds), ms (stages: the planned calls):")
    print(f"  {'':<34}{'median':>8}{'p95':>8}{'mean':>8}{'max':>8}")
    print(f"  {'plan()':<34}{med:>8.2f}{p95:>8.2f}{statistics.fmean(tot):>8.2f}{max(tot):>8.2f}")
    c = r["cpu"]
    label = "plan(), thread CPU time"
    print(f"  {label:<34}{_p(c, 50):>8.2f}{_p(c, 95):>8.2f}{statistics.fmean(c):>8.2f}{max(c):>8.2f}")
    planned = len(r["rest"])
    labels = {
        "map_ms": "local map + EDT",
        "astar_ms": "front end (goal + Hybrid A*)",
        "spline_ms": "B-spline optimiser",
        "mpc_ms": "MPC tracker (OSQP)",
    }
    for k in STAGES:
        v = r["stages"][k]
        print(f"  {labels[k]:<34}{_p(v, 50):>8.3f}{_p(v, 95):>8.3f}{statistics.fmean(v):>8.3f}{max(v):>8.3f}")
    v = r["rest"]
    print(
        f"  {'shared perception + glue':<34}{_p(v, 50):>8.3f}{_p(v, 95):>8.3f}{statistics.fmean(v):>8.3f}{max(v):>8.3f}"
    )
    for key, label in (("give_way", "giving way (map + tracker)"), ("idle", "standing still (hold / lost)")):
        v = r[key]
        if v:
            print(f"  {label:<34}{_p(v, 50):>8.3f}{_p(v, 95):>8.3f}{statistics.fmean(v):>8.3f}{max(v):>8.3f}")
    print(
        f"\n  {planned} planned calls, {len(r['give_way'])} giving way, {len(r['idle'])} standing still; "
        f"A* expansions median {_p(r['expansions'], 50):.0f}, p95 "
        f"{_p(r['expansions'], 95):.0f}, max {max(r['expansions'], default=0):.0f}; L-BFGS-B iterations median "
        f"{_p(r['iterations'], 50):.0f}, p95 {_p(r['iterations'], 95):.0f}; OSQP iterations median "
        f"{_p(r['mpc_iter'], 50):.0f}"
    )
    load = os.getloadavg() if hasattr(os, "getloadavg") else (float("nan"),) * 3
    print(f"\nmachine: {os.cpu_count()} CPUs, load average {load[0]:.1f} / {load[1]:.1f} / {load[2]:.1f} at the end")
    print(f"paper (i9-12900K, released code): {PAPER_MS[0]} +- {PAPER_MS[1]} ms")
    print(
        f"target (2-core machine): median <= {TARGET_MEDIAN_MS} ms: {'met' if med <= TARGET_MEDIAN_MS else 'NOT met'}; "
        f"p95 <= {TARGET_P95_MS} ms: {'met' if p95 <= TARGET_P95_MS else 'NOT met'}"
    )


if __name__ == "__main__":
    main()
