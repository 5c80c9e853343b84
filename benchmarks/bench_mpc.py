"""The MPC family on a recorded episode set: plan() timings beside the original's, and the
reference check of the RDA solver against IPOPT.

Episode set: ``mpc`` driven closed loop for ``--steps`` steps on five scenes (the two of the
paper's Table tab:ciStats, Perpendicular Crossing with 20 humans and Cluttered Space with 20
obstacles and 30 humans, plus corridor, doorway and random crowd; back following at 1.5 m,
``robot=followbench``), its observations recorded, plus copies of the first two with the
target hidden for steps 50-99 (the search path). Each planner then replays the observations
(fresh planner per episode, one process) and we report the median and p95 of ``plan()`` and
of the solver alone (``PlanDebug.info["solve_ms"]``), the ADMM iterations and how many calls
stopped below the tolerance within the iteration cap. Every planner first replays one episode
untimed (a process's first replay runs slower), then ``--rounds`` timed replays of all episodes,
interleaved across the planners, are pooled.

    python benchmarks/bench_mpc.py [--steps 150] [--rounds 3] [--ipopt-every 6] [--no-ipopt] [--hand-built]
        [--rda-src PATH --rda-python PATH]

* IPOPT reference check: every ``--ipopt-every``-th recorded ``mpc`` problem is solved again by
  the OBCA nonlinear program (CasADi + IPOPT, :mod:`followbench_planners.mpc.reference`, best
  of two starts: our plan and zero controls) and both plans are scored on the same problem
  (:func:`~followbench_planners.mpc.reference.evaluate_plan`): our cost against IPOPT's and
  our largest constraint violation, at the planner's settings (as solved in the episode) and
  solved to convergence (50 iterations, tolerance 1e-5, OSQP 1e-6, cold).
* The original: with ``--rda-src`` (a checkout of hanruihua/RDA-planner) and ``--rda-python``
  (an interpreter with cvxpy 1.5.2 and pathos from PyPI; the RDA planner itself is not on
  PyPI) the released solver is timed on the same problems in the same run
  (``benchmarks/_rda_original.py``). Without them the reference figures are printed:
  measured on a 2-core machine like this one, one process: ~30 ms median, ~120 ms with 4
  forced ADMM iterations; the paper's 48.4 ms (i9-12900K).

Targets (2-core machine, one process, horizon 10, 5 obstacle slots): mpc plan() median <= 3 ms,
p95 <= 8 ms; mpc-traj median <= 6 ms, p95 <= 15 ms; mpc-ds within 1 ms of mpc (median, same
calls) while the target is visible and median <= 6 ms while searching. Wall clock and the
thread's CPU time are both printed: on a loaded machine the wall clock includes waiting for a
core.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import subprocess
import tempfile
import time
from typing import Any

import numpy as np

from followbench.runner import RunOptions, make_planner, make_world, run_episode

SCENES = (
    ("perpendicular", {"humans": 20}, 1),
    ("cluttered", {"obstacles": 20, "humans": 30}, 0),
    ("corridor", {}, 2),
    ("doorway", {}, 3),
    ("random", {}, 4),
)
_CONFIG_KEYS = (
    "horizon",
    "dt_s",
    "length_m",
    "width_m",
    "v_max_mps",
    "w_max_radps",
    "a_max_mps2",
    "alpha_max_radps2",
    "ref_speed_mps",
)
#: steps of the two occluded copies of the first two episodes during which the target is hidden
OCCLUSION = (50, 100)
PAPER_MS = {"mpc": 48.4, "mpc-traj": 94.0, "mpc-ds": 48.1}
TARGET_MS = {"mpc": (3.0, 8.0), "mpc-traj": (6.0, 15.0), "mpc-ds": (None, None)}  # mpc-ds: see its two lines
ORIGINAL_REF_MS = (30.0, 120.0)  # median per call (warm-started, 1-2 iterations), 4 forced iterations


class _Recorder:
    """A planner wrapper that records the observations it is given."""

    def __init__(self, inner: Any) -> None:
        self.inner = inner
        self.observations: list[Any] = []
        self.context: Any = None

    def reset(self, context: Any, rng: np.random.Generator) -> None:
        self.context = context
        self.inner.reset(context, rng)

    def plan(self, obs: Any) -> Any:
        self.observations.append(obs)
        return self.inner.plan(obs)


def machine_speed() -> tuple[float, float]:
    """This thread's CPU time of two fixed workloads: one numpy call on 40 numbers (us) and one
    empty Python loop iteration (ns). Printed with the timings, so that figures taken on a
    loaded (or another) machine can be compared."""
    a = np.ones(40)
    c0 = time.thread_time()
    for _ in range(100_000):
        np.add(a, a)
    c1 = time.thread_time()
    for _ in range(1_000_000):
        pass
    c2 = time.thread_time()
    return 10.0 * (c1 - c0), 1e3 * (c2 - c1)


def _load() -> str:
    """The 1, 5 and 15 minute load averages (what ``uptime`` shows), or "n/a"."""
    try:
        return " / ".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:
        return "n/a"


def record(steps: int) -> list[tuple[str, Any, list[Any]]]:
    out = []
    for scen, params, seed in SCENES:
        rec = _Recorder(make_planner("mpc", {}).obj)
        world = make_world(scen, params, seed).obj
        run_episode(rec, world, seed, options=RunOptions(max_steps=steps))
        out.append((f"{scen} s{seed}", rec.context, rec.observations))
    # the target is rarely lost in these scenes: two copies with it hidden for OCCLUSION steps
    # (the search paths of the planners; the robot's recorded motion is mpc's)
    k0, k1 = OCCLUSION
    for name, ctx, obs in out[:2]:
        hidden = [dataclasses.replace(o, target=None) if k0 <= k < k1 else o for k, o in enumerate(obs)]
        out.append((f"{name} occluded {k0}-{k1}", ctx, hidden))
    return out


def replay(name: str, episodes: list[tuple[str, Any, list[Any]]], capture: bool = False) -> dict[str, Any]:
    """Time ``plan()`` of planner ``name`` on every recorded observation."""
    plan_s: list[float] = []
    plan_cpu_s: list[float] = []
    solve_ms: list[float] = []
    iters: list[float] = []
    status: list[float] = []
    modes: list[str] = []
    visible: list[bool] = []
    solve_cpu: list[float] = []
    problems: list[dict[str, Any]] = []
    for e, (_, ctx, obs_list) in enumerate(episodes):
        planner = make_planner(name, {}).obj
        planner.reset(ctx, np.random.default_rng(0))
        if capture:
            solve = planner.solver.solve

            def spy(state, reference, obstacles=None, *, velocity=None, ref_speed=None, _solve=solve, _e=e):  # type: ignore[no-untyped-def]
                c0 = time.thread_time()
                res = _solve(state, reference, obstacles, velocity=velocity, ref_speed=ref_speed)
                solve_cpu.append(time.thread_time() - c0)
                problems.append(
                    {
                        "episode": _e,
                        "state": np.asarray(state, float).copy(),
                        "velocity": tuple(velocity or (0.0, 0.0)),
                        "reference": np.asarray(reference, float).copy(),
                        "ref_speed": ref_speed,
                        "obstacles": obstacles,
                        "result": res,
                    }
                )
                return res

            planner.solver.solve = spy
        for o in obs_list:
            c0 = time.thread_time()
            t0 = time.perf_counter()
            cmd = planner.plan(o)
            plan_s.append(time.perf_counter() - t0)
            plan_cpu_s.append(time.thread_time() - c0)
            info = cmd.debug.info if cmd.debug is not None else {}
            modes.append(cmd.debug.mode if cmd.debug is not None else "")
            visible.append(o.target is not None)
            if "solve_ms" in info:
                solve_ms.append(info["solve_ms"])
                iters.append(info.get("iterations", 0.0))
                status.append(info.get("status", 0.0))
    return {
        "plan_ms": 1e3 * np.array(plan_s),
        "plan_cpu_ms": 1e3 * np.array(plan_cpu_s),
        "solve_ms": np.array(solve_ms),
        "iterations": np.array(iters),
        "status": np.array(status),
        "modes": np.array(modes),
        "visible": np.array(visible, bool),
        "problems": problems,
        "solve_cpu_ms": 1e3 * np.array(solve_cpu),
    }


def _q(a: np.ndarray, p: float) -> float:
    return float(np.percentile(a, p)) if a.size else math.nan


def ipopt_check(
    problems: list[dict[str, Any]], every: int, config: Any, converged_iterations: int = 50
) -> dict[str, dict[str, float]]:
    """Our plans against IPOPT's on every ``every``-th problem with obstacles."""
    from followbench_planners.mpc.rda import RDASolver
    from followbench_planners.mpc.reference import ReferenceSolver, best_of, evaluate_plan

    sel = [p for p in problems if p["result"].ok and p["result"].slots > 0][::every]
    conv_cfg = dataclasses.replace(config, max_iterations=converged_iterations, tolerance=1e-5, osqp_eps=1e-6)
    refs: dict[int, ReferenceSolver] = {}
    rows: dict[str, list[tuple[float, float]]] = {"planner settings": [], "converged": []}
    t_ipopt: list[float] = []
    for pr in sel:
        res = pr["result"]
        state, vel, vref = pr["state"], pr["velocity"], pr["ref_speed"] or config.ref_speed_mps
        obs = pr["obstacles"]
        sub = obs.subset(res.obstacle_index)
        conv = RDASolver(conv_cfg).solve(state, pr["reference"], sub, velocity=vel, ref_speed=vref)
        for label, r in (("planner settings", res), ("converged", conv)):
            if not r.ok:
                continue
            M = r.slots
            if M not in refs:
                refs[M] = ReferenceSolver(config, M)
            idx = np.arange(M) if label == "converged" else r.obstacle_index
            src = sub if label == "converged" else obs
            t0 = time.perf_counter()
            best = best_of(
                [
                    refs[M].solve(state, vel, r.reference, vref, src, idx, r.controls),
                    refs[M].solve(state, vel, r.reference, vref, src, idx, None),
                ]
            )
            t_ipopt.append(time.perf_counter() - t0)
            ours = evaluate_plan(config, state, vel, r.reference, vref, src.subset(idx), r.controls, r.safety_distances)
            theirs = evaluate_plan(
                config, state, vel, r.reference, vref, src.subset(idx), best.controls, best.safety_distances
            )
            rows[label].append(
                ((ours.cost - theirs.cost) / max(abs(theirs.cost), 1e-9), ours.violation, theirs.violation)
            )
    out = {}
    for label, vals in rows.items():
        rel = np.array([v[0] for v in vals])
        viol = np.array([v[1] for v in vals])
        ref_viol = np.array([v[2] for v in vals])
        feasible = ref_viol <= 1e-3  # IPOPT found a plan within 1 mm of every constraint
        out[label] = {
            "n": float(rel.size),
            "median_pct": 100 * float(np.median(rel)),
            "p90_pct": 100 * _q(rel, 90),
            "max_pct": 100 * float(rel.max()),
            "within_2pct": float((rel <= 0.02).mean()),
            "max_violation_mm": 1e3 * float(viol.max()),
            "n_feasible": float(feasible.sum()),
            "within_2pct_feasible": float((rel[feasible] <= 0.02).mean()) if feasible.any() else math.nan,
            "max_violation_feasible_mm": 1e3 * float(viol[feasible].max()) if feasible.any() else math.nan,
            "over_1mm": float((viol > 1e-3).sum()),
            "over_1mm_ipopt_too": float(((viol > 1e-3) & ~feasible).sum()),
            "max_ipopt_violation_mm": 1e3 * float(ref_viol.max()),
        }
    out["ipopt"] = {"median_ms": 1e3 * float(np.median(t_ipopt)) / 2.0}
    return out


