"""Median per-call timings of the built-in planners, beside the paper's numbers.

Scene: a 6 m wide corridor (walls at y = +-3), the target walking ahead 1.5 m in front of
the robot, 20 humans in view walking around it, an exact 200-beam 5 m LiDAR scan (walls and
people's disks). Each planner runs ``--steps`` consecutive observations (so its tracks are
warm); we report the median of ``plan()`` (everything), of the shared perception +
prediction alone (people removed, DBSCAN + rectangles, target and 20 human CVKF
updates and 2 s predictions) and, inside the same plan() calls, of each planner's perception
and of its control law.

    python benchmarks/bench_planners.py [--steps 300] [--humans 20] [--rounds 5]

Paper (i9-12900K, released code): SFM 0.1 ms, DWA 3.3 ms, DWA w/ Traj. 11.5 ms.
Targets (2-core CI machine): SFM <= 0.05 ms, DWA <= 0.5 ms, DWA w/ Traj. <= 1.5 ms,
shared perception + prediction <= 0.3 ms.
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

import numpy as np

from followbench.types import (
    FollowConfig,
    LidarScan,
    LidarSpec,
    Observation,
    People,
    Person,
    PlannerContext,
    RobotSpec,
    RobotState,
    VisibilitySpec,
    readonly,
)
from followbench_planners.common.base import FollowingPlanner
from followbench_planners.reactive.dwa import DWAPlanner
from followbench_planners.reactive.dwa_traj import DWATrajPlanner
from followbench_planners.reactive.sfm import SFMPlanner

PAPER_MS = {"sfm": 0.1, "dwa": 3.3, "dwa-traj": 11.5}
TARGET_MS = {"sfm": 0.05, "dwa": 0.5, "dwa-traj": 1.5, "perception": 0.3}


def raycast(
    robot: RobotState, spec: LidarSpec, walls_y: tuple[float, ...], discs: np.ndarray, walls_x: tuple[float, ...] = ()
) -> LidarScan:
    a = np.asarray(spec.angles()) + robot.theta
    d = np.column_stack((np.cos(a), np.sin(a)))
    r = np.full(a.shape, spec.range_max_m)
    for wy in walls_y:
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (wy - robot.y) / d[:, 1]
        r = np.where((t > 0) & (t < r), t, r)
    for wx in walls_x:
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (wx - robot.x) / d[:, 0]
        r = np.where((t > 0) & (t < r), t, r)
    o = np.array([robot.x, robot.y])
    for cx, cy, rad in discs:
        m = o - (cx, cy)
        b = d @ m
        c = m @ m - rad * rad
        disc = b * b - c
        t = -b - np.sqrt(np.maximum(disc, 0.0))
        r = np.where((disc >= 0) & (t > 0) & (t < r), t, r)
    return LidarScan(angles=spec.angles(), ranges=readonly(r), range_max_m=spec.range_max_m)


def episode(steps: int, n_humans: int, seed: int = 0) -> list[Observation]:
    rng = np.random.default_rng(seed)
    spec = LidarSpec()
    ang = rng.uniform(-math.pi, math.pi, n_humans)
    rad = rng.uniform(1.2, 4.5, n_humans)
    hp0 = np.column_stack((rad * np.cos(ang), np.clip(rad * np.sin(ang), -2.5, 2.5)))
    hv = rng.normal(0.0, 0.6, (n_humans, 2))
    out = []
    for k in range(steps):
        t = 0.1 * k
        robot = RobotState(x=1.0 * t, y=0.0, theta=0.0, v=1.0, w=0.0)
        tgt = Person(id=0, x=1.0 * t + 1.5, y=0.0, vx=1.0, vy=0.0)
        # humans oscillate around their spots (stay in view), moving with the robot
        hp = hp0 + np.array([1.0 * t, 0.0]) + 0.5 * np.sin(0.3 * k + np.arange(n_humans))[:, None] * hv
        vel = hv * 0.15 * np.cos(0.3 * k + np.arange(n_humans))[:, None] + np.array([1.0, 0.0])
        humans = People(
            ids=readonly(np.arange(1, n_humans + 1), np.int64),
            positions=readonly(hp),
            velocities=readonly(vel),
            radii=readonly(np.full(n_humans, 0.3)),
        )
        discs = np.concatenate([np.column_stack((hp, np.full(n_humans, 0.3))), [[tgt.x, tgt.y, 0.3]]])
        scan = raycast(robot, spec, (3.0, -3.0), discs)
        out.append(
            Observation(
                step=k, t_s=t, dt_s=0.1, robot=robot, scan=scan, target=tgt, humans=humans, follow=FollowConfig()
            )
        )
    return out


def corner_episode(steps: int) -> list[Observation]:
    """The cluttered room's back-following start: the robot 1.5 m behind the target, facing the
    diagonal, in the corner of two walls (x = 0.1, y = 0.1); every scan is one L-shaped cluster that
    ``split_clusters`` cuts into the two walls."""
    spec = LidarSpec()
    out = []
    for k in range(steps):
        t = 0.1 * k
        s = 1.44 + 0.02 * math.sin(0.2 * k)  # the robot sways a little, so the scans differ
        robot = RobotState(x=s, y=s, theta=0.25 * math.pi, v=0.2, w=0.0)
        tgt = Person(id=0, x=s + 1.06, y=s + 1.06, vx=0.7, vy=0.7)
        scan = raycast(robot, spec, (0.1,), np.array([[tgt.x, tgt.y, 0.3]]), walls_x=(0.1,))
        out.append(
            Observation(
                step=k,
                t_s=t,
                dt_s=0.1,
                robot=robot,
                scan=scan,
                target=tgt,
                humans=People.empty(),
                follow=FollowConfig(),
            )
        )
    return out


def context() -> PlannerContext:
    return PlannerContext(robot=RobotSpec(), lidar=LidarSpec(), visibility=VisibilitySpec(), follow=FollowConfig())


WARMUP = 10  # first calls of each round (fresh planner) not counted


def call_times(fn, obs: list[Observation]) -> list[float]:  # type: ignore[no-untyped-def]
    """Seconds of each ``fn(o)`` over the episode, after the warm-up calls."""
    ts = []
    for o in obs:
        t0 = time.perf_counter()
        fn(o)
        ts.append(time.perf_counter() - t0)
    return ts[WARMUP:]


def summary(rounds: list[list[float]]) -> tuple[float, float, float]:
    """(median of all calls, lowest and highest round median), ms."""
    meds = [statistics.median(r) for r in rounds]
    return 1e3 * statistics.median([t for r in rounds for t in r]), 1e3 * min(meds), 1e3 * max(meds)


def fmt(s: tuple[float, float, float]) -> str:
    return f"{s[0]:6.3f} [{s[1]:.3f}-{s[2]:.3f}]"


class _PerceptionOnly(FollowingPlanner):
    """The shared modules with everything on: clusters and human tracks + predictions."""

    uses_clusters = True
    uses_human_tracks = True
    params = SFMPlanner.params


def timed_plan(cls: type[FollowingPlanner], obs: list[Observation]) -> tuple[list[float], ...]:
    """Per-call times of plan(), and of its perceive() and control() parts timed inside the same calls."""
    planner = cls()
    planner.reset(context(), np.random.default_rng(0))
    parts: dict[str, list[float]] = {"perceive": [], "control": []}
    for part in parts:
        inner = getattr(planner, part)

        def timed(*a, _inner=inner, _out=parts[part]):  # type: ignore[no-untyped-def]
            t0 = time.perf_counter()
            r = _inner(*a)
            _out.append(time.perf_counter() - t0)
            return r

        setattr(planner, part, timed)
    total = call_times(planner.plan, obs)
    return total, parts["perceive"][WARMUP:], parts["control"][WARMUP:]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--humans", type=int, default=20)
    ap.add_argument("--rounds", type=int, default=5, help="fresh planners per figure (default 5)")
    args = ap.parse_args()
    obs = episode(args.steps, args.humans)
    print(
        f"{args.steps} steps, {args.humans} humans in view, "
        f"{int(np.mean([np.sum(o.scan.ranges < 5.0) for o in obs]))} scan returns on average"
    )

    rounds: list[list[float]] = []
    for _ in range(args.rounds):
        per = _PerceptionOnly()
        per.reset(context(), np.random.default_rng(0))
        rounds.append(call_times(per.perceive, obs))
    print(
        f"{'shared perception + prediction':31s} {fmt(summary(rounds))} ms   (target <= {TARGET_MS['perception']} ms)"
    )
    corner = corner_episode(args.steps)
    for label, scene, split in (
        ("  same, split_clusters=false", obs, False),
        ("  room corner (split each step)", corner, True),
        ("  room corner, split off", corner, False),
    ):
        rounds = []
        for _ in range(args.rounds):
            per = _PerceptionOnly(split_clusters=split)
            per.reset(context(), np.random.default_rng(0))
            rounds.append(call_times(per.perceive, scene))
        print(f"{label:31s} {fmt(summary(rounds))} ms")
    print(
        f"\n{'planner':9s} {'plan() ms':>20s} {'perceive ms':>20s} {'control ms':>20s} "
        f"{'target ms':>10s} {'paper ms':>9s}"
    )
    for cls in (SFMPlanner, DWAPlanner, DWATrajPlanner):
        runs = [timed_plan(cls, obs) for _ in range(args.rounds)]
        total, perc, ctrl = (summary([r[k] for r in runs]) for k in range(3))
        print(
            f"{cls.name:9s} {fmt(total):>20s} {fmt(perc):>20s} {fmt(ctrl):>20s} {TARGET_MS[cls.name]:10.2f} "
            f"{PAPER_MS[cls.name]:9.1f}"
        )
    print(
        "\nmedian of every call over all rounds [lowest - highest round median]; perceive / control: the shared "
        "modules / the planner's own law,\ntimed inside the same plan() calls; the SFM target applies to its "
        "control law (the paper's SFM time excludes DBSCAN),\nthe DWA targets to plan(); paper numbers: i9-12900K, "
        "released code"
    )


if __name__ == "__main__":
    main()
