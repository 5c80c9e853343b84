"""IR-SIM twin of the simulator benchmark world; run with IR-SIM's own interpreter:

    /work/irsim-venv/bin/python benchmarks/_irsim_bench.py layout.json STEPS

``layout.json`` is :func:`_sim_worlds.bench_layout` as JSON (plain data, no followbench
import here). Prints one JSON line: {"median_ms": ..., "steps": ..., "irsim": version}.
The world: the same 10 rotated rectangles, the same people (30 humans + the target) as
omni disks r = 0.3 m with IR-SIM's ORCA group behaviour (pyrvo), and a diff-drive
0.70 x 0.55 m robot with a 200-beam, 360 deg, 5 m lidar2d, driven at a constant command.
"""

from __future__ import annotations

import json
import math
import os
import sys
import tempfile
import time

import matplotlib

matplotlib.use("Agg")


def rect(cx: float, cy: float, w: float, h: float, a: float) -> list[list[float]]:
    c, s = math.cos(a), math.sin(a)
    pts = [(-w / 2, -h / 2), (w / 2, -h / 2), (w / 2, h / 2), (-w / 2, h / 2)]
    return [[cx + c * x - s * y, cy + s * x + c * y] for x, y in pts]


def yaml_text(lay: dict) -> str:
    x0, y0, x1, y1 = lay["bounds"]
    rx, ry, rth = lay["robot"]
    people = [lay["target"]] + [tuple(h) for h in lay["humans"]]
    states = [[float(s[0]), float(s[1]), 0.0] for s, _ in people]
    goals = [[float(g[0]), float(g[1]), 0.0] for _, g in people]
    lines = [
        "world:",
        f"  height: {y1 - y0}",
        f"  width: {x1 - x0}",
        "  step_time: 0.1",
        "  sample_time: 0.1",
        "  offset: [0, 0]",
        "  collision_mode: 'unobstructed_obstacles'",
        "  control_mode: 'auto'",
        "robot:",
        "  - kinematics: {name: 'diff'}",
        "    shape: {name: 'rectangle', length: 0.7, width: 0.55}",
        f"    state: [{rx}, {ry}, {rth}]",
        "    goal: [19, 19, 0]",
        "    vel_min: [-1.5, -3.14]",
        "    vel_max: [1.5, 3.14]",
        "    acce: [2.0, 3.14]",
        "    sensors:",
        "      - type: 'lidar2d'",
        "        range_min: 0",
        "        range_max: 5",
        "        angle_range: 6.283185307179586",
        "        number: 200",
        "        noise: False",
        "obstacle:",
        f"  - number: {len(people)}",
        "    distribution: {name: 'manual'}",
        "    kinematics: {name: 'omni'}",
        "    shape: {name: 'circle', radius: 0.3}",
        "    group_behavior: {name: 'orca'}",
        "    vel_max: [1.5, 1.5]",
        "    vel_min: [-1.5, -1.5]",
        f"    state: {json.dumps(states)}",
        f"    goal: {json.dumps(goals)}",
    ]
    for r in lay["rects"]:
        lines += ["  - shape: {name: 'polygon', vertices: " + json.dumps(rect(*r)) + "}", "    state: [0, 0, 0]"]
    return "\n".join(lines) + "\n"


def main() -> None:
    with open(sys.argv[1]) as fh:
        lay = json.load(fh)
    steps = int(sys.argv[2]) if len(sys.argv) > 2 else 200
    import irsim
    import numpy as np

    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "bench_world.yaml")
        with open(path, "w") as fh:
            fh.write(yaml_text(lay))
        cwd = os.getcwd()
        os.chdir(tmp)  # IR-SIM may write logs next to the script
        try:
            env = irsim.make(path, display=False, save_ani=False)
        except TypeError:
            env = irsim.make(path)
        cmd = np.array([[0.6], [0.1]])
        for _ in range(10):
            env.step(cmd)
        times = []
        for _ in range(steps):
            t0 = time.perf_counter()
            env.step(cmd)
            times.append(time.perf_counter() - t0)
        os.chdir(cwd)
    times.sort()
    print(
        json.dumps(
            {"median_ms": 1e3 * times[len(times) // 2], "steps": steps, "irsim": getattr(irsim, "__version__", "?")}
        )
    )


if __name__ == "__main__":
    main()