def _box(cx: float, cy: float, ax: float, ay: float, ang: float = 0.0) -> np.ndarray:
    c, s = math.cos(ang), math.sin(ang)
    base = np.array([[-ax, -ay], [ax, -ay], [ax, ay], [-ax, ay]])
    return np.array([cx, cy]) + base @ np.array([[c, s], [-s, c]])


#: the hand-built problems (those of tests/planners/test_rda.py): name, state, executed velocity,
#: goal, boxes (4, 2), people (x, y, vx, vy; radius 0.3 m)
HAND_BUILT: tuple[tuple[str, Any, tuple[float, float], Any, list[Any], list[tuple[float, ...]]], ...] = (
    ("box straight ahead", np.zeros(3), (0.0, 0.0), np.array([5.0, 0.0, 0.0]), [_box(2.3, -0.45, 0.3, 0.5)], []),
    (
        "wall alongside",
        np.array([0.0, -0.6, 0.3]),
        (1.0, 0.2),
        np.array([6.0, 0.9, 0.0]),
        [_box(3.0, 1.35, 6.0, 0.05)],
        [],
    ),
    ("person crossing", np.zeros(3), (1.5, 0.0), np.array([6.0, 0.0, 0.0]), [], [(2.5, -1.2, 0.0, 1.0)]),
    (
        "rotated box + person",
        np.array([1.0, 1.0, 1.0]),
        (0.5, -0.5),
        np.array([3.0, 4.0, 1.5]),
        [_box(2.0, 2.5, 0.5, 0.2, 0.6)],
        [(3.0, 3.0, -0.5, -0.5)],
    ),
)


