"""Vectorised 2D geometry primitives for the reference simulator.

All functions take and return ``float64`` numpy arrays; lengths are in metres, angles in
radians (world frame: x right, y up, counter-clockwise). Nothing here loops over beams,
segments or agents in Python.

Conventions:

* a *segment array* has shape (M, 2, 2): ``segs[m, 0]`` is the start point ``a``,
  ``segs[m, 1]`` the end point ``b``;
* a *circle array* has shape (C, 3): centre x, centre y, radius;
* intersection tests are *closed*: touching counts as intersecting (the semantics of
  ``shapely.intersects``), with no tolerance beyond floating-point rounding.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from followbench.types import BoolArray, FloatArray

__all__ = [
    "point_segment_distances",
    "points_in_polygons",
    "polygon_problem",
    "polygon_segments",
    "ray_circle_hits",
    "ray_segment_hits",
    "rect_corners",
    "rect_disks_intersect",
    "rect_polygons_intersect",
    "rect_segments_intersect",
    "segments_intersect",
]


# --------------------------------------------------------------------------- construction


def polygon_segments(vertices: Sequence[Sequence[float]] | FloatArray) -> FloatArray:
    """The closed edge list of a polygon, shape (n, 2, 2): edge k runs from vertex k to
    vertex k+1 (mod n). ``vertices`` is (n, 2), not closed (the first vertex is not
    repeated)."""
    v = np.asarray(vertices, dtype=np.float64).reshape(-1, 2)
    return np.stack((v, np.roll(v, -1, axis=0)), axis=1)


def polygon_problem(vertices: Sequence[Sequence[float]]) -> str | None:
    """What is wrong with a polygon's vertex list, or ``None`` if it is a valid simple
    polygon: fewer than 3 vertices, a non-finite vertex, zero area, or self-intersection
    (checked with shapely; not for the hot path)."""
    import shapely

    v = np.asarray(vertices, dtype=np.float64)
    if v.ndim != 2 or v.shape[1] != 2:
        return "vertices must be (x, y) pairs"
    if v.shape[0] < 3:
        return f"polygon needs at least 3 vertices, got {v.shape[0]}"
    bad = ~np.isfinite(v).all(axis=1)
    if bad.any():
        k = int(np.argmax(bad))
        what = "NaN" if np.isnan(v[k]).any() else "infinite"
        return f"vertex {k} is {what}"
    x, y = v[:, 0], v[:, 1]
    area = 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))
    ring = shapely.LinearRing(v)
    if not ring.is_simple and not _all_collinear(v):
        return "polygon is self-intersecting"
    if abs(area) <= 1e-12:
        return "polygon has zero area"
    return None


def _all_collinear(v: FloatArray) -> bool:
    d = v[1:] - v[0]
    return bool(np.all(np.abs(d[:, 0] * d[-1, 1] - d[:, 1] * d[-1, 0]) <= 1e-12))


# --------------------------------------------------------------------------- rays


def ray_segment_hits(origin: FloatArray, dirs: FloatArray, segs: FloatArray) -> FloatArray:
    """Distance along each ray to each segment, shape (B, M); ``inf`` where it misses.

    ``origin`` (2,), ``dirs`` (B, 2) unit vectors, ``segs`` (M, 2, 2). Exact line
    intersection: ray ``p + t d`` (t >= 0) meets segment ``a + s (b - a)`` (0 <= s <= 1).
    Rays parallel to a segment never hit it (a collinear overlap has zero width).
    """
    a = segs[:, 0, :] - origin  # (M, 2)
    e = segs[:, 1, :] - segs[:, 0, :]
    dx, dy = dirs[:, 0:1], dirs[:, 1:2]  # (B, 1)
    denom = dx * e[:, 1] - dy * e[:, 0]  # cross(d, e), (B, M)
    t_num = a[:, 0] * e[:, 1] - a[:, 1] * e[:, 0]  # cross(a, e), (M,)
    s_num = a[:, 0] * dy - a[:, 1] * dx  # cross(a, d), (B, M)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = t_num / denom
        s = s_num / denom
    ok = (denom != 0.0) & (t >= 0.0) & (s >= 0.0) & (s <= 1.0)
    return np.where(ok, t, np.inf)


def ray_circle_hits(origin: FloatArray, dirs: FloatArray, circles: FloatArray) -> FloatArray:
    """Distance along each ray to the first point of each disk, shape (B, C); ``inf``
    where it misses. A tangent ray (grazing) hits. A ray starting inside a disk hits at 0.
    """
    f = circles[:, :2] - origin  # (C, 2)
    r2 = circles[:, 2] ** 2
    tca = dirs @ f.T  # (B, C)
    d2 = (f * f).sum(axis=1) - tca * tca  # squared distance from the centre to the ray line
    disc = r2 - d2
    inside = (f * f).sum(axis=1) <= r2
    with np.errstate(invalid="ignore"):
        t = tca - np.sqrt(disc)
    hit = (disc >= 0.0) & (t >= 0.0)
    t = np.where(hit, t, np.inf)
    return np.where(inside, 0.0, t)


# --------------------------------------------------------------------------- distances


def point_segment_distances(points: FloatArray, segs: FloatArray) -> FloatArray:
    """Euclidean distance from each point to each segment, shape (P, M)."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    a = segs[:, 0, :]
    e = segs[:, 1, :] - a
    ee = (e * e).sum(axis=1)
    ee = np.where(ee > 0.0, ee, 1.0)
    ap_x = p[:, 0:1] - a[:, 0]
    ap_y = p[:, 1:2] - a[:, 1]
    s = np.clip((ap_x * e[:, 0] + ap_y * e[:, 1]) / ee, 0.0, 1.0)
    qx = ap_x - s * e[:, 0]
    qy = ap_y - s * e[:, 1]
    return np.sqrt(qx * qx + qy * qy)


