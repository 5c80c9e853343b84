"""Crowd-model and A* timings: median per-step time (ms) at 10/30/50/100 agents, 10 polygons.

Run: ``python benchmarks/bench_crowd.py`` (add ``--steps N`` for more samples). Prints one
row per (model, agents): ORCA with the numpy and rvo2 engines (robot present, humans react
to it), SFM, and pyrvo alone (its set/step/get calls from Python, the reference figure);
then A* on a 300 x 300 grid (30 x 30 m at 0.1 m).
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from followbench.sim.crowd import make_crowd_model
from followbench.sim.routes import astar, build_grid
from followbench.types import AgentSpec, PolygonObstacle, RobotState, WorldSpec

DT = 0.1


def _world_polys(rng: np.random.Generator, n: int = 10, size: float = 30.0) -> list[np.ndarray]:
    polys = []
    for k in range(n):
        cx, cy = (k % 5 + 0.5) * size / 5, (k // 5 + 0.5) * size / 2 + rng.uniform(-3, 3)
        w, h = rng.uniform(0.6, 2.0, 2)
        polys.append(
            np.array(
                [[cx - w / 2, cy - h / 2], [cx + w / 2, cy - h / 2], [cx + w / 2, cy + h / 2], [cx - w / 2, cy + h / 2]]
            )
        )
    return polys


def _segments(polys: list[np.ndarray]) -> np.ndarray:
    return np.concatenate([np.stack([p, np.roll(p, -1, axis=0)], axis=1) for p in polys])


def _start(rng: np.random.Generator, n: int, polys: list[np.ndarray], size: float = 30.0) -> np.ndarray:
    pts: list[np.ndarray] = []
    while len(pts) < n:
        c = rng.uniform(1, size - 1, 2)
        if all(np.hypot(*(c - q)) > 0.8 for q in pts) and all(
            not (p[:, 0].min() - 0.5 < c[0] < p[:, 0].max() + 0.5 and p[:, 1].min() - 0.5 < c[1] < p[:, 1].max() + 0.5)
            for p in polys
        ):
            pts.append(c)
    return np.array(pts)


def bench_model(name: str, params: dict, n: int, steps: int, seed: int = 0) -> float:
    rng = np.random.default_rng(seed)
    polys = _world_polys(rng)
    pos = _start(rng, n, polys)
    goal = rng.uniform(1, 29, (n, 2))
    agents = [
        AgentSpec(id=i, start=tuple(p), waypoints=(tuple(g),))
        for i, (p, g) in enumerate(zip(pos.tolist(), goal.tolist(), strict=True))
    ]
    m = make_crowd_model(name)
    m.reset(agents, _segments(polys), np.zeros((0, 3)), params, DT, rng)
    vel = np.zeros_like(pos)
    reacts = np.ones(n, dtype=bool)
    times = []
    for k in range(steps):
        d = goal - pos
        pref = 1.5 * d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-9)
        robot = np.array([15.0 + 5 * math.cos(0.05 * k), 15.0 + 5 * math.sin(0.05 * k), 0.0, 0.0, 0.445])
        t = time.perf_counter()
        vel = m.step(pos, vel, pref, robot, reacts)
        times.append(time.perf_counter() - t)
        pos = pos + vel * DT
    return 1e3 * float(np.median(times[5:]))


def bench_pyrvo(n: int, steps: int, seed: int = 0) -> float:
    import pyrvo

    rng = np.random.default_rng(seed)
    polys = _world_polys(rng)
    pos = _start(rng, n, polys)
    goal = rng.uniform(1, 29, (n, 2))
    sim = pyrvo.RVOSimulator()
    sim.set_time_step(DT)
    for p in pos.tolist():
        sim.add_agent(tuple(p), 10.0, 10, 5.0, 2.0, 0.55, 1.5, (0.0, 0.0))
    for poly in polys:
        sim.add_obstacle([tuple(x) for x in poly.tolist()])
    sim.process_obstacles()
    times = []
    vel = np.zeros_like(pos)
    for _ in range(steps):
        d = goal - pos
        pref = 1.5 * d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-9)
        t = time.perf_counter()
        for i, (p, v, w) in enumerate(zip(pos.tolist(), vel.tolist(), pref.tolist(), strict=True)):
            sim.set_agent_position(i, p)
            sim.set_agent_velocity(i, v)
            sim.set_agent_pref_velocity(i, w)
        sim.do_step()
        vel = np.array([sim.get_agent_velocity(i).to_tuple() for i in range(n)])
        times.append(time.perf_counter() - t)
        pos = pos + vel * DT
    return 1e3 * float(np.median(times[5:]))


def bench_astar(repeats: int = 5) -> tuple[float, float]:
    rng = np.random.default_rng(0)
    polys = _world_polys(rng)
    world = WorldSpec(
        bounds=(0.0, 0.0, 30.0, 30.0),
        obstacles=tuple(PolygonObstacle(vertices=tuple(map(tuple, p.tolist()))) for p in polys),
        robot_start=RobotState(x=0.5, y=0.5, theta=0.0),
        target=AgentSpec(id=0, start=(0.5, 0.5), waypoints=((29.5, 29.5),)),
        humans=(),
        grid_resolution_m=0.1,
        route_inflation_m=0.8,
    )
    t = time.perf_counter()
    grid = build_grid(world)
    t_grid = 1e3 * (time.perf_counter() - t)
    times = []
    for _ in range(repeats):
        a, b = rng.uniform(0.5, 29.5, 2), rng.uniform(0.5, 29.5, 2)
        t = time.perf_counter()
        astar(grid, a, b)
        times.append(time.perf_counter() - t)
    t = time.perf_counter()
    astar(grid, (0.5, 0.5), (29.5, 29.5))
    corner = 1e3 * (time.perf_counter() - t)
    print(
        f"grid 300x300 build: {t_grid:.1f} ms; A* random pairs median {1e3 * np.median(times):.1f} ms, "
        f"corner to corner {corner:.1f} ms"
    )
    return t_grid, corner


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--steps", type=int, default=200)
    args = ap.parse_args()
    print(f"{'model':<14}" + "".join(f"{n:>10d}" for n in (10, 30, 50, 100)) + "   (median ms per step)")
    rows = [
        ("orca/numpy", lambda n: bench_model("orca", {"engine": "numpy"}, n, args.steps)),
        ("orca/rvo2", lambda n: bench_model("orca", {"engine": "rvo2"}, n, args.steps)),
        ("pyrvo alone", lambda n: bench_pyrvo(n, args.steps)),
        ("sfm", lambda n: bench_model("sfm", {}, n, args.steps)),
        ("cv", lambda n: bench_model("cv", {}, n, args.steps)),
    ]
    for label, fn in rows:
        try:
            print(f"{label:<14}" + "".join(f"{fn(n):>10.3f}" for n in (10, 30, 50, 100)))
        except ImportError as err:  # pyrvo missing
            print(f"{label:<14} skipped ({err})")
    bench_astar()


if __name__ == "__main__":
    main()