def hand_built_check() -> list[tuple[str, int, float, float, float, float]]:
    """Per hand-built problem, solved to convergence (50 ADMM iterations, tolerance 1e-5, OSQP
    1e-6) and by IPOPT (best of two starts): name, slots, our cost, IPOPT's, the relative
    difference, our largest constraint violation (m)."""
    from followbench.types import RobotSpec
    from followbench_planners.mpc.rda import RDAConfig, RDAObstacles, RDASolver
    from followbench_planners.mpc.reference import ReferenceSolver, best_of, evaluate_plan

    cfg = RDAConfig.from_robot(
        RobotSpec(v_min_mps=-2.0, v_max_mps=2.0), max_iterations=50, tolerance=1e-5, osqp_eps=1e-6
    )
    out = []
    for name, state, vel, goal, polys, people in HAND_BUILT:
        parts = [RDAObstacles.from_polygons(polys)] if polys else []
        if people:
            arr = np.array(people, float)
            parts.append(RDAObstacles.from_disks(arr[:, :2], 0.3, arr[:, 2:]))
        obs = RDAObstacles.concat(*parts)
        res = RDASolver(cfg).solve(state, goal, obs, velocity=vel)
        ref = ReferenceSolver(cfg, res.slots)
        idx = res.obstacle_index
        best = best_of(
            [
                ref.solve(state, vel, res.reference, cfg.ref_speed_mps, obs, idx, res.controls),
                ref.solve(state, vel, res.reference, cfg.ref_speed_mps, obs, idx, None),
            ]
        )
        sub = obs.subset(idx)
        ours = evaluate_plan(cfg, state, vel, res.reference, cfg.ref_speed_mps, sub, res.controls, res.safety_distances)
        theirs = evaluate_plan(
            cfg, state, vel, res.reference, cfg.ref_speed_mps, sub, best.controls, best.safety_distances
        )
        rel = (ours.cost - theirs.cost) / max(abs(theirs.cost), 1e-9)
        out.append((name, int(res.slots), float(ours.cost), float(theirs.cost), rel, float(ours.violation)))
    return out


