"""LiDAR against hand-computed ranges."""

from __future__ import annotations

import math

import numpy as np
import pytest

from followbench.sim import geometry as geo
from followbench.sim.lidar import Lidar
from followbench.sim.world import compile_world
from followbench.types import AgentSpec, LidarSpec, PolygonObstacle, RobotState, WorldSpec


def static(*polys: tuple[tuple[float, float], ...]):  # type: ignore[no-untyped-def]
    w = WorldSpec(
        bounds=(-20, -20, 20, 20),
        obstacles=tuple(PolygonObstacle(vertices=p) for p in polys),
        robot_start=RobotState(x=0, y=0, theta=0),
        target=AgentSpec(id=0, start=(0, 9), waypoints=()),
        humans=(),
    )
    return compile_world(w)


WALL = ((2.0, -10.0), (3.0, -10.0), (3.0, 10.0), (2.0, 10.0))
NONE = np.zeros((0, 2)), np.zeros(0)


def test_beam_into_wall_at_angle() -> None:
    lid = Lidar(LidarSpec(beams=8, range_max_m=100.0))  # beams at -pi, -3pi/4, ..., 3pi/4
    scan = lid.scan((0.0, 0.0, 0.0), static(WALL), *NONE)
    a = scan.angles
    expect = np.where(np.cos(a) > 1e-9, 2.0 / np.cos(a), 100.0)
    np.testing.assert_allclose(scan.ranges, expect, rtol=1e-12)
    # robot turned by 0.3 rad: the forward beam meets the wall at 2 / cos(0.3)
    scan = lid.scan((0.0, 0.0, 0.3), static(WALL), *NONE)
    assert scan.ranges[4] == pytest.approx(2.0 / math.cos(0.3))


def test_out_of_range_and_miss() -> None:
    scan = Lidar(LidarSpec(beams=4)).scan((0.0, 0.0, 0.0), static(((6, -1), (7, -1), (7, 1), (6, 1))), *NONE)
    assert (scan.ranges == 5.0).all() and len(scan.points_robot()) == 0


def test_grazing_disk() -> None:
    lid = Lidar(LidarSpec(beams=4))  # beam 2 along +x
    people = np.array([[3.0, 0.3], [3.0, -0.3 - 1e-6]])
    scan = lid.scan((0.0, 0.0, 0.0), static(), people[:1], np.array([0.3]))
    assert scan.ranges[2] == pytest.approx(3.0)  # tangent at (3, 0)
    scan = lid.scan((0.0, 0.0, 0.0), static(), people[1:], np.array([0.3]))
    assert scan.ranges[2] == 5.0


def test_nearest_of_disk_and_wall() -> None:
    lid = Lidar(LidarSpec(beams=4))
    scan = lid.scan((0.0, 0.0, 0.0), static(WALL), np.array([[1.0, 0.0]]), np.array([0.3]))
    assert scan.ranges[2] == pytest.approx(0.7)


def test_matches_dense_reference() -> None:
    rng = np.random.default_rng(3)
    polys = []
    for c in rng.uniform(-4, 4, (8, 2)):
        h = rng.uniform(0.2, 0.8)
        polys.append(((c[0] - h, c[1] - h), (c[0] + h, c[1] - h), (c[0] + h, c[1] + h), (c[0] - h, c[1] + h)))
    sw = static(*polys)
    people = rng.uniform(-5, 5, (20, 2))
    r = np.full(20, 0.3)
    lid = Lidar(LidarSpec())
    for pose in [(0.05, 0.1, 0.3), (6.0, -2.0, -2.0)]:
        if geo.points_in_polygons(np.array([pose[:2]]), sw.segments, sw.segment_owner, sw.n_obstacles).any():
            continue
        scan = lid.scan(pose, sw, people, r)
        ang = lid.angles + pose[2]
        dirs = np.column_stack((np.cos(ang), np.sin(ang)))
        p = np.array(pose[:2])
        ref = np.minimum(
            geo.ray_segment_hits(p, dirs, sw.segments).min(axis=1),
            geo.ray_circle_hits(p, dirs, np.column_stack((people, r))).min(axis=1),
        )
        np.testing.assert_allclose(scan.ranges, np.minimum(ref, 5.0), rtol=1e-9, atol=1e-12)


def test_limited_fov_beams() -> None:
    lid = Lidar(LidarSpec(beams=3, fov_rad=math.pi / 2))  # -45, -15, +15 deg
    scan = lid.scan((0.0, 0.0, 0.0), static(WALL), *NONE)
    np.testing.assert_allclose(scan.ranges, 2.0 / np.cos(np.radians([-45.0, -15.0, 15.0])))


def test_noise_and_dropout_deterministic() -> None:
    lid = Lidar(LidarSpec(beams=16, noise_std_m=0.05, dropout=0.25))
    a = lid.scan((0.0, 0.0, 0.0), static(WALL), *NONE, rng=np.random.default_rng(7))
    b = lid.scan((0.0, 0.0, 0.0), static(WALL), *NONE, rng=np.random.default_rng(7))
    np.testing.assert_array_equal(a.ranges, b.ranges)
    exact = Lidar(LidarSpec(beams=16)).scan((0.0, 0.0, 0.0), static(WALL), *NONE).ranges
    assert not np.array_equal(a.ranges, exact) and not a.ranges.flags.writeable
