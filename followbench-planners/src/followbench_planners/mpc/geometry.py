"""Geometry of the MPC family: convex polygons as half-spaces, and the exact signed distance
between the robot's rectangle and convex polygons, vectorised over many pairs.

Conventions: polygons are given by their vertices, counter-clockwise, shape (..., E, 2); a
polygon with fewer than ``E`` vertices repeats its last vertex (a zero-length edge, which no
function here treats as a real edge). A *point* (one vertex, repeated) is a valid degenerate
polygon: a disk of radius ``r`` is the point at its centre with the distance reduced by ``r``
(``dist(rectangle, disk) = dist(rectangle, centre) - r``).

The robot's rectangle is axis-aligned in its body frame, centred at the origin, with half
extents ``(hx, hy)`` (``RobotSpec.length_m / 2``, ``width_m / 2``).
"""

from __future__ import annotations

import numpy as np

from followbench.types import FloatArray, IntArray

__all__ = [
    "box_polygon_distance",
    "halfspaces",
    "pad_polygons",
    "point_polygon_distance",
    "points_in_polygons",
    "rect_polygon_distance",
    "to_body",
]

#: Edges shorter than this (m) are padding or degenerate: they define no half-space.
_MIN_EDGE = 1e-9


def pad_polygons(polygons: list[FloatArray] | FloatArray, max_vertices: int) -> tuple[FloatArray, IntArray]:
    """Polygons of varying vertex counts as one (K, max_vertices, 2) array, each padded by
    repeating its last vertex, and the vertex counts (K,). A polygon with more vertices than
    ``max_vertices`` raises ValueError (the perception's convex pieces are rectangles; a caller
    with larger polygons sets a larger ``max_vertices``)."""
    if isinstance(polygons, np.ndarray) and polygons.ndim == 3:
        k, e = int(polygons.shape[0]), int(polygons.shape[1])
        if e > max_vertices:
            raise ValueError(f"polygons have {e} vertices, more than max_vertices={max_vertices}")
        out = np.empty((k, max_vertices, 2))
        out[:, :e] = polygons
        if e < max_vertices:
            out[:, e:] = polygons[:, e - 1 : e]
        return out, np.full(k, e, np.int64)
    polys = [np.asarray(p, float).reshape(-1, 2) for p in polygons]
    out = np.empty((len(polys), max_vertices, 2))
    counts = np.empty(len(polys), np.int64)
    for i, p in enumerate(polys):
        n = p.shape[0]
        if n == 0 or n > max_vertices:
            raise ValueError(f"polygon {i} has {n} vertices; expected 1..{max_vertices}")
        out[i, :n] = p
        out[i, n:] = p[-1]
        counts[i] = n
    return out, counts


