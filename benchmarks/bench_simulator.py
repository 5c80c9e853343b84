"""Simulator benchmarks: LiDAR, visibility, one full step, step cost vs crowd size, and
the same world in IR-SIM (run through its own venv, if present).

    python benchmarks/bench_simulator.py [--steps 300] [--irsim-python /work/irsim-venv/bin/python]

Prints medians in ms. Nothing here is a pass/fail test; the targets (issue 3) are
LiDAR <= 0.1 ms, full step (30 ORCA humans, 10 polygons) <= 0.5 ms, >= 15x IR-SIM.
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

from _sim_worlds import bench_layout, bench_world  # noqa: E402

from followbench.sim.lidar import Lidar  # noqa: E402
from followbench.sim.simulator import ReferenceSimulator  # noqa: E402
from followbench.sim.visibility import visible_fractions  # noqa: E402
from followbench.sim.world import compile_world  # noqa: E402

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


def sensing_fixture() -> tuple:
    """Robot in the middle of the benchmark world with all 10 boxes (40 edges) and 31
    disks placed within 5 m of it (worst case for culling)."""
    world = bench_world(30)
    sw = compile_world(world)
    rng = np.random.default_rng(1)
    pts: list[np.ndarray] = []
    while len(pts) < 31:
        p = rng.uniform(6.0, 14.0, 2)
        if np.hypot(*(p - 10.0)) < 1.0 or (pts and np.hypot(*(np.array(pts) - p).T).min() < 0.65):
            continue
        pts.append(p)
    return world, sw, np.array(pts), np.full(31, 0.3)


def step_ms(n_humans: int, steps: int, model: str = "orca") -> float:
    sim = ReferenceSimulator()
    sim.reset(bench_world(n_humans, model=model), seed=0)
    for _ in range(10):
        sim.step(0.6, 0.1)
    return median_ms(lambda: sim.step(0.6, 0.1), steps)


def irsim_ms(python: str, n_humans: int, steps: int) -> float | None:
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
    args = ap.parse_args()
    n = args.steps

    world, sw, people, radii = sensing_fixture()
    lidar = Lidar(world.lidar)
    pose = (10.0, 10.0, 0.3)
    print(
        f"lidar scan (200 beams, {sw.segments.shape[0]} edges, 31 disks, all within range): "
        f"{median_ms(lambda: lidar.scan(pose, sw, people, radii), 10 * n):.4f} ms"
    )
    print(
        f"visibility (31 people, {sw.segments.shape[0]} edges): "
        f"{median_ms(lambda: visible_fractions(pose[:2], pose[2], people, radii, sw, world.visibility), 10 * n):.4f} ms"
    )
    ours = step_ms(30, n)
    print(f"full step (30 ORCA humans + target, 10 polygons, lidar, visibility, collisions): {ours:.4f} ms")
    print(f"full step, constant-velocity crowd (simulator cost without ORCA): {step_ms(30, n, 'cv'):.4f} ms")
    print("step cost vs humans (ORCA):")
    for h in (10, 30, 50, 100):
        print(f"  {h:4d} humans: {step_ms(h, n):.4f} ms")
    if not args.no_irsim:
        theirs = irsim_ms(args.irsim_python, 30, max(100, n // 2))
        if theirs is not None:
            print(f"ours {ours:.3f} ms vs IR-SIM {theirs:.3f} ms: {theirs / ours:.1f} x")


if __name__ == "__main__":
    main()
