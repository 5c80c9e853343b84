"""LiDAR against hand-computed ranges and exact ray casting."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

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


# ---------------------------------------------------------------------------- degenerate beams

# An edge pointing almost at the sensor: (2, 0) -> (3, 3e-11) covers 1e-11 rad seen from the
# origin, less than the 1e-9 beam spacings (3.1e-11 rad) by which a beam range is widened.
NEEDLE = ((2.0, 0.0), (3.0, 3e-11), (3.0, 1.0), (2.0, 1.0))


def test_edge_pointing_at_the_sensor_gives_no_phantom_return() -> None:
    lid = Lidar(LidarSpec())  # 200 beams: beam 100 points along theta (its robot-frame angle is 0.0)
    assert lid.angles[100] == 0.0
    # 3.5e-11 rad: above the needle edge; the beam meets the left edge x = 2 at y = 7e-11 (in
    # [0, 1]): 2.0 m. The needle edge's line is met behind the sensor (t = -12): the old code
    # returned 0.0 from it.
    scan = lid.scan((0.0, 0.0, 3.5e-11), static(NEEDLE), *NONE)
    assert scan.ranges[100] == pytest.approx(2.0, abs=1e-12)
    # -2e-11 rad: below the polygon (at x = 2 the beam is at y = -4e-11 < 0): no return. The
    # needle edge's line is met at t = 1.2, off the segment (s = -0.8): the old code returned 1.2.
    scan = lid.scan((0.0, 0.0, -2e-11), static(NEEDLE), *NONE)
    assert scan.ranges[100] == 5.0


def test_beam_along_an_edge_through_the_sensor() -> None:
    # The sensor on the top edge of a box below it (a deep collision): the beam along +x runs
    # along that edge (cross(d, e) = 0, no hit from it: the old code divided 0 by 0 and
    # returned NaN) and reaches the box's corner (1, 0), the end of its right edge: 1.0 m.
    # Beams into the box meet the top edge at t = 0; beams upwards meet nothing.
    box = ((-1.0, -1.0), (1.0, -1.0), (1.0, 0.0), (-1.0, 0.0))
    lid = Lidar(LidarSpec())
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        scan = lid.scan((0.0, 0.0, 0.0), static(box), *NONE)
        raw = lid.ranges(0.0, 0.0, 0.0, static(box).segments, np.zeros((0, 3)))
    assert scan.ranges[100] == 1.0
    assert scan.ranges[50] == 0.0  # straight down, into the box
    assert scan.ranges[150] == 5.0  # straight up
    assert np.isfinite(scan.ranges).all()
    assert raw[100] == 1.0 and raw[150] == math.inf


def test_beam_through_a_vertex_is_not_lost() -> None:
    # A diamond whose near vertex lies on a beam: both edges at that vertex have the beam at
    # the end of their arcs; the orientation of the vertex, the same value for both, lets one
    # of them hit (else the beam would pass into the diamond and return its far side).
    lid = Lidar(LidarSpec(range_max_m=20.0))
    rng = np.random.default_rng(5)
    for _ in range(300):
        theta, d, h = rng.uniform(-math.pi, math.pi), rng.uniform(0.5, 8.0), rng.uniform(0.05, 2.0)
        k = int(rng.integers(0, 200))
        a = float(lid.angles[k] + theta)
        u, n = np.array([math.cos(a), math.sin(a)]), np.array([-math.sin(a), math.cos(a)])
        v = d * u
        diamond = tuple(map(tuple, np.array([v, v + h * (u - n), v + 2 * h * u, v + h * (u + n)]).tolist()))
        r = lid.scan((0.0, 0.0, theta), static(diamond), *NONE).ranges[k]
        assert r == pytest.approx(d, abs=1e-9)


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**31 - 1), fov=st.sampled_from([2 * math.pi, 1.5 * math.pi]))
@example(seed=1157, fov=2 * math.pi)  # a needle crossed by a beam at 3e-13 rad: was culled as edge-on
def test_matches_exact_ray_casting(seed: int, fov: float) -> None:
    # random boxes (some with an edge pointing almost at the sensor, seen along it to within
    # a few 1e-11 rad) and people, against ray/segment and ray/circle intersection per beam
    rng = np.random.default_rng(seed)
    lid = Lidar(LidarSpec(beams=int(rng.integers(8, 400)), fov_rad=fov, range_max_m=8.0))
    theta = float(rng.uniform(-math.pi, math.pi))
    polys = []
    for _ in range(rng.integers(1, 5)):
        c = rng.uniform(-6.0, 6.0, 2)
        h = rng.uniform(0.1, 1.0, 2)
        polys.append(
            (
                (c[0] - h[0], c[1] - h[1]),
                (c[0] + h[0], c[1] - h[1]),
                (c[0] + h[0], c[1] + h[1]),
                (c[0] - h[0], c[1] + h[1]),
            )
        )
    # a needle aimed within 5e-11 rad of a random beam
    k = int(rng.integers(0, lid.spec.beams))
    a = float(lid.angles[k] + theta) + float(rng.uniform(-5e-11, 5e-11))
    u, n = np.array([math.cos(a), math.sin(a)]), np.array([-math.sin(a), math.cos(a)])
    d0 = rng.uniform(1.0, 5.0)
    tip = float(rng.uniform(-4e-11, 4e-11))
    polys.append(tuple(map(tuple, np.array([d0 * u, (d0 + 1) * u + tip * n, (d0 + 1) * u + n, d0 * u + n]).tolist())))
    sw = static(*polys)
    people = rng.uniform(-6.0, 6.0, (int(rng.integers(0, 6)), 2))
    r = rng.uniform(0.15, 0.4, people.shape[0])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        got = lid.scan((0.0, 0.0, theta), sw, people, r).ranges
    ang = lid.angles + theta
    dirs = np.column_stack((np.cos(ang), np.sin(ang)))
    ref = geo.ray_segment_hits(np.zeros(2), dirs, sw.segments).min(axis=1)
    if people.shape[0]:
        ref = np.minimum(ref, geo.ray_circle_hits(np.zeros(2), dirs, np.column_stack((people, r))).min(axis=1))
    np.testing.assert_allclose(got, np.minimum(ref, 8.0), rtol=1e-9, atol=1e-12)