def points_in_polygons(points: FloatArray, segs: FloatArray, owner: np.ndarray, n_polygons: int) -> BoolArray:
    """Even-odd point-in-polygon for P points against polygons given as their edges,
    shape (P, n_polygons). ``owner[m]`` is the polygon index of edge m. Points exactly on
    an edge may go either way; combine with a distance test where that matters."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    if segs.shape[0] == 0 or n_polygons == 0:
        return np.zeros((p.shape[0], n_polygons), dtype=bool)
    ax, ay = segs[:, 0, 0], segs[:, 0, 1]
    bx, by = segs[:, 1, 0], segs[:, 1, 1]
    py = p[:, 1:2]
    straddle = (ay > py) != (by > py)  # (P, M)
    with np.errstate(divide="ignore", invalid="ignore"):
        x_cross = ax + (py - ay) * (bx - ax) / (by - ay)
    crossing = straddle & (p[:, 0:1] < x_cross)
    if p.shape[0] == 1:
        counts1 = np.bincount(owner, weights=crossing[0], minlength=n_polygons)
        return (counts1.astype(np.int64) % 2 == 1)[None, :]
    onehot = (np.asarray(owner)[:, None] == np.arange(n_polygons)).astype(np.int64)  # (M, n_polygons)
    counts = crossing.astype(np.int64) @ onehot
    return (counts % 2) == 1


# --------------------------------------------------------------------------- rectangles


def rect_corners(x: float, y: float, theta: float, length: float, width: float) -> FloatArray:
    """Corners of an oriented rectangle centred at (x, y) with heading ``theta``,
    counter-clockwise starting front-left, shape (4, 2)."""
    hl, hw = 0.5 * length, 0.5 * width
    c, s = math.cos(theta), math.sin(theta)
    body = np.array([[hl, hw], [-hl, hw], [-hl, -hw], [hl, -hw]])
    return np.column_stack((x + c * body[:, 0] - s * body[:, 1], y + s * body[:, 0] + c * body[:, 1]))


def rect_disks_intersect(
    x: float, y: float, theta: float, length: float, width: float, circles: FloatArray
) -> BoolArray:
    """Whether the oriented rectangle (closed) intersects each closed disk, shape (C,).

    Exact: the disk centre is moved into the rectangle's frame and clamped to the box;
    the disks intersect iff that closest point is within the radius."""
    c, s = math.cos(theta), math.sin(theta)
    dx = circles[:, 0] - x
    dy = circles[:, 1] - y
    u = c * dx + s * dy
    v = -s * dx + c * dy
    hl, hw = 0.5 * length, 0.5 * width
    qu = u - np.clip(u, -hl, hl)
    qv = v - np.clip(v, -hw, hw)
    return qu * qu + qv * qv <= circles[:, 2] ** 2


def rect_segments_intersect(
    x: float, y: float, theta: float, length: float, width: float, segs: FloatArray
) -> BoolArray:
    """Whether each segment intersects the closed, solid oriented rectangle, shape (M,).

    Exact separating-axis test for two convex sets (a segment and a box): the box axes
    and the segment's normal. A segment lying inside the box intersects it."""
    c, s = math.cos(theta), math.sin(theta)
    hl, hw = 0.5 * length, 0.5 * width
    ax = segs[:, 0, 0] - x
    ay = segs[:, 0, 1] - y
    bx = segs[:, 1, 0] - x
    by = segs[:, 1, 1] - y
    au, av = c * ax + s * ay, -s * ax + c * ay
    bu, bv = c * bx + s * by, -s * bx + c * by
    sep_u = (np.minimum(au, bu) > hl) | (np.maximum(au, bu) < -hl)
    sep_v = (np.minimum(av, bv) > hw) | (np.maximum(av, bv) < -hw)
    nu, nv = -(bv - av), bu - au  # segment normal in the box frame
    sep_n = np.abs(nu * au + nv * av) > np.abs(nu) * hl + np.abs(nv) * hw
    return ~(sep_u | sep_v | sep_n)


