"""Obstacle extraction: exact DBSCAN, rectangles, people removed."""

from __future__ import annotations

import numpy as np
import pytest
import shapely
from sklearn.cluster import DBSCAN

from followbench.types import Person, RobotState
from followbench_planners import perception
from followbench_planners.common.perception import (
    ObstacleExtractor,
    dbscan,
    min_area_rectangles,
    polygon_distances,
    rectangle_distances,
)

from .helpers import people, scan_of_segments


@pytest.mark.parametrize("seed", range(12))
@pytest.mark.parametrize(("eps", "min_samples"), [(0.5, 3), (2.0, 6), (0.3, 4)])
def test_dbscan_identical_to_sklearn(seed: int, eps: float, min_samples: int) -> None:
    rng = np.random.default_rng(seed)
    pts = np.concatenate(
        [rng.normal(c, 0.3, size=(30, 2)) for c in rng.uniform(-4, 4, size=(4, 2))] + [rng.uniform(-6, 6, size=(40, 2))]
    )
    # grid points put many pairs exactly at distance eps (the inclusive boundary)
    pts = np.concatenate([pts, np.round(rng.uniform(-3, 3, (30, 2)) / eps) * eps])
    ours = dbscan(pts, eps, min_samples)
    ref = DBSCAN(eps=eps, min_samples=min_samples).fit_predict(pts)
    np.testing.assert_array_equal(ours, ref)


def test_two_separated_walls_give_two_boxes() -> None:
    robot = RobotState(x=0.0, y=0.0, theta=0.3)
    walls = [((-2.0, 1.5), (2.0, 1.5)), ((-2.0, -1.0), (2.0, -1.0))]
    ob = ObstacleExtractor(eps_m=0.5, min_samples=3)(scan_of_segments(robot, walls), robot, None, people([]))
    assert len(ob) == 2
    ys = sorted(float(c[1]) for c in ob.centres)
    assert ys == pytest.approx([-1.0, 1.5], abs=0.02)
    for poly in ob.polygons:
        xs = poly[:, 0]
        assert 3.6 < xs.max() - xs.min() <= 4.0 + 1e-6  # the 4 m wall, ends sampled sparsely
        assert np.ptp(poly[:, 1]) < 0.06  # thin
        assert shapely.Polygon(poly).is_valid


def test_points_on_target_and_humans_are_removed() -> None:
    robot = RobotState(x=0.0, y=0.0, theta=0.0)
    circ = [
        ((2 + 0.3 * np.cos(a), 0.3 * np.sin(a)), (2 + 0.3 * np.cos(b), 0.3 * np.sin(b)))
        for a, b in zip(np.linspace(0, 2 * np.pi, 24)[:-1], np.linspace(0, 2 * np.pi, 24)[1:])
    ]
    circ2 = [((p[0] - 4, p[1] + 1), (q[0] - 4, q[1] + 1)) for p, q in circ]
    scan = scan_of_segments(robot, circ + circ2)
    ex = ObstacleExtractor()
    tgt = Person(id=0, x=2.0, y=0.0)
    assert ex.points(scan, robot, None, people([])).shape[0] > 5
    assert ex.points(scan, robot, tgt, people([(1, -2.0, 1.0, 0.0, 0.0)])).shape[0] == 0


def test_rectangles_match_shapely_area_and_handle_collinear_clusters() -> None:
    rng = np.random.default_rng(0)
    pts = np.concatenate(
        [rng.normal((0, 0), (1.0, 0.2), size=(20, 2)), np.column_stack((np.linspace(5, 7, 10), np.full(10, 3.0)))]
    )
    labels = np.array([0] * 20 + [1] * 10)
    rects = min_area_rectangles(pts, labels)
    assert rects.shape == (2, 4, 2)
    ref = shapely.minimum_rotated_rectangle(shapely.MultiPoint(pts[:20]))
    assert shapely.Polygon(rects[0]).area == pytest.approx(ref.area, rel=1e-9)
    assert shapely.Polygon(rects[1]).is_valid and shapely.Polygon(rects[1]).area > 0
    for r in rects:  # counter-clockwise
        assert shapely.Polygon(r).exterior.is_ccw


