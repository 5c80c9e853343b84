"""Obstacle extraction from the 2D LiDAR scan.

Paper (Tab. appendixSimulator): "Static obstacles are extracted from 2D LiDAR using
DBSCAN clustering and minimum-area rectangle fitting". The released code
(``original-code-facts.md`` §4.1, §4.4) clusters the scan end points with scikit-learn's
``DBSCAN`` (MPC: eps 2.0 / min_samples 6; SFM and MPC w/ DS: eps 0.5 / min_samples 3) and
fits ``cv2.minAreaRect`` boxes; clusters centred near the target are dropped afterwards.

Here the points on the target and on every visible human (within ``r + margin`` of their
centre) are removed *before* clustering, so that humans never merge with walls into one
box (the released eps 2.0 does that) and the SFM's "skip boxes on humans" check (which
never filtered anything, facts §4.4) is not needed.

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

from followbench.types import FloatArray, IntArray, LidarScan, People, Person, RobotState, readonly

__all__ = [
    "ObstacleExtractor",
    "Obstacles",
    "dbscan",
    "min_area_rectangles",
    "polygon_distances",
    "remove_people_points",
    "scan_points_world",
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
    hit = np.isfinite(ranges) & (ranges < scan.range_max_m) & (ranges > scan.range_min_m)
    r = ranges[hit]
    a = np.asarray(scan.angles, float)[hit] + robot.theta
    return np.column_stack((robot.x + r * np.cos(a), robot.y + r * np.sin(a)))


def remove_people_points(
    points: FloatArray, target: Person | None, humans: People, margin_m: float, target_margin_m: float | None = None
) -> FloatArray:
    """Drop the points within ``radius + margin`` of the target and of each human (m)."""
    if points.shape[0] == 0:
        return points
    centres, radii = [], []
    if target is not None:
        centres.append(np.array([[target.x, target.y]]))
        radii.append(np.array([target.radius + (margin_m if target_margin_m is None else target_margin_m)]))
    if len(humans):
        centres.append(np.asarray(humans.positions, float))
        radii.append(np.asarray(humans.radii, float) + margin_m)
    if not centres:
        return points
    c = np.concatenate(centres)
    r = np.concatenate(radii)
    dx = points[:, 0, None] - c[None, :, 0]
    dy = points[:, 1, None] - c[None, :, 1]
    keep = ((dx * dx + dy * dy) > (r * r)[None, :]).all(axis=1)
    return points[keep]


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
        return _dbscan_dense(points, eps, min_samples)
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


def _dbscan_dense(points: FloatArray, eps: float, min_samples: int) -> IntArray:
    """:func:`dbscan` on a dense (n, n) neighbourhood matrix: a handful of whole-matrix
    numpy operations and no edge lists (the <= 400-point scans of a 2D LiDAR).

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
        if np.array_equal(low, lab[:n]):
            break
        lab[:n] = low
    lab = lab[:n]
    root = lab == np.arange(n)  # only core points are roots
    # clusters numbered in order of their smallest core point (sklearn's numbering)
    num = np.empty(n + 1, np.int64)
    np.cumsum(root, out=num[:n])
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
    as a LineString through its points: about 4x cheaper to build than a MultiPoint (the
    former main cost), with the same convex hull and so the same rectangle. A degenerate
    cluster (collinear points: a wall seen edge-on) gives a segment or a point; it is
    thickened to a rectangle ``min_size_m`` wide so that every obstacle is a polygon.
    """
    k = int(labels.max()) + 1 if labels.size else 0
    if k <= 0:
        return np.zeros((0, 4, 2))
    sel = labels >= 0
    lab = labels[sel]
    order = np.argsort(lab, kind="stable")
    lab = lab[order]
    pts = points[sel][order]
    if np.bincount(lab, minlength=k).min() >= 2:
        geoms = shapely.linestrings(pts, indices=lab)
    else:  # a one-point cluster is no LineString
        geoms = shapely.multipoints(pts, indices=lab)
    rects = shapely.minimum_rotated_rectangle(geoms)
    # one coordinate read for all: a rectangle has 5 (closed ring), a segment 2, a point 1
    xy, idx = shapely.get_coordinates(rects, return_index=True)
    cnt = np.bincount(idx, minlength=k)
    if bool((cnt == 5).all()):
        out = xy.reshape(k, 5, 2)[:, :4].copy()
    else:
        poly = shapely.get_type_id(rects) == 3
        starts = np.zeros(k, np.int64)
        np.cumsum(cnt[:-1], out=starts[1:])
        out = np.empty((k, 4, 2))
        if poly.any():
            out[poly] = xy[starts[poly, None] + np.arange(4)]
        # segments / points: first and last vertex of each
        thin = ~poly
        out[thin] = _thin_rectangles(xy[starts[thin]], xy[starts[thin] + cnt[thin] - 1], min_size_m)
    # counter-clockwise
    e1 = out[:, 1] - out[:, 0]
    e2 = out[:, 2] - out[:, 1]
    cw = (e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]) < 0
    if cw.any():
        out[cw] = out[cw][:, ::-1]
    return out


def _thin_rectangles(a: FloatArray, b: FloatArray, width: float) -> FloatArray:
    """Rectangles (K, 4, 2) ``width`` wide around segments a -> b (K, 2), at least
    ``width`` long (a point becomes a ``width`` square)."""
    d = b - a
    n = np.hypot(d[:, 0], d[:, 1])
    u = d / np.maximum(n, 1e-12)[:, None]
    if not bool((n > 1e-12).all()):
        u = np.where(n[:, None] > 1e-12, u, np.array([1.0, 0.0]))
    short = n < width
    if short.any():
        c = 0.5 * (a + b)
        a = np.where(short[:, None], c - 0.5 * width * u, a)
        b = np.where(short[:, None], c + 0.5 * width * u, b)
    nrm = np.empty_like(u)
    nrm[:, 0] = -u[:, 1]
    nrm[:, 1] = u[:, 0]
    nrm = nrm * 0.5 * width
    out = np.empty((a.shape[0], 4, 2))
    out[:, 0] = a - nrm
    out[:, 1] = b - nrm
    out[:, 2] = b + nrm
    out[:, 3] = a + nrm
    return out


def polygon_distances(p: FloatArray, polygons: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Distance from point ``p`` (2,) to each polygon's boundary (K,) and the closest
    boundary points (K, 2); the distance is 0 for a point inside (convex polygons)."""
    if polygons.shape[0] == 0:
        return np.zeros(0), np.zeros((0, 2))
    a = polygons
    b = np.roll(polygons, -1, axis=1)
    ab = b - a
    t = np.clip(((p - a) * ab).sum(-1) / np.maximum((ab * ab).sum(-1), 1e-12), 0.0, 1.0)
    q = a + t[..., None] * ab  # (K, E, 2)
    d = np.hypot(q[..., 0] - p[0], q[..., 1] - p[1])
    e = d.argmin(axis=1)
    rows = np.arange(polygons.shape[0])
    closest = q[rows, e]
    dist = d[rows, e]
    cross = ab[..., 0] * (p[1] - a[..., 1]) - ab[..., 1] * (p[0] - a[..., 0])
    inside = (cross >= 0).all(axis=1)
    return np.where(inside, 0.0, dist), closest