def print_hand_built() -> None:
    print("hand-built problems, converged, against IPOPT (OBCA): per problem")
    print(
        f"{'problem':22s} {'slots':>5s} {'our cost':>10s} {'IPOPT cost':>10s} {'ours vs IPOPT':>13s} {'violation':>10s}"
    )
    for name, slots, ours, theirs, rel, viol in hand_built_check():
        print(f"{name:22s} {slots:5d} {ours:10.3f} {theirs:10.3f} {100 * rel:12.3f}% {1e3 * viol:7.3f} mm")


def box_ablation(steps: int = 60) -> list[tuple[float, bool, float, float]]:
    """A 0.6 x 1.0 m box across the way to a goal 2.4 m beyond it, 0.1 m off the line (a
    centred box makes the side it is passed on a tie of rounding errors; robot at the origin,
    v in [-2, 2] m/s): closed loop on the simulator's robot model with and without the exact
    penalty and the penetration certificate. Per variant: the exact penalty, the certificate,
    the least clearance reached (-1: collision) and the least clearance any plan predicted."""
    from followbench.sim.robot import clip_command, integrate
    from followbench.types import RobotSpec
    from followbench_planners.mpc.rda import RDAConfig, RDAObstacles, RDASolver, trajectory_distances

    robot = RobotSpec(v_min_mps=-2.0, v_max_mps=2.0)
    box = RDAObstacles.from_polygons([np.array([[2.0, -0.4], [2.6, -0.4], [2.6, 0.6], [2.0, 0.6]])])
    out = []
    for penalty, certificate in ((0.0, False), (0.0, True), (1000.0, False), (1000.0, True)):
        cfg = RDAConfig.from_robot(robot, exact_penalty=penalty, penetration_certificate=certificate)
        solver = RDASolver(cfg)
        s, v = np.zeros(3), (0.0, 0.0)
        reached, planned = math.inf, math.inf
        for _ in range(steps):
            res = solver.solve(s, (5.0, 0.0, 0.0), box, velocity=v)
            if not res.ok:
                reached = -1.0
                break
            planned = min(planned, float(res.distances.min()))
            vv, ww, _ = clip_command(float(res.first_control[0]), float(res.first_control[1]), *v, robot, cfg.dt_s)
            s = np.array(integrate(s[0], s[1], s[2], vv, ww, cfg.dt_s))
            v = (vv, ww)
            reached = min(reached, float(trajectory_distances(cfg, s[None], box)[0].min()))
        out.append((penalty, certificate, reached, planned))
    return out