def test_polygon_distance() -> None:
    sq = np.array([[[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]])
    d, q = polygon_distances(np.array([3.0, 0.5]), sq)
    assert d[0] == pytest.approx(2.0) and q[0] == pytest.approx([1.0, 0.5])
    d, _ = polygon_distances(np.array([0.5, 0.5]), sq)
    assert d[0] == 0.0


@pytest.mark.parametrize("offset", [0.0, 1e-16, 3e-15])
def test_collinear_points_never_give_a_collapsed_rectangle(offset: float) -> None:
    """Points on a slanted line (exactly, or off it by rounding): GEOS may answer with a segment
    or a polygon of zero width; either way the obstacle is a rectangle 5 cm wide (min_size_m)."""
    x = np.linspace(-2.2, 2.1, 17)
    pts = np.column_stack((x, 0.3 * x + 1.0 + offset * np.sin(7 * x)))
    rects = min_area_rectangles(pts, np.zeros(17, np.int64))
    e1, e2 = rects[0, 1] - rects[0, 0], rects[0, 2] - rects[0, 1]
    lengths = sorted([float(np.hypot(*e1)), float(np.hypot(*e2))])
    assert lengths[0] == pytest.approx(0.05, abs=1e-9)
    assert lengths[1] == pytest.approx(float(np.hypot(4.3, 0.3 * 4.3)), rel=1e-9)
    assert shapely.Polygon(rects[0]).exterior.is_ccw


def test_rectangle_distances_equal_polygon_distances_on_rectangles() -> None:
    rng = np.random.default_rng(3)
    for trial in range(400):
        pts = rng.normal(size=(int(rng.integers(8, 60)), 2)) * 3
        rects = min_area_rectangles(pts, dbscan(pts, 1.0, 2))
        if not len(rects):
            continue
        p = rects[0].mean(axis=0) if trial % 5 == 0 else rng.normal(size=2) * 4
        d_ref, q_ref = polygon_distances(p, rects)
        for limit in (10**6, -1):  # the plain-float path and the numpy path
            old = perception._SCALAR_MAX_RECTS
            perception._SCALAR_MAX_RECTS = limit
            try:
                d, q = rectangle_distances(p, rects)
            finally:
                perception._SCALAR_MAX_RECTS = old
            np.testing.assert_allclose(d, d_ref, rtol=0, atol=1e-12)
            out = d_ref > 0
            np.testing.assert_allclose(q[out], q_ref[out], rtol=0, atol=1e-9)
            assert np.array_equal(q[~out], np.broadcast_to(p, q[~out].shape))  # inside: the point itself


def test_rectangle_distance_by_hand() -> None:
    r = np.array([[[1.0, -1.0], [3.0, -1.0], [3.0, 1.0], [1.0, 1.0]]])  # 2 x 2 square, x in [1, 3]
    d, q = rectangle_distances(np.array([0.0, 0.0]), r)
    assert d[0] == pytest.approx(1.0) and q[0] == pytest.approx([1.0, 0.0])
    d, q = rectangle_distances(np.array([4.0, 2.0]), r)  # off a corner
    assert d[0] == pytest.approx(np.sqrt(2.0)) and q[0] == pytest.approx([3.0, 1.0])
    d, _ = rectangle_distances(np.array([2.0, 0.5]), r)
    assert d[0] == 0.0


# --------------------------------------------------------------------------- non-convex clusters


def _extract(robot: RobotState, walls, split: bool = True):
    scan = scan_of_segments(robot, walls)
    return ObstacleExtractor(eps_m=0.5, min_samples=3, split=split)(scan, robot, None, people([]))


def _covers(polys: np.ndarray, q: tuple[float, float]) -> bool:
    """Whether any rectangle contains the point ``q``."""
    return bool((rectangle_distances(np.asarray(q, float), polys)[0] <= 0.0).any())


def _check_clear(ob, robot: RobotState) -> None:
    from followbench_planners.common.perception import beam_intrusion

    origin = np.array([robot.x, robot.y])
    depth, contains = beam_intrusion(ob.polygons, origin, ob.points, ob.labels)
    assert not contains.any() and float(depth.max()) <= 0.25
    # every scan point lies on (within 3 cm of) the rectangle it was assigned to
    for lab in np.unique(ob.labels[ob.labels >= 0]):
        d = np.array([rectangle_distances(p, ob.polygons[lab : lab + 1])[0][0] for p in ob.points[ob.labels == lab]])
        assert float(d.max()) < 0.03


def test_room_corner_is_two_walls_not_a_box_around_the_robot() -> None:
    """The cluttered room's back-following start: the robot 1.5 m behind the target at (2.5, 2.5),
    facing the diagonal, in the corner of the 0.1 m boundary walls."""
    robot = RobotState(x=1.44, y=1.44, theta=0.25 * np.pi)
    walls = [((0.1, 0.1), (0.1, 29.9)), ((0.1, 0.1), (29.9, 0.1))]
    released = _extract(robot, walls, split=False)
    assert len(released) == 1 and _covers(released.polygons, (robot.x, robot.y))  # the released defect
    ob = _extract(robot, walls)
    assert len(ob) == 2 and not _covers(ob.polygons, (robot.x, robot.y))
    assert not _covers(ob.polygons, (0.8, 0.8))  # the free space between the robot and the corner
    _check_clear(ob, robot)
    for poly in ob.polygons:  # each is one wall: thin, along x = 0.1 or y = 0.1
        assert min(np.ptp(poly[:, 0]), np.ptp(poly[:, 1])) < 0.06


def test_l_shaped_wall_seen_from_its_open_side() -> None:
    """An L of two 3 m walls; the robot outside their bounding box, looking into the corner."""
    robot = RobotState(x=-0.5, y=-0.5, theta=0.0)
    walls = [((3.0, 0.0), (3.0, 3.0)), ((3.0, 3.0), (0.0, 3.0))]
    released = _extract(robot, walls, split=False)
    assert len(released) == 1 and _covers(released.polygons, (2.2, 2.2))  # free space in front of the corner
    ob = _extract(robot, walls)
    assert len(ob) == 2
    for q in ((2.2, 2.2), (2.7, 2.7), (1.5, 1.5)):
        assert not _covers(ob.polygons, q), q
    _check_clear(ob, robot)


def test_u_shaped_room_around_the_robot() -> None:
    robot = RobotState(x=2.0, y=2.5, theta=0.5 * np.pi)
    walls = [((0.0, 4.0), (0.0, 0.0)), ((0.0, 0.0), (4.0, 0.0)), ((4.0, 0.0), (4.0, 4.0))]
    released = _extract(robot, walls, split=False)
    assert len(released) == 1 and _covers(released.polygons, (robot.x, robot.y))
    ob = _extract(robot, walls)
    assert len(ob) >= 3
    for q in ((robot.x, robot.y), (2.0, 1.0), (1.0, 2.0), (3.0, 2.0), (0.5, 0.5)):
        assert not _covers(ob.polygons, q), q
    _check_clear(ob, robot)


def test_box_seen_across_its_corner_stays_one_box() -> None:
    """A 1.6 x 0.8 m box rotated 30 deg, a corner toward the robot: two faces in view. GEOS's
    minimum-area rectangle of those points lies across the faces (the released box, with free space
    in front of them); the split cuts at the corner and merges the faces back into the box."""
    robot = RobotState(x=0.0, y=0.0, theta=0.0)
    c, a = np.array([3.0, 0.3]), np.radians(30.0)
    rot = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    corners = [tuple(c + rot @ np.array(v)) for v in ((-0.8, -0.4), (0.8, -0.4), (0.8, 0.4), (-0.8, 0.4))]
    walls = [(corners[i], corners[(i + 1) % 4]) for i in range(4)]
    mid = 0.5 * (np.array(corners[0]) + np.array(corners[3]))  # the short face toward the robot
    front = tuple(mid + 0.1 * (rot @ np.array([-1.0, 0.0])))  # free space 0.1 m in front of it
    released = _extract(robot, walls, split=False)
    assert len(released) == 1 and _covers(released.polygons, front)
    ob = _extract(robot, walls)
    assert len(ob) == 1 and not _covers(ob.polygons, front)
    box = shapely.Polygon(corners)
    rect = shapely.Polygon(ob.polygons[0])
    # along the faces: inside the box (its far faces are hidden), not across it
    assert rect.difference(box.buffer(0.03)).area < 0.01 and rect.area > 0.5 * box.area
    _check_clear(ob, robot)


def test_split_off_reproduces_the_released_rectangles() -> None:
    robot = RobotState(x=0.7, y=0.9, theta=0.0)
    walls = [((0.0, 0.0), (0.0, 6.0)), ((0.0, 0.0), (6.0, 0.0)), ((2.0, 2.0), (2.5, 2.0)), ((2.5, 2.0), (2.5, 2.5))]
    scan = scan_of_segments(robot, walls)
    pts = perception.remove_people_points(perception.scan_points_world(scan, robot), None, people([]), 0.2)
    ob = ObstacleExtractor(split=False).cluster(pts, origin=np.array([robot.x, robot.y]))
    labels = dbscan(pts, 0.5, 3)
    np.testing.assert_array_equal(ob.labels, labels)
    np.testing.assert_allclose(ob.polygons, min_area_rectangles(pts, labels))


@pytest.mark.parametrize("seed", range(6))
def test_beam_intrusion_matches_shapely(seed: int) -> None:
    """The vectorised clip against shapely: length of each beam origin -> point inside its own
    rectangle shrunk by erode_m, maximum per rectangle; containment of the origin."""
    from followbench_planners.common.perception import beam_intrusion

    rng = np.random.default_rng(seed)
    k, m, erode = 5, 60, 0.035
    rects = []
    for _ in range(k):
        c, w, h, a = rng.uniform(-3, 3, 2), rng.uniform(0.05, 3), rng.uniform(0.05, 3), rng.uniform(0, np.pi)
        u, v = np.array([np.cos(a), np.sin(a)]), np.array([-np.sin(a), np.cos(a)])
        rects.append([c - 0.5 * w * u - 0.5 * h * v, c + 0.5 * w * u - 0.5 * h * v, c + 0.5 * w * u + 0.5 * h * v])
        rects[-1].append(rects[-1][0] + rects[-1][2] - rects[-1][1])
    rects_a = np.array(rects)
    pts = rng.uniform(-4, 4, (m, 2))
    labels = rng.integers(-1, k, m)
    origin = rng.uniform(-1, 1, 2)
    depth, contains = beam_intrusion(rects_a, origin, pts, labels)
    for j in range(k):
        poly = shapely.Polygon(rects_a[j])
        shrunk = poly.buffer(-erode, join_style="mitre")
        want = max((shapely.LineString([origin, p]).intersection(shrunk).length for p in pts[labels == j]), default=0.0)
        assert depth[j] == pytest.approx(want, abs=1e-9)
        assert bool(contains[j]) == poly.covers(shapely.Point(origin))
