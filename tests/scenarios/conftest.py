"""Fixtures of the scenario tests: independent validity checks of scenario instances
(shapely, not the generators' code). Exhaustive checks are marked ``slow`` (run with
``-m slow``; the repository config deselects them by default)."""

from __future__ import annotations

import math

import pytest
import shapely

from followbench.scenario import free_space
from followbench.types import CircleObstacle, WorldSpec


def obstacle_geoms(world: WorldSpec) -> list[shapely.Geometry]:
    out = []
    for o in world.obstacles:
        if isinstance(o, CircleObstacle):
            out.append(shapely.Point(o.center).buffer(o.radius))
        else:
            out.append(shapely.Polygon(o.vertices))
    return out


def robot_footprint(world: WorldSpec) -> shapely.Polygon:
    rs, r = world.robot_start, world.robot
    c, s = math.cos(rs.theta), math.sin(rs.theta)
    return shapely.Polygon([(rs.x + c * x - s * y, rs.y + s * x + c * y) for x, y in r.corners_body])


def problems(world: WorldSpec) -> list[str]:
    """Every violation of: people inside the bounds, not inside an obstacle inflated by
    their radius, not overlapping each other or the robot's start footprint; the robot
    inside the bounds and clear of obstacles; every route reachable on the route grid."""
    out: list[str] = []
    obst = shapely.union_all(obstacle_geoms(world)) if world.obstacles else None
    people = [("target", world.target), *((f"human {i}", h) for i, h in enumerate(world.humans))]
    x0, y0, x1, y1 = world.bounds
    robot = robot_footprint(world)
    for label, a in people:
        p = shapely.Point(a.start)
        if not (x0 + a.radius <= a.start[0] <= x1 - a.radius and y0 + a.radius <= a.start[1] <= y1 - a.radius):
            out.append(f"{label} starts outside the bounds")
        if obst is not None and obst.distance(p) < a.radius:
            out.append(f"{label} starts inside an obstacle inflated by its radius")
        if robot.distance(p) < a.radius:
            out.append(f"{label} overlaps the robot's start footprint")
        for wp in a.waypoints:
            if obst is not None and obst.contains(shapely.Point(wp)):
                out.append(f"{label} waypoint {wp} inside an obstacle")
    for i, (la, a) in enumerate(people):
        for lb, b in people[i + 1 :]:
            if math.dist(a.start, b.start) < a.radius + b.radius:
                out.append(f"{la} overlaps {lb}")
    rb = robot.bounds
    if rb[0] < x0 or rb[1] < y0 or rb[2] > x1 or rb[3] > y1:
        out.append("robot footprint outside the bounds")
    if obst is not None and robot.intersects(obst):
        out.append("robot starts in an obstacle")
    if world.obstacles:
        fs = free_space(world.bounds, world.obstacles, world.route_inflation_m, 0.1)
        for label, a in people:
            if a.plan_path:
                for wp in a.waypoints:
                    if not fs.reachable(a.start, wp):
                        out.append(f"{label}: waypoint {wp} not reachable from {a.start}")
    return out


@pytest.fixture
def world_problems():  # type: ignore[no-untyped-def]
    """The :func:`problems` checker."""
    return problems