def halfspaces(verts: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Half-space form ``{x : A x <= b}`` of counter-clockwise convex polygons (..., E, 2)
    (padded by repeating the last vertex): ``A`` (..., E, 2) the unit outward normals of the
    edges k -> k+1, ``b`` (..., E), and the mask of real edges (..., E). Zero-length edges
    (padding) get ``A = 0, b = 0`` (the constraint ``0 <= 0``). A point has no real edge: it is
    described by its vertex alone (see the module docstring)."""
    v = np.asarray(verts, float)
    e = v[..., _next(int(v.shape[-2])), :] - v
    ee = (e * e).sum(-1)
    real = ee > _MIN_EDGE * _MIN_EDGE
    inv = np.where(real, 1.0 / np.sqrt(np.where(real, ee, 1.0)), 0.0)
    A = np.empty_like(e)
    A[..., 0] = e[..., 1] * inv
    A[..., 1] = -e[..., 0] * inv
    b = (A * v).sum(-1)
    return A, b, real.astype(float)


def to_body(points: FloatArray, poses: FloatArray) -> FloatArray:
    """World points (..., P, 2) in the body frames of poses (..., 3) (x, y, theta)."""
    c = np.cos(poses[..., 2])[..., None]
    s = np.sin(poses[..., 2])[..., None]
    dx = points[..., 0] - poses[..., None, 0]
    dy = points[..., 1] - poses[..., None, 1]
    out = np.empty(points.shape)
    out[..., 0] = c * dx + s * dy
    out[..., 1] = -s * dx + c * dy
    return out


def box_polygon_distance(verts: FloatArray, hx: float, hy: float) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Signed distance between the box ``[-hx, hx] x [-hy, hy]`` and convex polygons.

    ``verts`` (N, E, 2): counter-clockwise vertices in the box's frame, padded by repeating
    the last one (a point is allowed). Returns

    * ``dist`` (N,): the Euclidean distance when separated, minus the penetration depth (the
      smallest separating-axis overlap) when they intersect;
    * ``normal`` (N, 2): unit vector from the polygon toward the box: the direction of the
      shortest segment between them (separated), the axis of least overlap (intersecting);
    * ``box_point`` (N, 2): the box's closest point (separated), its deepest point along the
      axis (intersecting: a corner, or the middle of a face when the axis is a box axis).

    Separated pairs: the minimum over the (polygon vertex, box) and (box corner, polygon edge)
    point distances, exact for convex sets. Intersection: the separating-axis test on the box
    axes (both ways) and the polygon's outward edge normals, exact for convex polygons (a
    separating line can always be taken through an edge of one of them). Zero-length edges
    (padding) are no axes. About 60 numpy calls whatever N.
    """
    v = np.asarray(verts, float)
    n = int(v.shape[0])
    vx, vy = v[..., 0], v[..., 1]
    # (a) polygon vertices to the box: clamp
    cx_ = np.clip(vx, -hx, hx)
    cy_ = np.clip(vy, -hy, hy)
    ax_ = cx_ - vx
    ay_ = cy_ - vy
    # (b) box corners to polygon edges
    nxt = _next(int(v.shape[1]))
    ex = vx[:, nxt] - vx
    ey = vy[:, nxt] - vy
    ee = ex * ex + ey * ey
    real = ee > _MIN_EDGE * _MIN_EDGE
    inv_ee = np.where(real, 1.0 / np.where(real, ee, 1.0), 0.0)  # padding: t = 0, the vertex itself
    rx = _CORNERS[None, :, 0, None] * hx - vx[:, None, :]  # (N, 4, E)
    ry = _CORNERS[None, :, 1, None] * hy - vy[:, None, :]
    t = np.clip((rx * ex[:, None] + ry * ey[:, None]) * inv_ee[:, None], 0.0, 1.0)
    bx = rx - t * ex[:, None]
    by = ry - t * ey[:, None]
    dx = np.concatenate([ax_, bx.reshape(n, -1)], axis=1)  # (N, 5E): box point - polygon point
    dy = np.concatenate([ay_, by.reshape(n, -1)], axis=1)
    d2 = dx * dx + dy * dy
    i = d2.argmin(axis=1)
    rows = np.arange(n)
    dist = np.sqrt(d2[rows, i])
    gx, gy = dx[rows, i], dy[rows, i]
    e_ = int(v.shape[1])
    corner = np.maximum(i - e_, 0) // e_  # (b) candidates are (corner, edge), corner-major
    box = np.empty((n, 2))
    box[:, 0] = np.where(i < e_, cx_[rows, np.minimum(i, e_ - 1)], _CORNERS[corner, 0] * hx)
    box[:, 1] = np.where(i < e_, cy_[rows, np.minimum(i, e_ - 1)], _CORNERS[corner, 1] * hy)
    # separating axes: +-x, +-y (box) and the polygon's outward normals (unit)
    ln = np.sqrt(ee)
    inv_ln = np.where(real, 1.0 / np.where(real, ln, 1.0), 0.0)
    nx = ey * inv_ln
    ny = -ex * inv_ln
    over = np.empty((n, 4 + int(v.shape[1])))
    over[:, 0] = vx.max(axis=1) + hx  # moving the box along +x separates it by this much
    over[:, 1] = hx - vx.min(axis=1)
    over[:, 2] = vy.max(axis=1) + hy
    over[:, 3] = hy - vy.min(axis=1)
    over[:, 4:] = np.where(real, nx * vx + ny * vy + hx * np.abs(nx) + hy * np.abs(ny), np.inf)
    j = over.argmin(axis=1)
    depth = over[rows, j]
    normal = np.empty((n, 2))
    sep = (depth <= 0.0) & (dist > 0.0)
    inv_d = 1.0 / np.where(sep, dist, 1.0)
    normal[:, 0] = gx * inv_d
    normal[:, 1] = gy * inv_d
    if not sep.all():
        k = j - 4
        kk = np.maximum(k, 0)
        ux = np.where(j < 4, _AXES[np.minimum(j, 3), 0], nx[rows, kk])
        uy = np.where(j < 4, _AXES[np.minimum(j, 3), 1], ny[rows, kk])
        ov = ~sep
        normal[ov, 0] = ux[ov]
        normal[ov, 1] = uy[ov]
        dist = np.where(ov, -np.maximum(depth, 0.0), dist)
        # the box's deepest point along -normal (the support point toward the polygon)
        sx = np.where(np.abs(ux) > 1e-12, -np.sign(ux) * hx, 0.0)
        sy = np.where(np.abs(uy) > 1e-12, -np.sign(uy) * hy, 0.0)
        box[ov, 0] = sx[ov]
        box[ov, 1] = sy[ov]
    return dist, normal, box


_CORNERS = np.array([[1.0, 1.0], [-1.0, 1.0], [-1.0, -1.0], [1.0, -1.0]])
_NEXT: dict[int, IntArray] = {}


def _next(e: int) -> IntArray:
    """Index of the next vertex, cyclic: (1, 2, ..., e - 1, 0)."""
    nxt = _NEXT.get(e)
    if nxt is None:
        nxt = _NEXT[e] = np.roll(np.arange(e), -1)
    return nxt


_AXES = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]])


