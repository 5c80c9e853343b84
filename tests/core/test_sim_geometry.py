"""Geometry primitives and world validation (hand-worked cases)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from followbench.errors import WorldSpecError
from followbench.sim import geometry as geo
from followbench.sim.world import compile_world, validate_world
from followbench.types import AgentSpec, CircleObstacle, PolygonObstacle, RobotState, WorldSpec

SQUARE = ((0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0))


def world(**kw: object) -> WorldSpec:
    base: dict[str, object] = dict(
        bounds=(-10.0, -10.0, 10.0, 10.0),
        obstacles=(PolygonObstacle(vertices=((3.0, 3.0), (4.0, 3.0), (4.0, 4.0), (3.0, 4.0)), name="box"),),
        robot_start=RobotState(x=0.0, y=0.0, theta=0.0),
        target=AgentSpec(id=0, start=(1.5, 0.0), waypoints=((5.0, 0.0),)),
        humans=(AgentSpec(id=1, start=(-3.0, -3.0), waypoints=((-5.0, -3.0),)),),
    )
    base.update(kw)
    return WorldSpec(**base)  # type: ignore[arg-type]


def test_polygon_segments_closed() -> None:
    s = geo.polygon_segments(SQUARE)
    assert s.shape == (4, 2, 2)
    np.testing.assert_array_equal(s[-1], [[0.0, 1.0], [0.0, 0.0]])


def test_ray_segment_at_angle() -> None:
    wall = np.array([[[2.0, -10.0], [2.0, 10.0]]])
    ang = np.array([0.0, 0.3, -1.0, math.pi])
    dirs = np.column_stack((np.cos(ang), np.sin(ang)))
    t = geo.ray_segment_hits(np.zeros(2), dirs, wall)[:, 0]
    np.testing.assert_allclose(t[:3], 2.0 / np.cos(ang[:3]), rtol=1e-14)
    assert t[3] == np.inf  # pointing away


def test_ray_circle_graze_and_miss() -> None:
    circ = np.array([[3.0, 0.5, 0.5]])
    dirs = np.array([[1.0, 0.0], [1.0, -1e-9], [0.0, 1.0]])
    t = geo.ray_circle_hits(np.zeros(2), dirs, circ)[:, 0]
    assert t[0] == pytest.approx(3.0)  # tangent: touches at (3, 0)
    assert t[1] == np.inf and t[2] == np.inf


def test_point_segment_distance() -> None:
    seg = np.array([[[0.0, 0.0], [2.0, 0.0]]])
    d = geo.point_segment_distances(np.array([[1.0, 1.0], [3.0, 0.0], [-3.0, 4.0]]), seg)[:, 0]
    np.testing.assert_allclose(d, [1.0, 1.0, 5.0])


def test_rect_disk_corner_touch_and_gap() -> None:
    # unit-free: a 2 x 1 rectangle at the origin; corner (1, 0.5); disk centred on the diagonal
    cx = 1.0 + 0.3 / math.sqrt(2.0)
    cy = 0.5 + 0.3 / math.sqrt(2.0)
    circles = np.array([[cx, cy, 0.3 + 1e-12], [cx, cy, 0.3 - 1e-9]])
    assert geo.rect_disks_intersect(0.0, 0.0, 0.0, 2.0, 1.0, circles).tolist() == [True, False]


def test_rotated_rect_against_polygon_edge() -> None:
    segs = geo.polygon_segments(((1.0, -5.0), (3.0, -5.0), (3.0, 5.0), (1.0, 5.0)))
    owner = np.zeros(4, dtype=np.int64)
    # a 1 x 1 square rotated 45 deg reaches x = sqrt(2)/2 = 0.7071 from its centre
    reach = math.sqrt(0.5)
    hit = geo.rect_polygons_intersect(1.0 - reach + 1e-9, 0.0, math.pi / 4, 1.0, 1.0, segs, owner, 1)
    miss = geo.rect_polygons_intersect(1.0 - reach - 1e-6, 0.0, math.pi / 4, 1.0, 1.0, segs, owner, 1)
    inside = geo.rect_polygons_intersect(2.0, 0.0, 0.0, 0.5, 0.5, segs, owner, 1)
    assert hit[0] and not miss[0] and inside[0]


def test_segments_intersect_cases() -> None:
    a = np.array([[[0.0, 0.0], [2.0, 2.0]]])
    b = np.array(
        [[[0.0, 2.0], [2.0, 0.0]], [[3.0, 3.0], [4.0, 4.0]], [[2.0, 2.0], [3.0, 0.0]], [[1.0, 1.0], [3.0, 3.0]]]
    )
    assert geo.segments_intersect(a, b)[0].tolist() == [True, False, True, True]


def test_polygon_problems() -> None:
    assert geo.polygon_problem(SQUARE) is None
    assert geo.polygon_problem(((0, 0), (1, 1), (1, 0), (0, 1))) == "polygon is self-intersecting"
    assert geo.polygon_problem(((0, 0), (1, 1))) == "polygon needs at least 3 vertices, got 2"
    assert geo.polygon_problem(((0, 0), (1, 0), (2, 0))) == "polygon has zero area"


def test_compile_world_arrays() -> None:
    w = world(obstacles=(PolygonObstacle(vertices=SQUARE), CircleObstacle(center=(5.0, 5.0), radius=0.5)))
    sw = compile_world(w)
    assert sw.segments.shape == (4, 2, 2) and sw.segment_owner.tolist() == [0, 0, 0, 0]
    assert sw.circles.tolist() == [[5.0, 5.0, 0.5]] and sw.circle_owner.tolist() == [1]
    assert not sw.segments.flags.writeable
    assert sw.segment_facing.tolist() == [-1.0] * 4  # counter-clockwise


@pytest.mark.parametrize(
    ("kw", "message"),
    [
        (
            {
                "obstacles": (
                    PolygonObstacle(vertices=SQUARE),
                    PolygonObstacle(vertices=SQUARE),
                    PolygonObstacle(vertices=SQUARE),
                    PolygonObstacle(vertices=((5, 5), (6, 6), (6, 5), (5, 6)), name="wall-left"),
                )
            },
            "obstacle 3 (wall-left): polygon is self-intersecting",
        ),
        ({"target": AgentSpec(id=0, start=(math.nan, 0.0), waypoints=())}, "target: start is NaN"),
        ({"humans": (AgentSpec(id=1, start=(3.5, 3.5), waypoints=()),)}, "human 0: starts inside obstacle 0 (box)"),
        ({"robot_start": RobotState(x=3.0, y=2.8, theta=0.0)}, "robot: starts in collision with obstacle 0 (box)"),
        ({"robot_start": RobotState(x=1.5, y=0.5, theta=0.0)}, "robot: starts in collision with target"),
        (
            {"humans": (AgentSpec(id=1, start=(1.9, 0.0), waypoints=()),)},
            "target and human 0 overlap at start (distance 0.400 m < 0.600 m)",
        ),
        (
            {"humans": (AgentSpec(id=1, start=(-3.0, -3.0), waypoints=((math.inf, 1.0),)),)},
            "human 0: waypoint 0 is infinite",
        ),
        (
            {"obstacles": (CircleObstacle(center=(0.0, math.nan), radius=1.0, name="pillar"),)},
            "obstacle 0 (pillar): center is NaN",
        ),
    ],
)
def test_bad_worlds(kw: dict[str, object], message: str) -> None:
    with pytest.raises(WorldSpecError) as err:
        validate_world(world(**kw))
    assert str(err.value) == message


def test_good_world_validates() -> None:
    validate_world(world())