def rect_polygons_intersect(
    x: float, y: float, theta: float, length: float, width: float, segs: FloatArray, owner: np.ndarray, n_polygons: int
) -> BoolArray:
    """Whether the oriented rectangle intersects each (solid) polygon, shape (n_polygons,).

    A polygon given by its edges intersects the box iff one of its edges meets the solid
    box (this covers a polygon inside the box) or the box lies inside the polygon (tested
    with the box centre)."""
    hit = np.zeros(n_polygons, dtype=bool)
    if segs.shape[0] == 0:
        return hit
    edge_hit = rect_segments_intersect(x, y, theta, length, width, segs)
    hit[owner[edge_hit]] = True
    inside = points_in_polygons(np.array([[x, y]]), segs, owner, n_polygons)[0]
    return hit | inside


def segments_intersect(s1: FloatArray, s2: FloatArray) -> BoolArray:
    """Whether each closed segment of ``s1`` (P, 2, 2) meets each of ``s2`` (Q, 2, 2),
    shape (P, Q). Exact orientation tests, collinear overlaps included."""
    a, b = s1[:, None, 0, :], s1[:, None, 1, :]
    c, d = s2[None, :, 0, :], s2[None, :, 1, :]

    def orient(p: FloatArray, q: FloatArray, r: FloatArray) -> FloatArray:
        return (q[..., 0] - p[..., 0]) * (r[..., 1] - p[..., 1]) - (q[..., 1] - p[..., 1]) * (r[..., 0] - p[..., 0])

    o1, o2 = orient(a, b, c), orient(a, b, d)
    o3, o4 = orient(c, d, a), orient(c, d, b)
    proper = (o1 * o2 <= 0.0) & (o3 * o4 <= 0.0)
    collinear = (o1 == 0.0) & (o2 == 0.0)
    box = (
        (np.minimum(a[..., 0], b[..., 0]) <= np.maximum(c[..., 0], d[..., 0]))
        & (np.minimum(c[..., 0], d[..., 0]) <= np.maximum(a[..., 0], b[..., 0]))
        & (np.minimum(a[..., 1], b[..., 1]) <= np.maximum(c[..., 1], d[..., 1]))
        & (np.minimum(c[..., 1], d[..., 1]) <= np.maximum(a[..., 1], b[..., 1]))
    )
    return proper & (~collinear | box)