def original_timings(problems: list[dict[str, Any]], config: Any, rda_src: str, rda_python: str) -> dict[str, Any]:
    """Run benchmarks/_rda_original.py on the same problems (another interpreter)."""
    data = {
        "config": {
            k: getattr(config, k)
            for k in (
                "horizon",
                "dt_s",
                "length_m",
                "width_m",
                "v_max_mps",
                "w_max_radps",
                "a_max_mps2",
                "alpha_max_radps2",
                "ref_speed_mps",
            )
        },
        "problems": [
            {
                "episode": p["episode"],
                "state": [float(v) for v in p["state"][:3]],
                "goal": [float(v) for v in np.asarray(p["reference"]).reshape(-1, 3)[-1]],
                "vertices": p["obstacles"].vertices.tolist() if p["obstacles"] is not None else [],
                "counts": p["obstacles"].counts.tolist() if p["obstacles"] is not None else [],
                "radii": p["obstacles"].radii.tolist() if p["obstacles"] is not None else [],
            }
            for p in problems
        ],
    }
    with tempfile.TemporaryDirectory() as tmp:
        src = os.path.join(tmp, "problems.json")
        dst = os.path.join(tmp, "out.json")
        with open(src, "w") as fh:
            json.dump(data, fh)
        here = os.path.dirname(os.path.abspath(__file__))
        subprocess.run(
            [rda_python, os.path.join(here, "_rda_original.py"), "--rda-src", rda_src, src, dst],
            check=True,
            timeout=3600,
        )
        with open(dst) as fh:
            return json.load(fh)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=150)
    ap.add_argument("--ipopt-every", type=int, default=6)
    ap.add_argument("--no-ipopt", action="store_true")
    ap.add_argument(
        "--converged-iterations", type=int, default=50, help="ADMM iterations of the IPOPT check's converged solves"
    )
    ap.add_argument("--hand-built", action="store_true", help="only the per-problem IPOPT check of the hand-built set")
    ap.add_argument("--planners", default="mpc,mpc-traj,mpc-ds")
    ap.add_argument(
        "--rounds",
        type=int,
        default=3,
        help="replay every planner this many times, interleaved; medians and p95 pool all rounds' calls "
        "(one round's median moves by +-0.4 ms from run to run on the 2-core machine)",
    )
    ap.add_argument("--rda-src", default=os.environ.get("FB_RDA_SRC"))
    ap.add_argument("--rda-python", default=os.environ.get("FB_RDA_PYTHON"))
    args = ap.parse_args()
    if args.hand_built:
        print_hand_built()
        return

    t0 = time.perf_counter()
    speed0 = machine_speed()
    print(
        f"machine: numpy call on 40 numbers {speed0[0]:.2f} us, empty Python loop {speed0[1]:.0f} ns (CPU time); "
        f"load average {_load()}"
    )
    episodes = record(args.steps)
    n_obs = sum(len(o) for _, _, o in episodes)
    print(
        f"recorded {len(episodes)} episodes, {n_obs} steps ({time.perf_counter() - t0:.0f} s): "
        + ", ".join(e[0] for e in episodes)
    )
    from followbench.plugins import get_registry

    known = set(get_registry().names("planner"))
    names = [n for n in args.planners.split(",") if n in known]
    # one untimed replay of the first episode per planner: the first replay of a process otherwise runs
    # ~0.3-0.5 ms per call slower (measured: whichever planner goes first), which a sweep worker pays once
    for name in names:
        replay(name, episodes[:1])
    results: dict[str, dict[str, Any]] = {}
    for r in range(args.rounds):  # rounds interleaved (mpc, mpc-traj, mpc-ds, mpc, ...): the figures pool them
        for name in names:
            res = replay(name, episodes, capture=(name == "mpc" and r == 0))
            if name not in results:
                results[name] = res
                continue
            for k, v in res.items():
                if isinstance(v, np.ndarray):
                    results[name][k] = np.concatenate([results[name][k], v])
    print()
    print(
        "plan() per call, ms (median / p95): wall clock and this thread's CPU time; the solver alone "
        "(info solve_ms); ADMM iterations; calls stopped below the tolerance"
    )
    print(
        f"{'planner':10s} {'calls':>6s} {'plan() wall':>16s} {'plan() CPU':>16s} {'solver':>16s} "
        f"{'iterations 1/2/3/4':>20s} {'converged':>10s} {'target':>10s} {'paper':>7s}"
    )
    for name, r in results.items():
        p, c, s, it = r["plan_ms"], r["plan_cpu_ms"], r["solve_ms"], r["iterations"].astype(int)
        hist = "/".join(str(int((it == k).sum()) // args.rounds) for k in (1, 2, 3, 4))  # the same every round
        conv = float((r["status"] == 1.0).mean()) if r["status"].size else math.nan
        tgt = TARGET_MS.get(name, (None, None))
        tgt_s = f"{tgt[0]:.0f} / {tgt[1]:.0f}" if tgt[0] is not None else "-"
        print(
            f"{name:10s} {p.size:6d} {np.median(p):7.2f} / {_q(p, 95):6.2f} {np.median(c):7.2f} / {_q(c, 95):6.2f} "
            f"{_q(s, 50):7.2f} / {_q(s, 95):6.2f} {hist:>20s} {100 * conv:9.1f}% {tgt_s:>10s} "
            f"{PAPER_MS.get(name, math.nan):7.1f}"
        )
    if "mpc-ds" in results:
        r = results["mpc-ds"]
        vis = r["visible"]
        print()
        for label, m in (("target visible", vis), ("searching", ~vis)):
            if not m.any():
                print(f"mpc-ds {label}: no calls")
                continue
            line = (
                f"mpc-ds {label:15s} {int(m.sum()):5d} calls: plan() wall {np.median(r['plan_ms'][m]):.2f} / "
                f"{_q(r['plan_ms'][m], 95):.2f} ms, CPU {np.median(r['plan_cpu_ms'][m]):.2f} / "
                f"{_q(r['plan_cpu_ms'][m], 95):.2f} ms"
            )
            if label == "target visible" and "mpc" in results:
                ref = results["mpc"]
                same = m[: ref["plan_ms"].size] if ref["plan_ms"].size == m.size else None
                if same is not None:
                    dw = np.median(r["plan_ms"][same]) - np.median(ref["plan_ms"][same])
                    dc = np.median(r["plan_cpu_ms"][same]) - np.median(ref["plan_cpu_ms"][same])
                    line += f"; mpc on the same calls: {dw:+.2f} ms wall, {dc:+.2f} ms CPU (target: within 1 ms)"
            else:
                line += " (target: median <= 6 ms)"
            print(line)
    if "mpc" in results:
        from followbench_planners.mpc.base import rda_config

        cfg = rda_config(make_planner("mpc", {}).obj.p, episodes[0][1])
        problems = results["mpc"]["problems"]
        print()
        if args.rda_src and args.rda_python:
            orig = original_timings(problems, cfg, args.rda_src, args.rda_python)
            for label in ("released", "forced4"):
                ts = 1e3 * np.array(orig[label]["times_s"])
                cs = 1e3 * np.array(orig[label]["cpu_s"])
                its = np.array(orig[label]["iterations"])
                print(
                    f"original RDA ({'early stop 0.2' if label == 'released' else '4 forced iterations'}), same "
                    f"problems: wall {np.median(ts):.1f} / {_q(ts, 95):.1f} ms, CPU {np.median(cs):.1f} / "
                    f"{_q(cs, 95):.1f} ms (median / p95), {np.mean(its):.2f} iterations per call (one process, "
                    f"cvxpy + ECOS; built in {orig['build_s']:.1f} s)"
                )
            ours = results["mpc"]["solve_cpu_ms"]
            theirs = 1e3 * np.array(orig["released"]["cpu_s"])
            print(
                f"ours, the solver alone on the same problems: CPU {np.median(ours):.2f} / {_q(ours, 95):.2f} ms: "
                f"{np.median(theirs) / np.median(ours):.1f}x faster (median CPU)"
            )
        else:
            print(
                f"original RDA (reference, 2-core machine, one process): ~{ORIGINAL_REF_MS[0]:.0f} ms median, "
                f"~{ORIGINAL_REF_MS[1]:.0f} ms for 4 forced iterations; paper 48.4 ms (i9-12900K). "
                "Give --rda-src and --rda-python to time it here."
            )
        if not args.no_ipopt:
            chk = ipopt_check(problems, args.ipopt_every, cfg, args.converged_iterations)
            print()
            print("reference check against IPOPT (OBCA), our cost relative to IPOPT's on the same problem")
            print(
                f"{'settings':18s} {'problems':>8s} {'median':>8s} {'p90':>8s} {'max':>8s} {'<= 2 %':>8s} "
                f"{'max violation':>14s}"
            )
            for label in ("planner settings", "converged"):
                c = chk[label]
                print(
                    f"{label:18s} {int(c['n']):8d} {c['median_pct']:7.2f}% {c['p90_pct']:7.2f}% {c['max_pct']:7.2f}% "
                    f"{100 * c['within_2pct']:7.1f}% {c['max_violation_mm']:11.2f} mm"
                )
                print(
                    f"{'':18s} IPOPT itself violates a constraint by > 1 mm on {int(c['n'] - c['n_feasible'])} "
                    f"(its largest: {c['max_ipopt_violation_mm']:.2f} mm); ours "
                    f"> 1 mm on {int(c['over_1mm'])}, of which {int(c['over_1mm_ipopt_too'])} where IPOPT's is too. "
                    f"On the {int(c['n_feasible'])} feasible ones: {100 * c['within_2pct_feasible']:.1f}% within "
                    f"2 %, our largest violation {c['max_violation_feasible_mm']:.2f} mm"
                )
            print(f"IPOPT median solve time {chk['ipopt']['median_ms']:.0f} ms per start")
            print()
            print_hand_built()
    print()
    print("box straight ahead, goal 2.4 m beyond it (closed loop, 60 steps): least clearance reached / planned")
    for penalty, certificate, reached, planned in box_ablation():
        got = "collision" if reached < 0 else f"{reached:.3f} m"
        print(f"  exact_penalty {penalty:6.0f}  penetration_certificate {certificate!s:5s}  {got:>10s}", end="")
        print(f"  {planned:7.3f} m")
    speed1 = machine_speed()
    print(f"machine at the end: numpy call {speed1[0]:.2f} us, Python loop {speed1[1]:.0f} ns; load average {_load()}")
    print(f"\ntotal {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
