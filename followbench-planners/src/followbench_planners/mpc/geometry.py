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
from followbench_planners._jit import kernel_array
from followbench_planners.mpc import _kernels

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
    """Signed distance between the box ``[-hx, hx] x [-hy, hy]`` and convex polygons: see
    :func:`_box_polygon_distance_numpy`, the definition, which the compiled kernel
    (:func:`followbench_planners.mpc._kernels.box_polygon_distance`) computes number for number."""
    v = kernel_array(verts)
    n = int(v.shape[0])
    dist = np.empty(n)
    normal = np.empty((n, 2))
    box = np.empty((n, 2))
    if n:
        _kernels.box_polygon_distance(v, float(hx), float(hy), dist, normal, box)
    return dist, normal, box


def _box_polygon_distance_numpy(verts: FloatArray, hx: float, hy: float) -> tuple[FloatArray, FloatArray, FloatArray]:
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
    (padding) are no axes. About 60 numpy calls whatever N (the reason for the compiled kernel).
    """
    v = np.asarray(verts, float)
    n, e_ = int(v.shape[0]), int(v.shape[1])
    # x and y together on (..., 2) arrays, each expression the same (and rounded the same) as its
    # per-coordinate form: half the numpy calls, which are the whole cost at these sizes
    h, ch, cand_box = _box_consts(hx, hy, e_)
    # (a) polygon vertices to the box: clamp
    c = np.maximum(v, -h)
    np.minimum(c, h, out=c)
    # (b) box corners to polygon edges
    nxt = _next(e_)
    ed = v[:, nxt] - v  # (N, E, 2) edge vectors
    sq = ed * ed
    ee = sq[..., 0] + sq[..., 1]
    real = ee > _MIN_EDGE * _MIN_EDGE
    inv_ee = np.where(real, 1.0 / np.where(real, ee, 1.0), 0.0)  # padding: t = 0, the vertex itself
    r = ch[None, :, None, :] - v[:, None, :, :]  # (N, 4, E, 2) corner - vertex
    pr = r * ed[:, None]
    t = pr[..., 0] + pr[..., 1]
    t *= inv_ee[:, None]
    np.maximum(t, 0.0, out=t)
    np.minimum(t, 1.0, out=t)
    dd = np.empty((n, 5 * e_, 2))  # box point - polygon point of every candidate: (a) E, then (b) corner-major
    np.subtract(c, v, out=dd[:, :e_])
    np.subtract(r, t[..., None] * ed[:, None], out=dd[:, e_:].reshape(n, 4, e_, 2))
    sq2 = dd * dd
    d2 = sq2[..., 0] + sq2[..., 1]
    i = d2.argmin(axis=1)
    rows = _rows(n)
    dist = np.sqrt(d2[rows, i])
    g = dd[rows, i]  # (N, 2)
    box = np.where((i < e_)[:, None], c[rows, np.minimum(i, e_ - 1)], cand_box[i])
    # separating axes: +-x, +-y (box) and the polygon's outward normals (unit)
    ln = np.sqrt(ee)
    inv_ln = np.where(real, 1.0 / np.where(real, ln, 1.0), 0.0)
    nrm = ed[..., ::-1] * (_FLIP * inv_ln[..., None])  # (ey, -ex) / |e|
    over = np.empty((n, 4 + e_))
    np.add(v.max(axis=1), h, out=over[:, 0:3:2])  # moving the box along +x (+y) separates it by this much
    np.subtract(h, v.min(axis=1), out=over[:, 1:4:2])
    pv = nrm * v
    sa = pv[..., 0] + pv[..., 1]
    an = np.abs(nrm) * h
    sa += an[..., 0]
    sa += an[..., 1]
    over[:, 4:] = np.where(real, sa, np.inf)
    j = over.argmin(axis=1)
    depth = over[rows, j]
    sep = (depth <= 0.0) & (dist > 0.0)
    normal = g * (1.0 / np.where(sep, dist, 1.0))[:, None]
    if not sep.all():
        nx, ny = nrm[..., 0], nrm[..., 1]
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
_FLIP = np.array([1.0, -1.0])
_NEXT: dict[int, IntArray] = {}
_ROWS: dict[int, IntArray] = {}
_BOX: dict[tuple[float, float, int], tuple[FloatArray, FloatArray, FloatArray]] = {}


def _rows(n: int) -> IntArray:
    r = _ROWS.get(n)
    if r is None:
        r = _ROWS[n] = np.arange(n)
        r.flags.writeable = False
    return r


def _box_consts(hx: float, hy: float, e: int) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(hx, hy), the box's corners (4, 2), and the box point of each (corner, edge) candidate of
    :func:`box_polygon_distance` indexed by candidate (the first ``e`` rows unused), cached."""
    key = (hx, hy, e)
    out = _BOX.get(key)
    if out is None:
        h = np.array([hx, hy])
        ch = _CORNERS * h
        cand = np.zeros((5 * e, 2))
        cand[e:] = np.repeat(ch, e, axis=0)
        for a in (h, ch, cand):
            a.flags.writeable = False
        out = _BOX[key] = (h, ch, cand)
        if len(_BOX) > 64:  # many robot sizes in one process: keep the cache small
            _BOX.pop(next(iter(_BOX)))
    return out


def _next(e: int) -> IntArray:
    """Index of the next vertex, cyclic: (1, 2, ..., e - 1, 0)."""
    nxt = _NEXT.get(e)
    if nxt is None:
        nxt = _NEXT[e] = np.roll(np.arange(e), -1)
    return nxt


_AXES = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]])


def point_polygon_distance(p: FloatArray, verts: FloatArray) -> FloatArray:
    """Distance (K,) from the point ``p`` (2,) to convex polygons (K, E, 2) (padded by
    repetition; points allowed), 0 inside: :func:`_point_polygon_distance_numpy`, the definition,
    computed number for number by the compiled kernel
    (:func:`followbench_planners.mpc._kernels.point_polygon_distance`)."""
    v = kernel_array(verts)
    out = np.empty(int(v.shape[0]))
    if v.shape[0]:
        _kernels.point_polygon_distance(float(p[0]), float(p[1]), v, out)
    return out


def _point_polygon_distance_numpy(p: FloatArray, verts: FloatArray) -> FloatArray:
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
