"""Obstacle extraction from the 2D LiDAR scan.

Paper (Tab. appendixSimulator): "Static obstacles are extracted from 2D LiDAR using
DBSCAN clustering and minimum-area rectangle fitting". The released code
(MedlarTea/follow-bench, ``rda_planner_diff.py`` and ``sfm_planner_diff.py``) clusters the
scan end points with scikit-learn's
``DBSCAN`` (MPC: eps 2.0 / min_samples 6; SFM and MPC w/ DS: eps 0.5 / min_samples 3) and
fits ``cv2.minAreaRect`` boxes; clusters centred near the target are dropped afterwards.

Here the points on the target and on every visible human (within ``r + margin`` of their
centre) are removed *before* clustering, so that humans never merge with walls into one
box (the released eps 2.0 does that) and the SFM's "skip boxes on humans" check (which
never filtered anything) is not needed.

A minimum-area rectangle is only a fair obstacle for a convex cluster. The scan of a wall
corner seen from inside it (the cluttered room's start), an L-shaped wall or a U-shaped
room is not convex: its rectangle covers the free space in front of the walls and can
contain the robot itself (the released ``scan_box`` builds exactly that box, and the SFM's
inside-a-box rule then pushes the robot into the corner). :func:`split_clusters` (on by
default, ``split=False`` is the released behaviour) checks every rectangle against the free
space the scan itself proves: a beam runs free from the sensor to its end point, so a
rectangle that contains the sensor, or that the beam to one of its own points crosses for
more than ``depth_m``, is split at the point of the cluster (in angular order) farthest from its end-to-end chord,
i.e. at the corner, until every piece is clear or straight.

:func:`dbscan` is an exact re-implementation of scikit-learn's DBSCAN on top of
a dense distance matrix (small scans) or ``scipy.spatial.cKDTree`` (same core-point rule: at
least ``min_samples`` points, itself
included, within ``eps`` inclusive; same label numbering and border-point assignment),
several times faster on a 200-beam scan. Boxes are shapely's
``minimum_rotated_rectangle``, vectorised over the clusters.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
import shapely
from scipy.spatial import cKDTree

from followbench.types import BoolArray, FloatArray, IntArray, LidarScan, People, Person, RobotState, readonly
from followbench_planners._jit import kernel_array
from followbench_planners.common import _kernels

__all__ = [
    "ObstacleExtractor",
    "Obstacles",
    "beam_intrusion",
    "dbscan",
    "min_area_rectangles",
    "polygon_distances",
    "rectangle_distances",
    "remove_people_points",
    "scan_points_world",
    "split_clusters",
]

DbscanBackend = Literal["kdtree", "sklearn"]

#: Up to this many points DBSCAN uses a dense distance matrix, beyond it a cKDTree.
_DENSE_MAX = 400

_EMPTY_POLYS = readonly(np.zeros((0, 4, 2)))
_EMPTY_PTS = readonly(np.zeros((0, 2)))


@dataclass(frozen=True, slots=True, kw_only=True)
class Obstacles:
    """Obstacles perceived at one step, world frame.

    ``points`` (M, 2): scan end points left after removing the target and humans (m);
    ``labels`` (M,): their DBSCAN cluster (``-1`` noise); ``polygons`` (K, 4, 2): one
    minimum-area rectangle per cluster, counter-clockwise; ``centres`` (K, 2). Static:
    these carry no velocity (as in the released planners).
    """

    points: FloatArray
    labels: IntArray
    polygons: FloatArray
    centres: FloatArray

    @staticmethod
    def empty() -> Obstacles:
        return _EMPTY_OBSTACLES

    def __len__(self) -> int:
        return int(self.polygons.shape[0])


_EMPTY_OBSTACLES = Obstacles(
    points=_EMPTY_PTS, labels=readonly(np.zeros(0), np.int64), polygons=_EMPTY_POLYS, centres=_EMPTY_PTS
)


def scan_points_world(scan: LidarScan, robot: RobotState) -> FloatArray:
    """Scan hit points (beams with a finite return below ``range_max_m``) in the world
    frame, (M, 2)."""
    ranges = np.asarray(scan.ranges, float)
    hit = ranges < scan.range_max_m  # False for NaN; inf is never below the range
    hit &= ranges > scan.range_min_m
    r = ranges[hit]
    a = np.asarray(scan.angles, float)[hit]
    a += robot.theta
    out = np.empty((r.shape[0], 2))
    np.multiply(r, np.cos(a), out=out[:, 0])
    np.multiply(r, np.sin(a), out=out[:, 1])
    out[:, 0] += robot.x
    out[:, 1] += robot.y
    return out


def remove_people_points(
    points: FloatArray, target: Person | None, humans: People, margin_m: float, target_margin_m: float | None = None
) -> FloatArray:
    """Drop the points within ``radius + margin`` of the target and of each human (m)."""
    nh = len(humans)
    if points.shape[0] == 0 or (target is None and nh == 0):
        return points
    j = 0 if target is None else 1
    n = nh + j
    c = np.empty((2, n))  # centres, target first
    r2 = np.empty(n)
    if target is not None:
        c[0, 0], c[1, 0] = target.x, target.y
        rt = target.radius + (margin_m if target_margin_m is None else target_margin_m)
        r2[0] = rt * rt
    if nh:
        c[:, j:] = np.asarray(humans.positions, float).T
        rh = np.asarray(humans.radii, float) + margin_m
        np.multiply(rh, rh, out=r2[j:])
    dx = points[:, 0, None] - c[0]
    dx *= dx
    dy = points[:, 1, None] - c[1]
    dy *= dy
    dx += dy  # squared distances (M, n), the same rounding as dx * dx + dy * dy
    near = dx <= r2
    return points[~near.any(axis=1)]


def dbscan(points: FloatArray, eps: float, min_samples: int, backend: DbscanBackend = "kdtree") -> IntArray:
    """DBSCAN labels of ``points`` (M, 2); ``-1`` is noise. Identical to
    ``sklearn.cluster.DBSCAN(eps, min_samples).fit_predict(points)``.

    sklearn visits points in index order and grows each cluster from its first unlabelled
    core point; a border point keeps the label of the first cluster that reaches it.
    Equivalently: clusters are the connected components of core points (core-core edges
    within eps), numbered by their smallest member index, and a border point takes the
    smallest label among its core neighbours.
    """
    n = int(points.shape[0])
    if n == 0:
        return np.zeros(0, np.int64)
    if backend == "sklearn":
        from sklearn.cluster import DBSCAN

        return DBSCAN(eps=eps, min_samples=min_samples).fit_predict(points).astype(np.int64)
    if n <= _DENSE_MAX:
        pts = np.ascontiguousarray(points, dtype=float)
        labels = np.empty(n, np.int64)
        _kernels.dbscan_dense(pts[:, 0].copy(), pts[:, 1].copy(), eps * eps, int(min_samples), labels)
        return labels
    pairs = cKDTree(points).query_pairs(eps, output_type="ndarray")
    i, j = pairs[:, 0], pairs[:, 1]
    deg = np.bincount(i, minlength=n) + np.bincount(j, minlength=n) + 1  # itself included
    core = deg >= min_samples
    labels = np.full(n, -1, np.int64)
    if not core.any():
        return labels
    cc = core[i] & core[j]
    core_idx = np.flatnonzero(core)
    comp = _components(n, i[cc], j[cc])[core_idx]
    # roots are the smallest core index of each component: numbering them in increasing
    # order is sklearn's numbering (clusters grown from the lowest unlabelled core point)
    labels[core_idx] = np.unique(comp, return_inverse=True)[1].reshape(-1)
    # border points: smallest label among core neighbours
    border = ~core
    for a, b in ((i, j), (j, i)):
        sel = border[a] & core[b]
        if sel.any():
            cand = np.full(n, np.iinfo(np.int64).max, np.int64)
            np.minimum.at(cand, a[sel], labels[b[sel]])
            hit = border & (cand != np.iinfo(np.int64).max)
            labels[hit] = np.where(labels[hit] < 0, cand[hit], np.minimum(labels[hit], cand[hit]))
    return labels


def _dbscan_dense_numpy(points: FloatArray, eps: float, min_samples: int) -> IntArray:
    """:func:`dbscan` on a dense (n, n) neighbourhood matrix: a handful of whole-matrix
    numpy operations and no edge lists (the <= 400-point scans of a 2D LiDAR). The definition of
    the compiled kernel :func:`followbench_planners.common._kernels.dbscan_dense`, which
    :func:`dbscan` runs (the same labels; tests/planners/test_perf_equivalence.py).

    Labels are propagated on ``m[j, i]`` = "j is a core neighbour of i": a core point's
    label converges to the smallest core index of its component (min-label propagation
    with pointer jumping: labels only decrease and always name a member of the component,
    so the fixpoint is the component's smallest index), and a border point's label to
    the smallest such root among its core neighbours (sklearn's "first cluster that
    reaches it"). Index ``n`` is a sentinel (no core neighbour: noise)."""
    n = int(points.shape[0])
    x, y = points[:, 0], points[:, 1]
    d2 = x[:, None] - x
    d2 *= d2
    dy = y[:, None] - y
    dy *= dy
    d2 += dy  # dx*dx + dy*dy: the same expression (and rounding) as the edge-list path
    adj = d2 <= eps * eps  # symmetric, diagonal set (every point is its own neighbour)
    core = adj.sum(axis=0) >= min_samples
    if not core.any():
        return np.full(n, -1, np.int64)
    m = adj & core[:, None]
    lab = np.empty(n + 1, np.int64)
    lab[n] = n
    first = m.argmax(axis=0)  # smallest core neighbour (itself for a core point)
    lab[:n] = np.where(m[first, np.arange(n)], first, n)
    while True:
        while True:  # pointer jumping; labels never increase, so equal sums = no change
            nxt = lab[lab]
            if nxt.sum() == lab.sum():
                break
            lab = nxt
        low = np.where(m, lab[:n, None], n).min(axis=0)
        if not (low != lab[:n]).any():
            break
        lab[:n] = low
    lab = lab[:n]
    root = lab == np.arange(n)  # only core points are roots
    # clusters numbered in order of their smallest core point (sklearn's numbering)
    num = np.empty(n + 1, np.int64)
    np.add.accumulate(root, dtype=np.int64, out=num[:n])
    num -= 1
    num[n] = -1
    return num[lab]


def _components(n: int, a: IntArray, b: IntArray) -> IntArray:
    """Connected components of the graph on ``n`` nodes with edges (a, b): each node's
    smallest reachable node index. Vectorised hooking + pointer jumping (a numpy
    Shiloach-Vishkin); scipy's ``connected_components`` costs ~0.25 ms in sparse-matrix
    set-up for a 50-point scan."""
    root = np.arange(n)
    if a.size == 0:
        return root
    while True:
        ra, rb = root[a], root[b]
        diff = ra != rb
        if not diff.any():
            return root
        lo = np.minimum(ra[diff], rb[diff])
        hi = np.maximum(ra[diff], rb[diff])
        np.minimum.at(root, hi, lo)  # hook the larger root under the smaller
        while True:  # pointer jumping to the roots
            nxt = root[root]
            if np.array_equal(nxt, root):
                break
            root = nxt


def min_area_rectangles(points: FloatArray, labels: IntArray, min_size_m: float = 0.05) -> FloatArray:
    """Minimum-area rectangle of each cluster ``0..K-1``, shape (K, 4, 2), counter-clockwise.

    shapely's ``minimum_rotated_rectangle`` (GEOS ``MinimumAreaRectangle``: convex hull +
    rotating calipers in C), vectorised over the clusters. Each cluster is handed to GEOS
    as a LineString through its points: about 4x cheaper to build than a MultiPoint, with
    the same convex hull and so the same rectangle. A degenerate cluster (collinear
    points: a wall seen edge-on, or any straight wall of an exact simulated scan) gives a
    segment or a point; it is thickened to a rectangle ``min_size_m`` wide so that every
    obstacle is a polygon. GEOS does ~20 us of the work on a 5-cluster scan; the numpy
    around it is kept to a dozen calls.
    """
    if labels.size == 0:
        return np.zeros((0, 4, 2))
    k = int(labels.max()) + 1
    if k <= 0:
        return np.zeros((0, 4, 2))
    sel = labels >= 0
    lab = labels[sel]
    pts = points[sel]
    if lab.shape[0] > 1 and bool((lab[1:] < lab[:-1]).any()):  # DBSCAN numbers in scan order: mostly sorted
        order = np.argsort(lab, kind="stable")
        lab = lab[order]
        pts = pts[order]
    if int(np.bincount(lab, minlength=k).min()) >= 2:
        geoms = shapely.linestrings(pts, indices=lab)
    else:  # a one-point cluster is no LineString
        geoms = shapely.multipoints(pts, indices=lab)
    rects = shapely.minimum_rotated_rectangle(geoms)
    # one coordinate read for all: a rectangle has 5 (closed ring), a segment 2, a point 1
    xy, idx = shapely.get_coordinates(rects, return_index=True)
    if xy.shape[0] == 5 * k:
        out = xy.reshape(k, 5, 2)[:, :4].copy()
    else:
        cnt = np.bincount(idx, minlength=k)
        end = np.cumsum(cnt)
        start = end - cnt
        poly = cnt == 5
        out = np.empty((k, 4, 2))
        out[poly] = xy[start[poly, None] + _ARANGE4]
        # segments / points: first and last vertex of each (thin rectangles are counter-clockwise)
        thin = ~poly
        out[thin] = _thin_rectangles(xy[start[thin]], xy[end[thin] - 1], min_size_m)
    # counter-clockwise
    e = out[:, 1:3] - out[:, 0:2]  # e[:, 0] = v1 - v0, e[:, 1] = v2 - v1
    cw = e[:, 0, 0] * e[:, 1, 1] < e[:, 0, 1] * e[:, 1, 0]
    # collapsed: GEOS can return a polygon of (near) zero width for collinear points; thickened
    sq = e * e
    flat = np.minimum(sq[:, 0, 0] + sq[:, 0, 1], sq[:, 1, 0] + sq[:, 1, 1]) < (_FLAT_FRACTION * min_size_m) ** 2
    if flat.any():
        out[flat] = _unflatten(out[flat], min_size_m)
        cw &= ~flat
    if cw.any():
        out[cw] = out[cw][:, ::-1]
    return out


#: A rectangle with an edge shorter than this fraction of ``min_size_m`` is a collapsed segment (GEOS
#: returns widths of ~1e-9 m, not 0, for collinear points that are not exactly collinear in floats).
_FLAT_FRACTION = 0.1


def _unflatten(rects: FloatArray, width: float) -> FloatArray:
    """Zero-area rectangles (R, 4, 2) as the thin rectangles of their longer edge (v0->v1 or v1->v2)."""
    e01 = rects[:, 1] - rects[:, 0]
    e12 = rects[:, 2] - rects[:, 1]
    long01 = np.hypot(e01[:, 0], e01[:, 1]) >= np.hypot(e12[:, 0], e12[:, 1])
    a = np.where(long01[:, None], rects[:, 0], rects[:, 1])
    b = np.where(long01[:, None], rects[:, 1], rects[:, 2])
    return _thin_rectangles(a, b, width)


_ARANGE4 = np.arange(4)


def _thin_rectangles(a: FloatArray, b: FloatArray, width: float) -> FloatArray:
    """Rectangles (K, 4, 2) ``width`` wide around segments a -> b (K, 2), counter-clockwise,
    at least ``width`` long (a point becomes a ``width`` square)."""
    d = b - a
    n = np.hypot(d[:, 0], d[:, 1])
    if bool((n > 1e-12).all()):
        u = d / n[:, None]
    else:  # a point has no direction: take +x
        u = np.where(n[:, None] > 1e-12, d / np.maximum(n, 1e-12)[:, None], np.array([1.0, 0.0]))
    short = n < width
    if short.any():  # lengthened to ``width`` about its middle
        c = 0.5 * (a + b)
        a = np.where(short[:, None], c - 0.5 * width * u, a)
        b = np.where(short[:, None], c + 0.5 * width * u, b)
    half = 0.5 * width
    nrm = np.empty_like(u)  # the left normal, half the width long
    nrm[:, 0] = u[:, 1] * -half
    nrm[:, 1] = u[:, 0] * half
    out = np.empty((a.shape[0], 4, 2))
    np.subtract(a, nrm, out=out[:, 0])
    np.subtract(b, nrm, out=out[:, 1])
    np.add(b, nrm, out=out[:, 2])
    np.add(a, nrm, out=out[:, 3])
    return out


def beam_intrusion(
    rects: FloatArray, origin: FloatArray, points: FloatArray, labels: IntArray, erode_m: float = 0.035
) -> tuple[FloatArray, BoolArray]:
    """How far the scan's free space reaches into each rectangle: :func:`_beam_intrusion_numpy`
    (the definition, documented there), computed number for number by the compiled kernel
    :func:`followbench_planners.common._kernels.beam_intrusion`."""
    k = int(rects.shape[0])
    depth = np.zeros(k)
    contains = np.zeros(k, bool)
    if k == 0 or labels.shape[0] == 0:
        return depth, contains
    a = np.asarray(origin, float)
    _kernels.beam_intrusion(
        kernel_array(rects), float(a[0]), float(a[1]), kernel_array(points), kernel_array(labels, np.int64),
        float(erode_m), depth, contains,
    )  # fmt: skip
    return depth, contains


def _beam_intrusion_numpy(
    rects: FloatArray, origin: FloatArray, points: FloatArray, labels: IntArray, erode_m: float = 0.035
) -> tuple[FloatArray, BoolArray]:
    """How far the scan's free space reaches into each rectangle.

    ``rects`` (K, 4, 2) rectangles (corner 0, edges 0->1 and 0->3), ``origin`` (2,) the sensor,
    ``points`` (M, 2) scan end points and ``labels`` (M,) the rectangle each belongs to (``-1``:
    none). The beam origin -> point is free space up to the point, so it may only touch its own
    obstacle at its end. Returns, per rectangle, the longest length (m) of one of its points'
    beams inside the rectangle shrunk by ``erode_m`` on every side (K,), and whether the
    rectangle contains the origin (K,). Shrinking keeps the test independent of the incidence
    angle for the thickened rectangles of straight walls (``min_size_m`` = 5 cm wide: thinner
    than twice ``erode_m``, so never intruded) and of rounding at the faces; a clear rectangle of
    a convex obstacle has its points on the faces toward the sensor (intrusion 0). One
    Liang-Barsky clip per point in its rectangle's frame, vectorised over the points."""
    k = int(rects.shape[0])
    if k == 0 or labels.shape[0] == 0:
        return np.zeros(k), np.zeros(k, bool)
    a = np.asarray(origin, float)
    o = rects[:, 0]  # (K, 2)
    axes = rects[:, (1, 3)] - o[:, None, :]  # (K, 2, 2): edges 0->1 and 0->3
    lens = np.sqrt((axes * axes).sum(axis=2))  # (K, 2)
    axes /= np.maximum(lens, 1e-12)[:, :, None]
    ao = np.einsum("kij,kj->ki", axes, a - o)  # the origin in each rectangle's frame, m
    contains = ((ao >= 0.0) & (ao <= lens)).all(axis=1)
    sel = labels >= 0
    lab, pts = (labels, points) if sel.all() else (labels[sel], points[sel])
    if lab.shape[0] == 0:
        return np.zeros(k), contains
    c0 = ao[lab]  # (N, 2): beam start (the origin), per point in its rectangle's frame
    d = np.einsum("nij,nj->ni", axes[lab], pts - o[lab]) - c0  # beam direction (end - start)
    d[np.abs(d) < 1e-12] = 1e-12  # parallel to a slab: +-inf entry/exit, decided by the start
    l0 = (erode_m - c0) / d
    l1 = (lens[lab] - erode_m - c0) / d
    lam_in = np.maximum(np.minimum(l0, l1).max(axis=1), 0.0)
    lam_out = np.minimum(np.maximum(l0, l1).min(axis=1), 1.0)
    inside = np.maximum(lam_out - lam_in, 0.0) * np.hypot(pts[:, 0] - a[0], pts[:, 1] - a[1])
    inside[(lens < 2.0 * erode_m).any(axis=1)[lab]] = 0.0  # thinner than the erosion: nothing inside
    out = np.zeros(k)
    np.maximum.at(out, lab, inside)
    return out, contains


def _angular_order(points: FloatArray, origin: FloatArray) -> IntArray:
    """Indices of ``points`` by bearing from ``origin``, starting after the widest angular gap
    (so a cluster that wraps past +-pi stays in one piece of the order)."""
    ang = np.arctan2(points[:, 1] - origin[1], points[:, 0] - origin[0])
    order = np.argsort(ang, kind="stable")
    a = ang[order]
    gaps = np.diff(np.concatenate((a, a[:1] + 2.0 * np.pi)))
    start = (int(np.argmax(gaps)) + 1) % a.shape[0]
    return np.roll(order, -start)


def _chord_distances(pts: FloatArray) -> FloatArray:
    """Distance (m) of each point of an ordered run from the chord between its first and last
    point (from the first point when the run closes on itself)."""
    a, b = pts[0], pts[-1]
    ab = b - a
    n = math.hypot(float(ab[0]), float(ab[1]))
    if n > 1e-9:
        return np.abs(ab[0] * (pts[:, 1] - a[1]) - ab[1] * (pts[:, 0] - a[0])) / n
    return np.hypot(pts[:, 0] - a[0], pts[:, 1] - a[1])


def _straight_runs(order: IntArray, points: FloatArray, straight_m: float) -> list[IntArray]:
    """Split an ordered run of point indices at its corners (iterative end-point fit: at the
    point farthest from the chord, recursively) into runs whose points all lie within
    ``straight_m`` of their chord; consecutive runs share their corner point."""
    out: list[IntArray] = []
    stack = [order]
    while stack:
        idx = stack.pop()
        if idx.shape[0] < 3:
            out.append(idx)
            continue
        d = _chord_distances(points[idx])
        if float(d.max()) <= straight_m:
            out.append(idx)
            continue
        k = int(np.argmax(d[1:-1])) + 1
        stack.append(idx[k:])  # popped second: ``out`` stays in bearing order
        stack.append(idx[: k + 1])
    return out


def _aligned_fit(
    pts: FloatArray, direction: FloatArray, origin: FloatArray, min_size_m: float, erode_m: float = 0.035
) -> tuple[FloatArray, float, bool]:
    """The bounding rectangle (4, 2), counter-clockwise, of ``pts`` with edges along the unit
    vector ``direction`` and its normal (at least ``min_size_m`` each way), with its
    :func:`beam_intrusion` for these points (longest beam inside, m) and whether it contains the
    origin: computed in the rectangle's own frame, where it is an axis-aligned box."""
    e = np.array([[direction[0], direction[1]], [-direction[1], direction[0]]])  # rows: e1, e2
    ab = pts @ e.T  # (N, 2) coordinates
    lo, hi = ab.min(axis=0), ab.max(axis=0)
    short = hi - lo < min_size_m
    if short.any():
        mid = 0.5 * (lo + hi)
        lo = np.where(short, mid - 0.5 * min_size_m, lo)
        hi = np.where(short, mid + 0.5 * min_size_m, hi)
    box = np.array([[lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]]])
    rect = box @ e
    c0 = e @ np.asarray(origin, float)
    contains = bool(((c0 >= lo) & (c0 <= hi)).all())
    if bool((hi - lo < 2.0 * erode_m).any()):
        return rect, 0.0, contains
    d = ab - c0
    d[np.abs(d) < 1e-12] = 1e-12
    l0 = (lo + erode_m - c0) / d
    l1 = (hi - erode_m - c0) / d
    lam_in = np.maximum(np.minimum(l0, l1).max(axis=1), 0.0)
    lam_out = np.minimum(np.maximum(l0, l1).min(axis=1), 1.0)
    depth = float((np.maximum(lam_out - lam_in, 0.0) * np.hypot(d[:, 0], d[:, 1])).max())
    return rect, depth, contains


def _run_direction(pts: FloatArray) -> tuple[FloatArray, float]:
    """Unit chord direction of an ordered run and its length (m)."""
    d = pts[-1] - pts[0]
    n = math.hypot(float(d[0]), float(d[1]))
    return (d / n if n > 1e-12 else np.array([1.0, 0.0])), n


def split_clusters(
    points: FloatArray,
    labels: IntArray,
    rects: FloatArray,
    origin: FloatArray,
    *,
    depth_m: float = 0.25,
    straight_m: float = 0.05,
    min_size_m: float = 0.05,
) -> tuple[IntArray, FloatArray]:
    """Replace the rectangles that are not clear of the scan's free space.

    ``points`` (M, 2) with DBSCAN ``labels`` (M,) and their rectangles ``rects`` (K, 4, 2)
    (:func:`min_area_rectangles`); ``origin`` the sensor position. A rectangle is clear when it
    does not contain the origin and no beam to one of its points runs more than ``depth_m``
    inside it (:func:`beam_intrusion`). A cluster that is not clear is ordered by bearing, cut
    at its corners into straight runs (:func:`_straight_runs`: each face of a wall or a box),
    and consecutive runs are merged again as long as the rectangle of the merged points,
    aligned with the longest run among them, stays clear. So the two faces of a box seen across
    its corner become the box again (GEOS may return the equal-area rectangle along the
    diagonal, half of it free space in front of the faces), while an L-shaped wall seen from
    inside its corner, or a U-shaped room around the robot, stays one thin rectangle per wall
    (:func:`_aligned_fit`).
    Returns the new labels (each point in the first piece that holds it; clusters in their
    order, a replaced one by its pieces in bearing order) and rectangles. Clear clusters cost
    one vectorised test over the points; only the others are ordered, cut and merged."""
    depth, contains = beam_intrusion(rects, origin, points, labels)
    bad = (depth > depth_m) | contains
    if not bad.any():
        return labels, rects
    pieces_of: dict[int, list[tuple[IntArray, FloatArray]]] = {}
    for c in np.flatnonzero(bad).tolist():
        members = np.flatnonzero(labels == c)
        ordered = members[_angular_order(points[members], origin)]
        runs = _straight_runs(ordered, points, straight_m)
        pieces: list[tuple[IntArray, FloatArray]] = []
        group, best_dir, best_len = runs[0], *_run_direction(points[runs[0]])
        rect = _aligned_fit(points[group], best_dir, origin, min_size_m)[0]
        for run in runs[1:]:
            d, n = _run_direction(points[run])
            cand = np.concatenate((group, run[1:]))
            cdir = d if n > best_len else best_dir
            crect, dep, ins = _aligned_fit(points[cand], cdir, origin, min_size_m)
            if dep <= depth_m and not ins:
                group, rect = cand, crect
                if n > best_len:
                    best_dir, best_len = d, n
            else:
                pieces.append((group, rect))
                group, best_dir, best_len = run, d, n
                rect = _aligned_fit(points[group], best_dir, origin, min_size_m)[0]
        pieces.append((group, rect))
        pieces_of[c] = pieces
    new_labels = np.full(labels.shape[0], -1, np.int64)
    out: list[FloatArray] = []
    for c in range(int(rects.shape[0])):
        if c not in pieces_of:
            new_labels[labels == c] = len(out)
            out.append(rects[c])
            continue
        for idx, rect in pieces_of[c]:
            free = idx[new_labels[idx] < 0]
            new_labels[free] = len(out)
            out.append(rect)
    return new_labels, np.stack(out)


def polygon_distances(p: FloatArray, polygons: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Distance from point ``p`` (2,) to each polygon's boundary (K,) and the closest
    boundary points (K, 2); the distance is 0 for a point inside (convex polygons).

    Written on contiguous x and y planes (K, E) with in-place operations: about 25 numpy
    calls on tiny arrays, whose per-call overhead (~0.5 us each) is the whole cost."""
    k, e = int(polygons.shape[0]), int(polygons.shape[1]) if polygons.ndim == 3 else 0
    if k == 0:
        return np.zeros(0), np.zeros((0, 2))
    nxt = _NEXT_VERTEX.get(e)
    if nxt is None:
        nxt = _NEXT_VERTEX[e] = np.arange(1, e + 1) % e
    px, py = float(p[0]), float(p[1])
    c = polygons.transpose(2, 0, 1).copy()  # (2, K, E): contiguous x and y planes
    ab = c[:, :, nxt]
    ab -= c
    ax, ay = c[0], c[1]
    abx, aby = ab[0], ab[1]
    apx = px - ax
    apy = py - ay
    den = abx * abx
    den += aby * aby
    np.maximum(den, 1e-12, out=den)
    t = apx * abx
    t += apy * aby
    t /= den
    np.maximum(t, 0.0, out=t)
    np.minimum(t, 1.0, out=t)
    q = ab * t
    q += c  # closest point of each edge
    d = np.hypot(q[0] - px, q[1] - py)
    ei = d.argmin(axis=1)
    rows = _arange(k)
    closest = q[:, rows, ei].T
    cross = abx * apy
    cross -= aby * apx
    dist = d[rows, ei]
    dist[cross.min(axis=1) >= 0] = 0.0  # inside (counter-clockwise convex polygon)
    return dist, closest


def rectangle_distances(p: FloatArray, rects: FloatArray) -> tuple[FloatArray, FloatArray]:
    """:func:`polygon_distances` for rectangles (K, 4, 2), such as :func:`min_area_rectangles`
    makes: distance from ``p`` (2,) to each rectangle (0 inside) and the closest point of
    each (K, 2); for a point inside, the closest point is ``p`` itself (polygon_distances
    gives the nearest boundary point there).

    In the rectangle's frame (corner 0, edges 0->1 and 0->3) the closest point is the
    clamped coordinates: one evaluation per rectangle instead of four edges. It agrees with
    polygon_distances to ~1e-16 m (the rectangles' edges are orthogonal to rounding).
    Plain floats (measured 5 us for 5 rectangles and 12 us for 12, against 11 and 29 us for a
    plain-float edge loop and ~20 us for polygon_distances' numpy); numpy beyond
    ``_SCALAR_MAX_RECTS``, where it is the faster."""
    k = int(rects.shape[0])
    if k == 0:
        return np.zeros(0), np.zeros((0, 2))
    px, py = float(p[0]), float(p[1])
    if k > _SCALAR_MAX_RECTS:
        o, u, v = rects[:, 0], rects[:, 1] - rects[:, 0], rects[:, 3] - rects[:, 0]
        d = np.array([px, py]) - o
        s = (d * u).sum(axis=1) / np.maximum((u * u).sum(axis=1), 1e-300)
        t = (d * v).sum(axis=1) / np.maximum((v * v).sum(axis=1), 1e-300)
        inside = (s >= 0.0) & (s <= 1.0) & (t >= 0.0) & (t <= 1.0)
        s, t = np.clip(s, 0.0, 1.0), np.clip(t, 0.0, 1.0)
        q = o + s[:, None] * u + t[:, None] * v
        return np.where(inside, 0.0, np.hypot(q[:, 0] - px, q[:, 1] - py)), np.where(inside[:, None], (px, py), q)
    hypot = math.hypot
    dist: list[float] = []
    closest: list[tuple[float, float]] = []
    for (x0, y0), (x1, y1), _, (x3, y3) in rects.tolist():
        ux, uy, vx, vy = x1 - x0, y1 - y0, x3 - x0, y3 - y0
        dx, dy = px - x0, py - y0
        s = (dx * ux + dy * uy) / ((ux * ux + uy * uy) or 1e-300)
        t = (dx * vx + dy * vy) / ((vx * vx + vy * vy) or 1e-300)
        inside = 0.0 <= s <= 1.0 and 0.0 <= t <= 1.0
        s = 0.0 if s < 0.0 else (1.0 if s > 1.0 else s)
        t = 0.0 if t < 0.0 else (1.0 if t > 1.0 else t)
        qx, qy = x0 + s * ux + t * vx, y0 + s * uy + t * vy
        if inside:
            dist.append(0.0)
            closest.append((px, py))
        else:
            dist.append(hypot(qx - px, qy - py))
            closest.append((qx, qy))
    return np.array(dist), np.array(closest)


#: Up to this many rectangles :func:`rectangle_distances` runs in Python floats.
_SCALAR_MAX_RECTS = 24


_NEXT_VERTEX: dict[int, IntArray] = {}
_ARANGE: dict[int, IntArray] = {}


def _arange(n: int) -> IntArray:
    a = _ARANGE.get(n)
    if a is None:
        a = _ARANGE[n] = np.arange(n)
        a.flags.writeable = False
    return a


class ObstacleExtractor:
    """Scan -> :class:`Obstacles`: world points, people removed, DBSCAN, rectangles.

    ``eps_m``/``min_samples``: DBSCAN parameters (released SFM: 0.5 / 3); ``margin_m``:
    points within ``r + margin`` of a visible human or the target are removed (released
    target mask: r + 0.2 m); ``min_points_to_cluster``: below this many points nothing
    is clustered (released ``scan_box``: 4); ``split``: split clusters whose rectangle is not
    clear of the scan's free space (:func:`split_clusters`; needs the sensor ``origin`` in
    :meth:`cluster`), ``False`` = one rectangle per cluster as released.
    """

    def __init__(
        self,
        eps_m: float = 0.5,
        min_samples: int = 3,
        margin_m: float = 0.2,
        backend: DbscanBackend = "kdtree",
        min_points_to_cluster: int = 4,
        split: bool = True,
    ) -> None:
        if not (math.isfinite(eps_m) and eps_m > 0):
            raise ValueError(f"eps_m must be positive, got {eps_m!r}")
        self.eps_m = float(eps_m)
        self.min_samples = int(min_samples)
        self.margin_m = float(margin_m)
        self.backend: DbscanBackend = backend
        self.min_points_to_cluster = int(min_points_to_cluster)
        self.split = bool(split)
        _kernels.warm_up()  # compiled (or loaded from numba's cache) here, once per process, not in plan()

    def points(self, scan: LidarScan, robot: RobotState, target: Person | None, humans: People) -> FloatArray:
        """World-frame scan points with the target's and humans' points removed."""
        return remove_people_points(scan_points_world(scan, robot), target, humans, self.margin_m)

    def cluster(self, points: FloatArray, origin: FloatArray | None = None) -> Obstacles:
        """DBSCAN + rectangles of already-filtered world points; with the sensor position
        ``origin`` (2,) and ``split``, non-convex clusters are split (:func:`split_clusters`)."""
        pts = readonly(points)
        if pts.shape[0] < self.min_points_to_cluster:
            return Obstacles(
                points=pts,
                labels=readonly(np.full(pts.shape[0], -1), np.int64),
                polygons=_EMPTY_POLYS,
                centres=_EMPTY_PTS,
            )
        labels = dbscan(pts, self.eps_m, self.min_samples, self.backend)
        polys = min_area_rectangles(pts, labels)
        if self.split and origin is not None and polys.shape[0]:
            labels, polys = split_clusters(pts, labels, polys, np.asarray(origin, float))
        if polys.shape[0]:
            # the vertex mean (bit-identical to polys.mean(axis=1)) without the reduction's overhead
            centres = polys[:, 0] + polys[:, 1]
            centres += polys[:, 2]
            centres += polys[:, 3]
            centres *= 0.25
        else:
            centres = _EMPTY_PTS
        labels.flags.writeable = False  # fresh arrays: frozen in place, not copied
        polys.flags.writeable = False
        centres.flags.writeable = False
        return Obstacles(points=pts, labels=labels, polygons=polys, centres=centres)

    def __call__(self, scan: LidarScan, robot: RobotState, target: Person | None, humans: People) -> Obstacles:
        return self.cluster(self.points(scan, robot, target, humans), origin=np.array([robot.x, robot.y]))
