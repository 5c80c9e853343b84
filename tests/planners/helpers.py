"""Helpers for the planner tests: hand-built observations and scans."""

from __future__ import annotations

import math
from collections.abc import Sequence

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


def context(follow: FollowConfig | None = None) -> PlannerContext:
    return PlannerContext(
        robot=RobotSpec(), lidar=LidarSpec(), visibility=VisibilitySpec(), follow=follow or FollowConfig(), dt_s=0.1
    )


def scan_of_points(robot: RobotState, points: np.ndarray, spec: LidarSpec | None = None) -> LidarScan:
    """A scan whose beams hit the given world points (nearest beam per point)."""
    spec = spec or LidarSpec()
    angles = np.asarray(spec.angles())
    ranges = np.full(angles.shape, spec.range_max_m)
    for px, py in np.asarray(points, float).reshape(-1, 2):
        a = math.atan2(py - robot.y, px - robot.x) - robot.theta
        a = (a + 0.5 * spec.fov_rad) % (2 * math.pi) - 0.5 * spec.fov_rad
        i = int(np.argmin(np.abs(angles - a)))
        ranges[i] = min(ranges[i], math.hypot(px - robot.x, py - robot.y))
    return LidarScan(angles=angles, ranges=readonly(ranges), range_max_m=spec.range_max_m)


def scan_of_segments(
    robot: RobotState,
    segments: Sequence[tuple[tuple[float, float], tuple[float, float]]],
    spec: LidarSpec | None = None,
) -> LidarScan:
    """Exact ray-cast scan of line segments (world frame)."""
    spec = spec or LidarSpec()
    angles = np.asarray(spec.angles())
    a = angles + robot.theta
    d = np.column_stack((np.cos(a), np.sin(a)))
    ranges = np.full(angles.shape, spec.range_max_m)
    o = np.array([robot.x, robot.y])
    for p, q in segments:
        p, q = np.asarray(p, float), np.asarray(q, float)
        e = q - p
        den = d[:, 0] * (-e[1]) - d[:, 1] * (-e[0])
        w = p - o
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (w[0] * (-e[1]) - w[1] * (-e[0])) / den
            s = (d[:, 0] * w[1] - d[:, 1] * w[0]) / den
        hit = (np.abs(den) > 1e-12) & (t > 0) & (s >= 0) & (s <= 1)
        ranges = np.where(hit & (t < ranges), t, ranges)
    return LidarScan(angles=angles, ranges=readonly(ranges), range_max_m=spec.range_max_m)


def people(items: Sequence[tuple[int, float, float, float, float]]) -> People:
    if not items:
        return People.empty()
    arr = np.array(items, float)
    return People(
        ids=readonly(arr[:, 0], np.int64),
        positions=readonly(arr[:, 1:3]),
        velocities=readonly(arr[:, 3:5]),
        radii=readonly(np.full(len(items), 0.3)),
    )


def observation(
    robot: RobotState,
    target: Person | None,
    *,
    step: int = 0,
    humans: People | None = None,
    scan: LidarScan | None = None,
    follow: FollowConfig | None = None,
) -> Observation:
    spec = LidarSpec()
    if scan is None:
        scan = LidarScan(
            angles=spec.angles(), ranges=readonly(np.full(spec.beams, spec.range_max_m)), range_max_m=spec.range_max_m
        )
    return Observation(
        step=step,
        t_s=0.1 * step,
        dt_s=0.1,
        robot=robot,
        scan=scan,
        target=target,
        humans=humans or People.empty(),
        follow=follow or FollowConfig(),
    )