def point_polygon_distance(p: FloatArray, verts: FloatArray) -> FloatArray:
    """Distance (K,) from the point ``p`` (2,) to convex polygons (K, E, 2) (padded by
    repetition; points allowed), 0 inside."""
    v = np.asarray(verts, float)
    vx, vy = v[..., 0] - p[0], v[..., 1] - p[1]
    nxt = _next(int(v.shape[1]))
    ex = vx[:, nxt] - vx
    ey = vy[:, nxt] - vy
    ee = ex * ex + ey * ey
    real = ee > _MIN_EDGE * _MIN_EDGE
    t = np.clip(-(vx * ex + vy * ey) / np.where(real, ee, 1.0), 0.0, 1.0)
    qx = vx + t * ex
    qy = vy + t * ey
    d = np.sqrt((qx * qx + qy * qy).min(axis=1))
    inside = (np.where(real, ey * vx - ex * vy, 1.0) >= 0.0).all(axis=1) & real.any(axis=1)
    return np.where(inside, 0.0, d)


def rect_polygon_distance(poses: FloatArray, verts: FloatArray, hx: float, hy: float) -> FloatArray:
    """Signed distance (N,) between the robot rectangle at world poses (N, 3) and world
    polygons (N, E, 2) (see :func:`box_polygon_distance`)."""
    return box_polygon_distance(to_body(np.asarray(verts, float), np.asarray(poses, float)), hx, hy)[0]


def points_in_polygons(points: FloatArray, verts: FloatArray) -> FloatArray:
    """Whether each point (P, 2) lies inside (or on) each convex polygon (K, E, 2): (P, K).
    Polygons without a real edge (points) contain nothing."""
    A, b, real = halfspaces(np.asarray(verts, float))
    s = np.einsum("kei,pi->pke", A, np.asarray(points, float)) - b[None]
    inside = np.where(real[None] > 0, s <= 1e-12, True).all(axis=2)
    return inside & (real.sum(axis=1) > 0)[None]