class ObstacleExtractor:
    """Scan -> :class:`Obstacles`: world points, people removed, DBSCAN, rectangles.

    ``eps_m``/``min_samples``: DBSCAN parameters (released SFM: 0.5 / 3); ``margin_m``:
    points within ``r + margin`` of a visible human or the target are removed (released
    target mask: r + 0.2 m); ``min_points_to_cluster``: below this many points nothing
    is clustered (released ``scan_box``: 4).
    """

    def __init__(
        self,
        eps_m: float = 0.5,
        min_samples: int = 3,
        margin_m: float = 0.2,
        backend: DbscanBackend = "kdtree",
        min_points_to_cluster: int = 4,
    ) -> None:
        if not (math.isfinite(eps_m) and eps_m > 0):
            raise ValueError(f"eps_m must be positive, got {eps_m!r}")
        self.eps_m = float(eps_m)
        self.min_samples = int(min_samples)
        self.margin_m = float(margin_m)
        self.backend: DbscanBackend = backend
        self.min_points_to_cluster = int(min_points_to_cluster)

    def points(self, scan: LidarScan, robot: RobotState, target: Person | None, humans: People) -> FloatArray:
        """World-frame scan points with the target's and humans' points removed."""
        return remove_people_points(scan_points_world(scan, robot), target, humans, self.margin_m)

    def cluster(self, points: FloatArray) -> Obstacles:
        """DBSCAN + rectangles of already-filtered world points."""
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
        return Obstacles(
            points=pts,
            labels=readonly(labels, np.int64),
            polygons=readonly(polys),
            centres=readonly(polys.mean(axis=1) if polys.shape[0] else _EMPTY_PTS),
        )

    def __call__(self, scan: LidarScan, robot: RobotState, target: Person | None, humans: People) -> Obstacles:
        return self.cluster(self.points(scan, robot, target, humans))
