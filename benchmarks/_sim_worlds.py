"""Benchmark worlds for the simulator benchmarks (shared by bench_simulator.py and its
IR-SIM twin): 10 rectangles and N humans walking across a 20 x 20 m plaza."""

from __future__ import annotations

import math

import numpy as np

from followbench.types import AgentSpec, CrowdSpec, PolygonObstacle, RobotState, WorldSpec


def bench_layout(n_humans: int, seed: int = 0) -> dict:
    """Plain-data layout (so the IR-SIM script can use it without followbench): obstacles
    as rectangles (cx, cy, w, h, angle), humans as (start, goal), robot and target."""
    rng = np.random.default_rng(seed)
    rects = []
    grid = [(x, y) for x in (4.0, 8.0, 12.0, 16.0) for y in (4.0, 16.0)] + [(10.0, 7.0), (10.0, 13.0)]
    for cx, cy in grid[:10]:
        rects.append(
            (
                cx + rng.uniform(-0.5, 0.5),
                cy + rng.uniform(-0.5, 0.5),
                rng.uniform(0.8, 1.6),
                rng.uniform(0.8, 1.6),
                rng.uniform(-0.4, 0.4),
            )
        )
    humans = []
    while len(humans) < n_humans:
        a = rng.uniform(0, 2 * math.pi)
        rad = rng.uniform(3.0, 9.0)
        s = (10.0 + rad * math.cos(a), 10.0 + rad * math.sin(a))
        g = (20.0 - s[0], 20.0 - s[1])
        ok = all(math.hypot(s[0] - h[0][0], s[1] - h[0][1]) > 0.8 for h in humans)
        ok &= all(abs(s[0] - r[0]) > 1.6 or abs(s[1] - r[1]) > 1.6 for r in rects)
        ok &= math.hypot(s[0] - 2.0, s[1] - 10.0) > 1.5 and math.hypot(s[0] - 3.5, s[1] - 10.0) > 1.2
        if ok:
            humans.append((s, g))
    return {
        "rects": rects,
        "humans": humans,
        "robot": (2.0, 10.0, 0.0),
        "target": ((3.5, 10.0), (18.5, 10.0)),
        "bounds": (0.0, 0.0, 20.0, 20.0),
    }


def rect_vertices(cx: float, cy: float, w: float, h: float, ang: float) -> tuple[tuple[float, float], ...]:
    c, s = math.cos(ang), math.sin(ang)
    pts = [(-w / 2, -h / 2), (w / 2, -h / 2), (w / 2, h / 2), (-w / 2, h / 2)]
    return tuple((cx + c * x - s * y, cy + s * x + c * y) for x, y in pts)


def bench_world(n_humans: int, model: str = "orca", seed: int = 0) -> WorldSpec:
    lay = bench_layout(n_humans, seed)
    obstacles = tuple(PolygonObstacle(vertices=rect_vertices(*r), name=f"box{i}") for i, r in enumerate(lay["rects"]))
    humans = tuple(
        AgentSpec(id=i + 1, start=s, waypoints=(g,), after_last="reverse", plan_path=False)
        for i, (s, g) in enumerate(lay["humans"])
    )
    ts, tg = lay["target"]
    target = AgentSpec(id=0, start=ts, waypoints=(tg,), yields_to_robot=False, plan_path=False)
    x, y, th = lay["robot"]
    return WorldSpec(
        bounds=lay["bounds"],
        obstacles=obstacles,
        robot_start=RobotState(x=x, y=y, theta=th),
        target=target,
        humans=humans,
        crowd=CrowdSpec(model=model),
    )
