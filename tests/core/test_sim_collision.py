"""Exact robot footprint collisions."""

from __future__ import annotations

import math

import numpy as np

from followbench.sim.collision import robot_collisions
from followbench.sim.world import compile_world
from followbench.types import AgentSpec, CircleObstacle, Collision, PolygonObstacle, RobotSpec, RobotState, WorldSpec

ROBOT = RobotSpec()  # 0.70 x 0.55
SW = compile_world(
    WorldSpec(
        bounds=(-20, -20, 20, 20),
        obstacles=(
            PolygonObstacle(vertices=((2.0, -1.0), (3.0, -1.0), (3.0, 1.0), (2.0, 1.0)), name="box"),
            CircleObstacle(center=(-3.0, 0.0), radius=0.5),
        ),
        robot_start=RobotState(x=0, y=0, theta=0),
        target=AgentSpec(id=0, start=(0, 9), waypoints=()),
        humans=(),
    )
)
NOBODY = np.zeros((0, 2)), np.zeros(0), np.zeros(0, dtype=np.int64)


def test_free() -> None:
    assert robot_collisions(0.0, 0.0, 0.0, ROBOT, SW, *NOBODY) == ()


def test_front_touches_box_and_just_not() -> None:
    assert robot_collisions(2.0 - 0.35 + 1e-12, 0.0, 0.0, ROBOT, SW, *NOBODY) == (Collision(kind="obstacle", index=0),)
    assert robot_collisions(2.0 - 0.35 - 1e-9, 0.0, 0.0, ROBOT, SW, *NOBODY) == ()


def test_rotated_corner_into_box_edge() -> None:
    half_diag = ROBOT.circumradius_m
    # heading such that one corner points along +x: angle of the corner = atan2(w, l)
    th = -math.atan2(ROBOT.width_m, ROBOT.length_m)
    assert robot_collisions(2.0 - half_diag + 1e-6, 0.0, th, ROBOT, SW, *NOBODY)[0].index == 0
    assert robot_collisions(2.0 - half_diag - 1e-6, 0.0, th, ROBOT, SW, *NOBODY) == ()


def test_inside_polygon_counts() -> None:
    big = compile_world(
        WorldSpec(
            bounds=(-20, -20, 20, 20),
            obstacles=(PolygonObstacle(vertices=((-5.0, -5.0), (5.0, -5.0), (5.0, 5.0), (-5.0, 5.0))),),
            robot_start=RobotState(x=9, y=9, theta=0),
            target=AgentSpec(id=0, start=(9, 7), waypoints=()),
            humans=(),
        )
    )
    assert robot_collisions(0.0, 0.0, 0.0, ROBOT, big, *NOBODY) == (Collision(kind="obstacle", index=0),)


def test_corner_touching_disks_and_people() -> None:
    corner = np.array([0.35, 0.275])
    n = corner / np.linalg.norm(corner)
    people = np.array([corner + n * (0.3 - 1e-12), corner + n * (0.3 + 1e-6), [-0.35 - 0.3, 0.0]])
    got = robot_collisions(0.0, 0.0, 0.0, ROBOT, SW, people, np.full(3, 0.3), np.array([10, 11, 12]))
    assert got == (Collision(kind="target", index=-1, id=10), Collision(kind="human", index=1, id=12))
    assert robot_collisions(-3.0 + 0.5 + 0.35 - 1e-12, 0.0, 0.0, ROBOT, SW, *NOBODY) == (
        Collision(kind="obstacle", index=1),
    )


def test_scalar_narrow_phase_matches_vectorised_geometry() -> None:
    """The obstacle part runs a cell broad phase and the scalar SAT / even-odd test; on random
    poses around convex, concave and circle obstacles (robot inside polygons included) it
    reports exactly what the vectorised geometry functions give."""
    from followbench.sim import geometry as geo

    rng = np.random.default_rng(7)
    obstacles: list[PolygonObstacle | CircleObstacle] = [
        PolygonObstacle(vertices=((1.0, 1.0), (4.0, 1.0), (4.0, 1.6), (1.6, 1.6), (1.6, 4.0), (1.0, 4.0)), name="L"),
        PolygonObstacle(vertices=((6.0, 6.0), (8.5, 6.5), (7.0, 8.0)), name="tri"),
        CircleObstacle(center=(3.0, 7.0), radius=0.7),
        PolygonObstacle(vertices=((5.0, 1.0), (8.0, 1.0), (8.0, 3.0), (5.0, 3.0)), name="box"),
    ]
    sw = compile_world(
        WorldSpec(
            bounds=(0, 0, 10, 10),
            obstacles=tuple(obstacles),
            robot_start=RobotState(x=9.5, y=9.5, theta=0),
            target=AgentSpec(id=0, start=(0.5, 9.5), waypoints=()),
            humans=(),
        )
    )
    L, W = ROBOT.length_m, ROBOT.width_m
    hits = 0
    for _ in range(4000):
        x, y, th = float(rng.uniform(0, 10)), float(rng.uniform(0, 10)), float(rng.uniform(-math.pi, math.pi))
        poly = geo.rect_polygons_intersect(x, y, th, L, W, sw.segments, sw.segment_owner, sw.n_obstacles)
        circ = np.zeros(sw.n_obstacles, dtype=bool)
        circ[sw.circle_owner[geo.rect_disks_intersect(x, y, th, L, W, sw.circles)]] = True
        want = tuple(Collision(kind="obstacle", index=int(k)) for k in np.flatnonzero(poly | circ))
        got = robot_collisions(x, y, th, ROBOT, sw, *NOBODY)
        assert got == want, (x, y, th)
        hits += bool(want)
    assert hits > 400  # the poses do meet the obstacles
    assert robot_collisions(math.nan, 1.0, 0.0, ROBOT, sw, *NOBODY) == ()
