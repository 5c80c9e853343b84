"""Simulator benchmarks: LiDAR, visibility, one full step, step cost vs crowd size, and
the same world in IR-SIM (run through its own venv, if present).

    python benchmarks/bench_simulator.py [--steps 300] [--irsim-python /work/irsim-venv/bin/python]
        [--parts sensing,step,crowd,scaling,astar,irsim]

Prints medians in ms. Nothing here is a pass/fail test; the targets (issue 3) are
LiDAR <= 0.1 ms, full step (30 ORCA humans, 10 polygons) <= 0.5 ms, >= 15x IR-SIM.
Also: a step while following (robot 1.5 m behind the target in a crowd, where the
robot constraint of the crowd model bites), the crowd step alone, and the A* worst case.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from _sim_worlds import bench_layout, bench_world, rect_vertices  # noqa: E402

from followbench.sim import geometry as geo  # noqa: E402
from followbench.sim.lidar import Lidar  # noqa: E402
from followbench.sim.simulator import ReferenceSimulator  # noqa: E402
from followbench.sim.visibility import visible_fractions  # noqa: E402
from followbench.sim.world import compile_world  # noqa: E402
from followbench.types import AgentSpec, CrowdSpec, PolygonObstacle, RobotState, WorldSpec  # noqa: E402

DEFAULT_IRSIM = "/work/irsim-venv/bin/python"


def median_ms(fn: Callable[[], object], n: int) -> float:
    for _ in range(min(50, n)):
        fn()
    ts = np.empty(n)
    for i in range(n):
        t0 = time.perf_counter()
        fn()
        ts[i] = time.perf_counter() - t0
    return float(np.median(ts) * 1e3)


def sensing_fixture(clear: bool = False) -> tuple:
    """Robot in the middle of the benchmark world with all 10 boxes (40 edges) and 31
    disks placed within 5 m of it (worst case for culling). The disks do not overlap each
    other; unless ``clear``, 4 of them overlap boxes (one lies inside a box), so that
    visibility splits 3 (box edge, person) pairs at their crossing points. With ``clear``
    the disks are kept 1 cm clear of the boxes (a valid world)."""
    world = bench_world(30)
    sw = compile_world(world)
    rng = np.random.default_rng(1)
    pts: list[np.ndarray] = []
    while len(pts) < 31:
        p = rng.uniform(6.0, 14.0, 2)
        if np.hypot(*(p - 10.0)) < 1.0 or (pts and np.hypot(*(np.array(pts) - p).T).min() < 0.65):
            continue
        if clear and (
            geo.point_segment_distances(p[None], sw.segments).min() < 0.31
            or geo.points_in_polygons(p[None], sw.segments, sw.segment_owner, sw.n_obstacles).any()
        ):
            continue
        pts.append(p)
    return world, sw, np.array(pts), np.full(31, 0.3)


def step_ms(n_humans: int, steps: int, model: str = "orca") -> float:
    sim = ReferenceSimulator()
    sim.reset(bench_world(n_humans, model=model), seed=0)
    for _ in range(10):
        sim.step(0.6, 0.1)
    return median_ms(lambda: sim.step(0.6, 0.1), steps)


def following_world(n_humans: int = 30, seed: int = 0) -> WorldSpec:
    """The benchmark plaza with the robot 1.5 m behind the target, which walks back and
    forth along y = 10 through a crowd: half the humans walk the same corridor (both
    directions, back and forth), the rest cross the plaza as in :func:`bench_world`. The
    robot is close to people at every step (the case where the robot constraint bites)."""
    lay = bench_layout(n_humans, seed)
    rng = np.random.default_rng(seed + 1)
    obstacles = tuple(PolygonObstacle(vertices=rect_vertices(*r), name=f"box{i}") for i, r in enumerate(lay["rects"]))
    ts, tg = lay["target"]
    pts: list[tuple[float, float]] = [ts, (2.0, 10.0)]
    humans = []
    n_corr = n_humans // 2
    for _ in range(100 * n_corr):  # the corridor holds about 40 people: stop trying when it is full
        if len(humans) >= n_corr:
            break
        s = (float(rng.uniform(4.5, 17.0)), float(rng.uniform(8.6, 11.4)))
        if min(np.hypot(s[0] - p[0], s[1] - p[1]) for p in pts) < 0.9:
            continue
        pts.append(s)
        g = (2.5 if len(humans) % 2 else 17.5, s[1])
        humans.append(AgentSpec(id=len(humans) + 1, start=s, waypoints=(g,), after_last="reverse", plan_path=False))
    for s, g in bench_layout(n_humans + 20, seed)["humans"]:
        if len(humans) >= n_humans:
            break
        if min(np.hypot(s[0] - p[0], s[1] - p[1]) for p in pts) < 0.9:
            continue
        pts.append(s)
        humans.append(AgentSpec(id=len(humans) + 1, start=s, waypoints=(g,), after_last="reverse", plan_path=False))
    target = AgentSpec(
        id=0, start=ts, waypoints=(tg,), v_pref_mps=1.0, yields_to_robot=False, plan_path=False, after_last="reverse"
    )
    return WorldSpec(
        bounds=lay["bounds"],
        obstacles=obstacles,
        robot_start=RobotState(x=2.0, y=10.0, theta=0.0),
        target=target,
        humans=tuple(humans),
        crowd=CrowdSpec(model="orca"),
    )


def follow_command(state: object, dist_m: float = 1.5) -> tuple[float, float]:
    """A plain pursuit controller on the ground truth: keep ``dist_m`` behind the target
    (the target's speed as feed-forward plus a proportional term on the gap)."""
    rb, tg = state.robot, state.target  # type: ignore[attr-defined]
    dx, dy = tg.x - rb.x, tg.y - rb.y
    err = (np.arctan2(dy, dx) - rb.theta + np.pi) % (2 * np.pi) - np.pi
    v = np.hypot(tg.vx, tg.vy) + 1.5 * (np.hypot(dx, dy) - dist_m)
    return float(np.clip(v, 0.0, 1.5) * max(np.cos(err), 0.0)), float(2.5 * err)


def following_step_ms(steps: int, n_humans: int = 30) -> tuple[float, float]:
    """Median step time (ms) while following the target 1.5 m behind through a crowd,
    and the median distance (m) from the robot to the nearest human (how close the crowd is)."""
    sim = ReferenceSimulator()
    res = sim.reset(following_world(n_humans), seed=0)
    ts = np.empty(steps)
    near = np.empty(steps)
    for i in range(steps + 20):
        v, w = follow_command(res.state)
        t0 = time.perf_counter()
        res = sim.step(v, w)
        dt = time.perf_counter() - t0
        if i >= 20:
            ts[i - 20] = dt
            st = res.state
            near[i - 20] = np.hypot(*(st.humans.positions - (st.robot.x, st.robot.y)).T).min()
    return float(np.median(ts) * 1e3), float(np.median(near))


def crowd_step_ms(steps: int, world: WorldSpec | None = None, follow: bool = False) -> float:
    """Median time (ms) of the crowd model's step alone (ORCA, robot constraint included),
    measured inside a running simulation of the benchmark (or following) world."""
    sim = ReferenceSimulator()
    res = sim.reset(world if world is not None else bench_world(30), seed=0)
    crowd = sim._crowd  # noqa: SLF001 - benchmark instrumentation
    inner = crowd.step
    ts: list[float] = []

    def timed(*a: object) -> object:
        t0 = time.perf_counter()
        out = inner(*a)
        ts.append(time.perf_counter() - t0)
        return out

    crowd.step = timed  # type: ignore[method-assign]
    for _ in range(steps + 20):
        res = sim.step(*(follow_command(res.state) if follow else (0.6, 0.1)))
    return float(np.median(ts[20:]) * 1e3)


def astar_worst_ms(repeats: int = 15) -> dict[str, float]:
    """A* on a 400 x 400 grid (40 x 40 m at 0.1 m) from one side of a 30 m wall to the
    other (the target: median < 50 ms uncached). Medians (ms) over ``repeats`` of:

    * ``first``: the first query on a new grid: route cache cleared and every per-grid
      precomputation built inside the timing (move table, component labels, the scipy
      graph of the Dijkstra fallback and its per-shape index arrays); not ``build_grid``;
    * ``uncached``: route cache cleared, per-grid precomputations kept;
    * ``cached``: the same query again (route cache);

    ``process_first``: the very first query of this process, once (it also imports
    scipy.sparse.csgraph); ``points``: the route length in points."""
    from followbench.sim import routes

    world = WorldSpec(
        bounds=(0.0, 0.0, 40.0, 40.0),
        obstacles=(PolygonObstacle(vertices=((5.0, 19.8), (35.0, 19.8), (35.0, 20.2), (5.0, 20.2)), name="wall"),),
        robot_start=RobotState(x=1.0, y=1.0, theta=0.0),
        target=AgentSpec(id=0, start=(1.0, 1.0), waypoints=((20.0, 39.0),)),
        humans=(),
    )
    built = routes.build_grid(world)

    def new_grid() -> routes.Grid:
        return routes.Grid(
            origin=built.origin,
            resolution=built.resolution,
            shape=built.shape,
            occupied=built.occupied,
            inflated=built.inflated,
        )

    def clear() -> None:
        getattr(routes, "_ROUTE_CACHE", {}).clear()
        getattr(routes, "_GRAPH_STRUCTURES", {}).clear()

    a, b = (20.0, 10.0), (20.0, 30.0)
    clear()
    t0 = time.perf_counter()
    path = routes.astar(new_grid(), a, b)
    process_first = time.perf_counter() - t0
    grid = new_grid()
    routes.astar(grid, a, b)
    times: dict[str, list[float]] = {"first": [], "uncached": [], "cached": []}
    for _ in range(repeats):  # interleaved, so that load on the machine hits all three alike
        clear()
        g = new_grid()
        t0 = time.perf_counter()
        routes.astar(g, a, b)
        times["first"].append(time.perf_counter() - t0)
        getattr(routes, "_ROUTE_CACHE", {}).clear()
        t0 = time.perf_counter()
        path = routes.astar(grid, a, b)
        times["uncached"].append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        routes.astar(grid, a, b)
        times["cached"].append(time.perf_counter() - t0)
    out = {k: float(np.median(v) * 1e3) for k, v in times.items()}
    return {**out, "process_first": process_first * 1e3, "points": float(path.shape[0])}


def irsim_ms(python: str, n_humans: int, steps: int, quiet: bool = False) -> float | None:
    if not os.path.exists(python):
        print(
            f"IR-SIM: skipped ({python} not found; create it with `python3 -m venv /work/irsim-venv && "
            "/work/irsim-venv/bin/pip install ir-sim pyrvo`)"
        )
        return None
    with tempfile.NamedTemporaryFile("w", suffix=".json", delete=False) as fh:
        json.dump(bench_layout(n_humans), fh)
    try:
        out = subprocess.run(
            [python, str(HERE / "_irsim_bench.py"), fh.name, str(steps)],
            capture_output=True,
            text=True,
            timeout=900,
            check=False,
        )
    finally:
        os.unlink(fh.name)
    lines = [ln for ln in out.stdout.splitlines() if ln.startswith("{")]
    if out.returncode != 0 or not lines:
        print(f"IR-SIM: failed (exit {out.returncode}): {out.stderr.strip().splitlines()[-1:]}")
        return None
    res = json.loads(lines[-1])
    if not quiet:
        print(
            f"IR-SIM {res['irsim']}: {res['median_ms']:.3f} ms per env.step() ({n_humans} ORCA humans + target, "
            "10 polygons, 200-beam lidar)"
        )
    return float(res["median_ms"])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--irsim-python", default=DEFAULT_IRSIM)
    ap.add_argument("--no-irsim", action="store_true")
    ap.add_argument("--rounds", type=int, default=3, help="alternating ours / IR-SIM rounds for the ratio")
    ap.add_argument(
        "--parts",
        default="sensing,step,crowd,scaling,astar,irsim",
        help="comma-separated parts to run (default all): sensing (LiDAR, visibility), step (full step, "
        "following, constant-velocity crowd), crowd (crowd step alone), scaling (step vs humans), astar, irsim",
    )
    args = ap.parse_args()
    n = args.steps
    parts = set(args.parts.split(","))
    unknown = parts - {"sensing", "step", "crowd", "scaling", "astar", "irsim"}
    if unknown:
        ap.error(f"unknown --parts: {', '.join(sorted(unknown))}")
    if "sensing" in parts:
        sensing_lines(n)
    if "step" in parts:
        full = step_ms(30, n)
        print(f"full step (30 ORCA humans + target, 10 polygons, lidar, visibility, collisions): {full:.4f} ms")
        fol, near = following_step_ms(max(n, 300))
        print(
            f"step while following (robot 1.5 m behind the target in a crowd of 30, ORCA; nearest human "
            f"median {near:.2f} m): {fol:.4f} ms"
        )
        print(f"full step, constant-velocity crowd (simulator cost without ORCA): {step_ms(30, n, 'cv'):.4f} ms")
    if "crowd" in parts:
        print(f"crowd step alone (30 ORCA humans + target, robot constraint): {crowd_step_ms(n):.4f} ms")
        print(f"crowd step alone, following situation: {crowd_step_ms(max(n, 300), following_world(30), True):.4f} ms")
    if "scaling" in parts:
        print("step cost vs humans (ORCA):")
        for h in (10, 30, 50, 100):
            print(f"  {h:4d} humans: {step_ms(h, n):.4f} ms")
    if "astar" in parts:
        a = astar_worst_ms()
        print(
            f"A* worst case (400 x 400 grid, around a 30 m wall, {a['points']:.0f} points; target < 50 ms "
            f"uncached): first query on a new grid (per-grid precomputation included) {a['first']:.1f} ms, "
            f"uncached query {a['uncached']:.1f} ms; same query again (route cache): {a['cached']:.2f} ms; "
            f"first query of the process (imports scipy.sparse.csgraph) {a['process_first']:.1f} ms"
        )
    if "irsim" in parts and not args.no_irsim:
        irsim_ratio(args, n)


def sensing_lines(n: int) -> None:
    """The LiDAR and visibility benchmarks (medians of ``10 n`` calls)."""
    world, sw, people, radii = sensing_fixture()
    lidar = Lidar(world.lidar)
    pose = (10.0, 10.0, 0.3)
    print(
        f"lidar scan (200 beams, {sw.segments.shape[0]} edges, 31 disks, all within range): "
        f"{median_ms(lambda: lidar.scan(pose, sw, people, radii), 10 * n):.4f} ms"
    )
    print(
        f"visibility (31 people, {sw.segments.shape[0]} edges; 4 people overlap boxes: 3 pairs split exactly): "
        f"{median_ms(lambda: visible_fractions(pose[:2], pose[2], people, radii, sw, world.visibility), 10 * n):.4f} ms"
    )
    _, sw_c, people_c, radii_c = sensing_fixture(clear=True)
    vis_spec = world.visibility
    vis_clear = median_ms(lambda: visible_fractions(pose[:2], pose[2], people_c, radii_c, sw_c, vis_spec), 10 * n)
    print(f"visibility (31 people clear of the boxes, {sw_c.segments.shape[0]} edges): {vis_clear:.4f} ms")


def irsim_ratio(args: argparse.Namespace, n: int) -> None:
    """Ours and IR-SIM alternately, ``--rounds`` times (a noise burst of the host hits one
    round, not one side), the median of each side over the rounds."""
    mine, theirs_r = [], []
    for r in range(args.rounds):
        mine.append(step_ms(30, n))
        t = irsim_ms(args.irsim_python, 30, max(100, n // 2), quiet=r > 0)
        if t is None:
            break
        theirs_r.append(t)
    if theirs_r:
        a, b = float(np.median(mine)), float(np.median(theirs_r))
        print(
            f"ours {a:.3f} ms vs IR-SIM {b:.3f} ms: {b / a:.1f} x (target >= 15 x; medians of {len(theirs_r)} "
            f"alternating rounds; ours {', '.join(f'{x:.3f}' for x in mine)}; IR-SIM "
            f"{', '.join(f'{x:.2f}' for x in theirs_r)})"
        )


if __name__ == "__main__":
    main()
