"""Analytic, occlusion-aware visibility of people (exact interval arithmetic, no raster).

Definition (also in docs/simulator.md, "Visibility"). Seen from the sensor at ``s``,
person ``i`` (centre ``c_i``, radius ``r_i``, distance ``d_i = |c_i - s|``) covers the arc
of directions ``E_i = [phi_i - a_i, phi_i + a_i]`` with ``phi_i`` the bearing of ``c_i``
and ``a_i = asin(r_i / d_i)``. A direction ``u`` in ``E_i`` is *occluded* when

* it lies outside the field of view ``|wrap(u - sensor_theta)| > fov / 2``, or
* the ray from ``s`` along ``u`` meets an occluder before it meets disk ``i``.
  Occluders are every static polygon edge, every circle obstacle and every *other*
  person's disk. A body (polygon, circle obstacle or another person's disk, all closed
  sets) that contains the sensor meets every ray at ``t = 0``: it occludes every
  direction.

The visible fraction is ``f_i = 1 - |occluded part of E_i| / |E_i|`` (angular measure,
computed exactly as the length of a union of intervals), and ``f_i = 0`` when the disk is
out of range (``d_i - r_i > range_m``). If the sensor is inside disk ``i``, ``f_i = 1``
(whatever the FOV or the other bodies). The person is *visible* when ``f_i >=
min_visible_fraction``.

How "before" is decided exactly: an occluder ``j`` covers an arc ``O_j`` (a disk: ``psi_j
+- asin(r_j / d_j)``; a segment: the arc between its endpoints). Along every direction in
the overlap ``O_j ∩ E_i`` (one arc, both being narrower than pi) both are hit, at
distances ``t_j(u)`` and ``t_i(u)`` that vary continuously with ``u``, so which one is hit
first can change only where ``t_j = t_i``: in the direction of a point where the boundary
of ``j`` meets the circle of ``i``. If ``j`` does not meet disk ``i``, one ray decides for
the whole overlap, ``j`` occludes exactly ``O_j ∩ E_i`` or nothing; the ray used is the
overlap's *lower end* (the lower tangent of disk ``i`` or of disk ``j``, or the endpoint of
segment ``j`` there; one ``cos``/``sin`` of the arcs' lower ends serves all pairs). If ``j``
meets disk ``i`` (overlapping bodies: people pushed into each other or into a wall), its at
most two crossing points (those on the near side of both bodies) split the overlap into at
most three arcs: the first keeps the one-ray decision at the overlap's lower end, the ray
through the middle of each other arc decides it (:func:`_crossing_arcs`). The occluded part
of ``E_i`` is the union over all occluders of the arcs they win, so the result is exact for
any configuration, overlapping or not.

Which occluders can win: along any direction of ``E_i`` disk ``i`` is hit at most at its
tangent length ``sqrt(d_i^2 - r_i^2) <= sqrt(range_m^2 + 2 range_m r_i)`` (5.29 m at 5 m
and ``r_i`` = 0.3 m, more than ``range_m``: a person in range reaches farther at its
flanks), so occluders whose nearest point is farther than that bound (with the largest
radius) are culled, including people beyond the range.
"""

from __future__ import annotations

import itertools
import math
from typing import Any

import numpy as np

from followbench.sim.lidar import DT_D, DT_D2, DT_FX, DT_HALF, DT_PHI, disk_terms
from followbench.sim.world import StaticWorld, count_nonzero
from followbench.types import BoolArray, FloatArray, IntArray, VisibilitySpec

__all__ = ["union_length", "visible_fractions"]

_TWO_PI = 2.0 * math.pi

#: ``np.maximum.reduce`` (a plain ufunc reduction: cheaper than ``ndarray.max``).
_max = np.maximum.reduce

# numpy's clip ufunc (``np.clip`` wraps it in Python functions: about 2 us against 0.5 us a call)
try:
    from numpy._core.umath import clip as _clip  # type: ignore[attr-defined]
except ImportError:  # pragma: no cover - numpy < 2
    try:
        from numpy.core.umath import clip as _clip  # type: ignore[no-redef]
    except ImportError:
        _clip = np.clip  # type: ignore[assignment]

#: Side (m) of the cells of the sensor-inside-a-polygon broad phase (:func:`_sensor_in_polygon`).
_CELL_M = 0.5
_INV_CELL = 1.0 / _CELL_M

#: Up to this many crossing (occluder, person) pairs, :func:`_crossing_arcs` works in scalars.
_SCALAR_PAIRS = 24


def _wrap_diff(a: FloatArray) -> FloatArray:
    """Wrap angle differences in [-3 pi, 3 pi] to [-pi, pi] (cheaper than a float modulo)."""
    return a - _TWO_PI * np.rint(a * (1.0 / _TWO_PI))  # type: ignore[no-any-return]


def union_length(lo: FloatArray, hi: FloatArray, floor: FloatArray) -> FloatArray:
    """Length of the union of intervals ``[lo[i, k], hi[i, k]]`` per row, shape (T,).

    Empty intervals (``hi <= lo``) contribute nothing; every interval must lie at or above
    ``floor[i]``. Vectorised: sort each row by ``lo``, take the running maximum of ``hi``
    and add what each interval extends beyond it."""
    order = np.argsort(lo, axis=1)
    rows = np.arange(lo.shape[0])[:, None]
    lo_s = lo[rows, order]
    hi_s = hi[rows, order]
    run = np.maximum.accumulate(hi_s, axis=1)
    prev = np.concatenate((floor[:, None], run[:, :-1]), axis=1)
    return np.maximum(hi_s - np.maximum(lo_s, prev), 0.0).sum(axis=1)  # type: ignore[no-any-return]


def _segment_cache(static_world: StaticWorld, reach: float) -> tuple[FloatArray, ...]:
    """Pose-independent edge data, computed once per compiled world and kept in its
    ``cache``: starts ``a`` (2, M), facing (M,), ``reach * |e|`` (M,) for the last
    ``reach`` asked (recomputed when it changes) and an (8, M) work array. With ``e = b -
    a``, rows 2-3 of the work array hold ``e`` and rows 5-6 ``e / |e|^2``; rows 0-1, 4 and
    7-8 are overwritten by each call: ``a - s``, ``cross(a - s, e)`` and ``b - s = (a - s)
    + e``."""
    cache = static_world.cache
    got = cache.get("visibility")
    if got is None:
        segs = static_world.segments
        a0 = np.ascontiguousarray(segs[:, 0, :].T)
        e = np.ascontiguousarray((segs[:, 1, :] - segs[:, 0, :]).T)
        work = np.zeros((9, segs.shape[0]))
        work[2:4] = e
        e2 = e[0] * e[0] + e[1] * e[1]
        work[5:7] = e / np.where(e2 > 0.0, e2, 1.0)  # a zero-length edge is never kept (its cross is 0)
        got = cache["visibility"] = [a0, static_world.segment_facing, work, math.nan, None, np.hypot(e[0], e[1])]
    if got[3] != reach:
        got[3] = reach
        got[4] = reach * got[5]
    return got[0], got[1], got[4], got[2]  # type: ignore[no-any-return]


def _sensor_in_polygon(static_world: StaticWorld, x: float, y: float) -> bool:
    """Whether (x, y) lies in a polygon obstacle (closed: its boundary included).

    Broad phase: the polygons that meet the point's ``_CELL_M`` cell (grown by 1e-6 m),
    found once per visited cell and kept in the world's cache (usually none). Then, in
    scalars: a convex polygon's half-planes, or a general polygon's bounding box, edges (a
    point on one is inside) and the even-odd rule."""
    try:
        key = (math.floor(x * _INV_CELL), math.floor(y * _INV_CELL))
    except (ValueError, OverflowError):  # NaN or inf: inside nothing
        return False
    cells = static_world.cache.get("visibility-cells")
    if cells is None:
        cells = static_world.cache["visibility-cells"] = {}
    near = cells.get(key)
    if near is None:
        near = cells[key] = _cell_polygons(static_world, key)
    for convex, data in near:
        if convex:
            for nx, ny, c in data:
                if nx * x + ny * y > c:
                    break
            else:
                return True
            continue
        (x0, y0, x1, y1), edges = data
        if not (x0 <= x <= x1 and y0 <= y <= y1):
            continue
        odd = False
        for ax, ay, bx, by in edges:
            ex, ey = bx - ax, by - ay
            if (x - ax) * ey == (y - ay) * ex and min(ax, bx) <= x <= max(ax, bx) and min(ay, by) <= y <= max(ay, by):
                return True  # on the boundary
            if (ay > y) != (by > y) and x < ax + (y - ay) * ex / ey:
                odd = not odd
        if odd:
            return True
    return False


def _cell_polygons(static_world: StaticWorld, key: tuple[int, int]) -> tuple[tuple[bool, Any], ...]:
    """The polygons whose closed set meets the cell ``key`` (grown by 1e-6 m): ``(True,
    half-planes)`` for a convex one (``nx x + ny y <= c`` for every edge: inside or on
    it), ``(False, (bounding box, edges))`` otherwise, as floats."""
    from followbench.sim import geometry as geo

    sw = static_world
    if not sw.polygons:
        return ()
    side = _CELL_M + 2e-6
    cx, cy = (key[0] + 0.5) * _CELL_M, (key[1] + 0.5) * _CELL_M
    hit = geo.rect_polygons_intersect(cx, cy, 0.0, side, side, sw.segments, sw.segment_owner, sw.n_obstacles)
    out: list[tuple[bool, Any]] = []
    for k in np.flatnonzero(hit).tolist():
        sel = sw.segment_owner == k
        segs = sw.segments[sel]
        f = float(sw.segment_facing[sel][0])  # -1: counter-clockwise (the inside on the edges' left)
        e = segs[:, 1] - segs[:, 0]
        turn = e[:, 0] * np.roll(e[:, 1], -1) - e[:, 1] * np.roll(e[:, 0], -1)  # cross(e_k, e_k+1)
        if (turn * f <= 0.0).all():  # every turn the same way (or straight): convex
            # inside iff cross(a - p, e) * f <= 0 for every edge: (-f ey) x + (f ex) y <= -f cross(a, e)
            planes = tuple(
                (float(-f * ey), float(f * ex), float(-f * (ax * ey - ay * ex)))
                for (ax, ay), (ex, ey) in zip(segs[:, 0].tolist(), e.tolist(), strict=True)
            )
            out.append((True, planes))
        else:
            bb = tuple(float(b) for b in sw.obstacle_bboxes[k])
            edges = tuple((float(s[0, 0]), float(s[0, 1]), float(s[1, 0]), float(s[1, 1])) for s in segs)
            out.append((False, (bb, edges)))
    return tuple(out)


def visible_fractions(
    sensor_xy: FloatArray | tuple[float, float],
    sensor_theta: float,
    people_xy: FloatArray,
    people_r: FloatArray,
    static_world: StaticWorld,
    spec: VisibilitySpec,
    *,
    people_terms: FloatArray | None = None,
) -> FloatArray:
    """Visible fraction of each person's angular extent seen from the sensor, shape (N,),
    values in [0, 1]; see the module docstring for the exact definition. ``sensor_xy``
    (m) and ``sensor_theta`` (rad) are the sensor pose in the world frame; ``people_xy``
    (N, 2) and ``people_r`` (N,) the people's centres and radii (m). ``people_terms``:
    the people's :func:`~followbench.sim.lidar.disk_terms` from the sensor, if the caller
    has them (the simulator shares them with the LiDAR).

    Work: the arcs of all (occluder, person) pairs are intersected on one (J, T) array
    (a few cheap operations); only the pairs whose arcs overlap get the ray test, and the
    union of each person's occluded intervals is taken over those pairs only (one sort
    by (person, lower end) and a running maximum that restarts at each person). The
    people within reach but out of range are computed as targets too (they occlude) and
    set to 0 at the end. The pairs whose occluder crosses the person's circle (one
    distance test per pair; usually none) are split at the crossing points
    (:func:`_crossing_arcs`). 2D quantities are kept as (2, K) arrays, so that a gather
    (``take``: much cheaper than ``a[:, idx]``), a product or a choice handles both
    coordinates in one call."""
    sx, sy = float(sensor_xy[0]), float(sensor_xy[1])
    n = people_r.shape[0]
    out = np.zeros(n)
    if n == 0:
        return out
    rng_m = spec.range_m
    if people_terms is None:
        people_terms = disk_terms(sx, sy, np.asarray(people_xy, dtype=np.float64).reshape(-1, 2), people_r)
    dr = people_terms[DT_D] - people_r  # distance to each disk's near side (<= 0: the sensor is inside)
    cand_t = dr <= rng_m  # in range
    n_in = count_nonzero(cand_t)
    if n_in == 0:
        return out
    inside = dr <= 0.0
    if count_nonzero(inside):
        # the sensor inside a disk: it fills that person's view (f = 1), and as an occluder
        # it meets every ray at t = 0, before any other person (f = 0)
        out[inside] = 1.0
        return out
    full_fov = spec.fov_rad >= _TWO_PI - 1e-12
    # the farthest possible first hit of a person in range: sqrt(d^2 - r^2) <= sqrt(R^2 + 2 R r)
    reach = math.sqrt(rng_m * (rng_m + 2.0 * float(_max(people_r))))
    # the targets: the people in range, and those within reach (occluders; their f is set to 0)
    if n_in < n:
        near = dr <= reach
        tgt = near.nonzero()[0]
    else:
        tgt = cand_t.nonzero()[0]
    nt = tgt.shape[0]

    # ---- disk occluders: the targets (first), then circle obstacles within reach
    # rows fx, fy, r, d2 (one gather), and d, the half-extent asin(r / d) and the bearing
    tt = people_terms if nt == n else people_terms.take(tgt, axis=1)
    f4, ohalf, opsi = tt[DT_FX : DT_D2 + 1], tt[DT_HALF], tt[DT_PHI]
    circ = static_world.circles
    if circ.shape[0]:
        gx = circ[:, 0] - sx
        gy = circ[:, 1] - sy
        gd = np.hypot(gx, gy)
        gdr = gd - circ[:, 2]
        if count_nonzero(gdr <= 0.0):
            return out  # the sensor inside a circle obstacle: it hides everybody
        keep = gdr <= reach
        if count_nonzero(keep):
            gr = circ[keep, 2]
            g_d = gd[keep]
            g4 = np.stack((gx[keep], gy[keep], gr, g_d * g_d))
            f4 = np.concatenate((f4, g4), axis=1)
            ohalf = np.concatenate((ohalf, np.arcsin(np.minimum(gr / g_d, 1.0))))
            opsi = np.concatenate((opsi, np.arctan2(g4[1], g4[0])))
    if static_world.polygons and _sensor_in_polygon(static_world, sx, sy):
        return out  # the sensor inside a polygon obstacle: it hides everybody
    nd = f4.shape[1]
    phi, hw = opsi[:nt], ohalf[:nt]
    neg_hw = -hw

    # ---- segment occluders: front-facing polygon edges whose line is within reach
    n_seg = 0
    if static_world.segments.shape[0]:
        sc = static_world.cache.get("visibility")
        if sc is not None and sc[3] == reach:
            a0, facing, rlen, work = sc[0], sc[1], sc[4], sc[2]
        else:
            a0, facing, rlen, work = _segment_cache(static_world, reach)
        ax = np.subtract(a0[0], sx, out=work[0])
        ay = np.subtract(a0[1], sy, out=work[1])
        num = np.subtract(ax * work[3], ay * work[2], out=work[4])  # cross(a - s, e)
        # back faces of a closed polygon never occlude more than its front faces do
        keep = ((np.abs(num) <= rlen) & (num * facing > 0.0)).nonzero()[0]
        if keep.shape[0]:
            np.add(work[0:2], work[2:4], out=work[7:9])  # b - s = (a - s) + e
            # rows: a - s (x, y), e (x, y), cross(a - s, e), e / |e|^2 (x, y), b - s (x, y)
            kept = work.take(keep, axis=1)
            ang = np.arctan2(kept[1:9:7], kept[0:8:7])  # bearings of a and b (one call)
            a1 = ang[0]
            dlt = ang[1] - a1
            adl = np.abs(dlt)
            if count_nonzero(adl > 3.0):
                delta = _wrap_diff(dlt)
                half = 0.5 * np.abs(delta)
            else:  # |dlt| <= 3 < pi: rint(dlt / 2 pi) = 0 and dlt - 0.0 == dlt (as _wrap_diff)
                delta = dlt
                half = 0.5 * adl
            n_seg = keep.shape[0]
            psi = np.concatenate((opsi, a1 + 0.5 * delta))
            halves = np.concatenate((ohalf, half))
    if n_seg == 0:
        psi, halves = opsi, ohalf
    # the unit vector of each arc's lower end: a disk's lower tangent, a segment's endpoint there
    low = psi - halves
    olxy = np.empty((2, low.shape[0]))
    np.cos(low, out=olxy[0])
    np.sin(low, out=olxy[1])

    # ---- (occluder, person) arcs: which pairs overlap at all (J, T)
    rel = _wrap_diff(psi[:, None] - phi)
    hcol = halves[:, None]
    rm = rel - hcol
    lo = np.maximum(rm, neg_hw)
    hi = np.minimum(rel + hcol, hw)
    cand = hi > lo
    cand[:nt].reshape(-1)[:: nt + 1] = False  # a person never occludes itself (cand[:nt] is contiguous: a view)
    flat = cand.reshape(-1).nonzero()[0]
    oj, ti = np.divmod(flat, nt)
    lo_p = lo.reshape(-1)[flat]
    hi_p = hi.reshape(-1)[flat]
    npair = flat.shape[0]
    if npair == 0 and full_fov:  # no occluder overlaps anyone's arc: all fully visible
        out[tgt] = cand_t[tgt]
        return out
    # the ray through the overlap's lower end: the target's lower tangent or the occluder's
    # (lo == -hw exactly when rm <= -hw: lo is max(rm, -hw)); the targets are the first
    # columns of olxy, so one gather picks either
    uxy = olxy.take(np.where(lo_p == neg_hw[ti], ti, oj), axis=1)
    k_d = int(count_nonzero(cand[:nd]))  # pairs are occluder-major: disks first, then edges
    # (fx, fy, r, d2) of the target of every pair, then of the disk occluder of the first k_d pairs
    jt = np.concatenate((ti, oj[:k_d])) if k_d else ti
    pf = f4.take(jt, axis=1)
    # ---- pairs whose occluder meets the target's disk (overlapping bodies), split exactly
    # below: disks |c_i - c_j| < r_i + r_j, segments dist(c_i, [a, b]) < r_i
    meet = np.empty(npair, dtype=bool)
    if k_d:
        dd = pf[0:2, :k_d] - pf[0:2, npair:]
        np.less(np.hypot(dd[0], dd[1]), pf[2, :k_d] + pf[2, npair:], out=meet[:k_d])
    if k_d < npair:
        es = kept[0:7].take(oj[k_d:] - nd, axis=1)  # a - s (x, y), e (x, y), cross(a - s, e), e / |e|^2
        ft = pf[:, k_d:npair]
        w = ft[0:2] - es[0:2]  # c_i - a
        we = w * es[5:7]
        sp = np.add(we[0], we[1])  # the foot of c_i on the edge's line, in edge lengths from a
        _clip(sp, 0.0, 1.0, out=sp)
        w -= sp * es[2:4]  # c_i - (its nearest point of the segment)
        np.less(np.hypot(w[0], w[1]), ft[2], out=meet[k_d:])
    n_meet = count_nonzero(meet)
    # first hits along u of the target (all pairs) and of the disk occluders (the first k_d
    # pairs) in one pass: t = q - sqrt(max(q^2 + r^2 - d2, 0)), q = f . u
    pq = pf[0:2]
    np.multiply(pq[:, :npair], uxy, out=pq[:, :npair])
    if k_d:
        np.multiply(pq[:, npair:], uxy[:, :k_d], out=pq[:, npair:])
    q = pq[0] + pq[1]
    t_hit = q - np.sqrt(np.maximum(q * q + (pf[2] * pf[2] - pf[3]), 0.0))
    t_tgt = t_hit[:npair]
    if k_d == npair:
        front = t_hit[npair:] < t_tgt
    else:
        front = np.empty(npair, dtype=bool)
        np.less(t_hit[npair:], t_tgt[:k_d], out=front[:k_d])
        ux = uxy[0, k_d:]
        uy = uxy[1, k_d:]
        denom = ux * es[3] - uy * es[2]  # cross(u, e)
        if count_nonzero(denom) == denom.shape[0]:
            t_seg = es[4] / denom
            np.logical_and(t_seg >= 0.0, t_seg < t_tgt[k_d:], out=front[k_d:])
        else:
            ok = denom != 0.0
            t_seg = es[4] / np.where(ok, denom, 1.0)  # where denom == 0 (ok false) the value is not used
            np.logical_and(ok & (t_seg >= 0.0), t_seg < t_tgt[k_d:], out=front[k_d:])
    if n_meet:
        meet_idx = meet.nonzero()[0]
        cg, clo, chi = _crossing_arcs(
            meet_idx, front[meet_idx], k_d, ti, oj, lo_p, hi_p, f4, phi, kept if n_seg else None, nd
        )
        front[meet_idx] = False  # decided arc by arc instead
        g = np.concatenate((ti[front], cg))
        lo_e = np.concatenate((lo_p[front], clo))
        hi_e = np.concatenate((hi_p[front], chi))
    else:
        g, lo_e, hi_e = ti[front], lo_p[front], hi_p[front]

    # ---- field of view: the blocked arc (and its copy one turn down), in i's frame
    if not full_fov:
        half_fov = 0.5 * spec.fov_rad
        df = _wrap_diff(sensor_theta - phi)
        lo_f = np.maximum(np.concatenate((df + half_fov, df - _TWO_PI + half_fov)), np.tile(neg_hw, 2))
        hi_f = np.minimum(np.concatenate((df + _TWO_PI - half_fov, df - half_fov)), np.tile(hw, 2))
        f_ok = hi_f > lo_f
        g = np.concatenate((g, np.tile(np.arange(nt), 2)[f_ok]))
        lo_e = np.concatenate((lo_e, lo_f[f_ok]))
        hi_e = np.concatenate((hi_e, hi_f[f_ok]))

    if g.shape[0] == 0:
        out[tgt] = cand_t[tgt]
        return out
    covered = _grouped_union_length(g, lo_e, hi_e, neg_hw)
    # covered >= 0 (a sum of non-negative parts), <= 2 hw up to round-off: clamp at 0 only
    f = np.maximum(1.0 - covered / (2.0 * hw), 0.0)
    if nt > n_in:
        f *= cand_t[tgt]  # out of range (an occluder only): 0
    out[tgt] = f
    return out


def _crossing_arcs(
    idx: IntArray,
    first: BoolArray,
    k_d: int,
    ti: IntArray,
    oj: IntArray,
    lo_p: FloatArray,
    hi_p: FloatArray,
    f4: FloatArray,
    phi: FloatArray,
    kept: FloatArray | None,
    nd: int,
) -> tuple[IntArray, FloatArray, FloatArray]:
    """The occluded arcs of the (occluder, target) pairs ``idx`` whose occluder meets the
    target's disk, as (target, lo, hi) in the target's frame (relative to its bearing
    ``phi``, like ``lo_p``/``hi_p``, the pairs' overlaps).

    The crossing points of the occluder's boundary with the target's circle are those of
    a line with the circle: for a segment its own line ``a + s e``, ``s`` in [0, 1]; for a
    disk the two circles' radical line (the points of equal power ``|p - c|^2 - r^2``, on
    which both intersections lie). Only a point on the near side of the target's circle and
    of the occluding disk (``p . (p - c) < 0``; any point of a segment) is where both bodies
    are first hit, so only such points can change which one is hit first; they split the
    overlap into at most three arcs. The first arc starts at the overlap's lower end, so
    the one-ray decision there, ``first``, holds for it (for the whole overlap when there
    is no such point); for the others the first hits of both bodies along the ray through
    the arc's middle decide whether the occluder wins it (see the module docstring). (A
    point misjudged by round-off lies near a tangent direction, i.e. near the overlap's
    end: it can only misjudge a sliver.) ``f4``: the disks' (fx, fy, r, d2)
    from the sensor (targets first); ``kept``: the kept edges' work rows (``a - s`` in rows
    0-1, ``e`` in 2-3, ``cross(a - s, e)`` in 4); ``nd``: the number of disks (edge ``j`` is
    occluder ``nd + j``).

    Up to ``_SCALAR_PAIRS`` pairs (the usual case: a person pushed into another or into a
    wall) are done in scalars, which is 5x faster for a few pairs than the vectorised
    :func:`_crossing_arcs_vec` (about 80 numpy calls, whatever the number of pairs)."""
    if idx.shape[0] > _SCALAR_PAIRS:
        return _crossing_arcs_vec(idx, first, k_d, ti, oj, lo_p, hi_p, f4, phi, kept, nd)
    g: list[int] = []
    los: list[float] = []
    his: list[float] = []
    atan2, sqrt, cos, sin = math.atan2, math.sqrt, math.cos, math.sin
    inf = math.inf
    f4t = f4.T
    rows = zip(ti[idx].tolist(), oj[idx].tolist(), lo_p[idx].tolist(), hi_p[idx].tolist(), first.tolist(), strict=True)
    for i, j, lo, hi, win in rows:
        fx, fy, r, d2 = f4t[i].tolist()
        disk = j < nd
        if disk:  # its radical line with the target's circle, p0 + s v
            gx, gy, gr, gd2 = f4t[j].tolist()
            dx, dy = gx - fx, gy - fy
            dist2 = dx * dx + dy * dy  # 0: concentric circles, which do not cross
            k = (r * r - gr * gr + dist2) / (dist2 + dist2) if dist2 > 0.0 else 0.0
            p0x, p0y, vx, vy = fx + k * dx, fy + k * dy, -dy, dx
            smin, smax = -inf, inf
        else:  # a segment a + s e
            assert kept is not None
            p0x, p0y, vx, vy, num = kept[0:5, j - nd].tolist()
            smin, smax = 0.0, 1.0
        wx, wy = p0x - fx, p0y - fy
        qa = vx * vx + vy * vy
        qb = wx * vx + wy * vy
        disc = qb * qb - qa * (wx * wx + wy * wy - r * r)
        cuts = [lo]
        if disc > 0.0 and qa > 0.0:
            root = sqrt(disc)
            for s in ((-qb - root) / qa, (root - qb) / qa):
                if smin <= s <= smax:
                    px, py = p0x + s * vx, p0y + s * vy
                    # only where both bodies are first hit (p . (p - c) < 0: the near side of a
                    # circle) can the first hit change; elsewhere one of them is in front of both
                    if px * (px - fx) + py * (py - fy) < 0.0 and (not disk or px * (px - gx) + py * (py - gy) < 0.0):
                        b = atan2(fx * py - fy * px, fx * px + fy * py)
                        if lo < b < hi:
                            cuts.append(b)
        if len(cuts) == 1:  # no crossing point where it matters: the one-ray decision holds
            if win:
                g.append(i)
                los.append(lo)
                his.append(hi)
            continue
        cuts.sort()
        cuts.append(hi)
        ph = float(phi[i])
        for n_arc, (a, b) in enumerate(itertools.pairwise(cuts)):
            if b <= a:
                continue
            if n_arc:  # past a crossing point: the ray through the arc's middle decides
                ang = ph + 0.5 * (a + b)
                cu, su = cos(ang), sin(ang)
                qi = fx * cu + fy * su
                t_i = qi - sqrt(max(qi * qi + r * r - d2, 0.0))
                if disk:
                    qj = gx * cu + gy * su
                    win = qj - sqrt(max(qj * qj + gr * gr - gd2, 0.0)) < t_i
                else:
                    den = cu * vy - su * vx  # cross(u, e)
                    win = den != 0.0 and 0.0 <= num / den < t_i
            if win:
                g.append(i)
                los.append(a)
                his.append(b)
    return np.array(g, dtype=np.int64), np.array(los), np.array(his)


def _crossing_arcs_vec(
    idx: IntArray,
    first: BoolArray,
    k_d: int,
    ti: IntArray,
    oj: IntArray,
    lo_p: FloatArray,
    hi_p: FloatArray,
    f4: FloatArray,
    phi: FloatArray,
    kept: FloatArray | None,
    nd: int,
) -> tuple[IntArray, FloatArray, FloatArray]:
    """:func:`_crossing_arcs` vectorised over the pairs (the same formulas and decisions;
    a missing crossing point is put at the overlap's upper end, giving an empty arc). It
    costs about as much as 30 pairs in scalars (the numpy calls on short arrays), so it is
    used for dense crushes only."""
    m = idx.shape[0]
    tg = ti[idx]
    jo = oj[idx]
    nk = int(count_nonzero(idx < k_d))  # idx is sorted: the disk pairs first
    fi = f4.take(tg, axis=1)  # the targets' fx, fy, r, d2
    fx, fy = fi[0], fi[1]
    ri2 = fi[2] * fi[2]
    # each pair's line p0 + s v (sensor frame), s in [smin, smax]: rows p0 (x, y), v (x, y)
    lv = np.empty((4, m))
    smax = np.ones(m)
    if nk:
        fj = f4.take(jo[:nk], axis=1)
        dv = fj[0:2] - fi[0:2, :nk]  # c_j - c_i
        dd = dv * dv
        dist2 = dd[0] + dd[1]  # 0: concentric circles, which do not cross (v = 0 below: no point)
        # the radical line: p0 = c_i + k (c_j - c_i), k = (r_i^2 - r_j^2 + |c_j - c_i|^2) / (2 |c_j - c_i|^2)
        k = (ri2[:nk] - fj[2] * fj[2] + dist2) / np.where(dist2 > 0.0, dist2 + dist2, 1.0)
        np.add(fi[0:2, :nk], k * dv, out=lv[0:2, :nk])
        np.negative(dv[1], out=lv[2, :nk])
        lv[3, :nk] = dv[0]
        smax[:nk] = np.inf
    if nk < m:
        assert kept is not None
        sg = kept.take(jo[nk:] - nd, axis=1)
        lv[:, nk:] = sg[0:4]
    p0, v = lv[0:2], lv[2:4]
    # |p0 + s v - c_i|^2 = r_i^2: s^2 (v.v) + 2 s (w.v) + w.w - r_i^2 = 0, w = p0 - c_i
    w = p0 - fi[0:2]
    pr = np.empty((3, 2, m))
    np.multiply(v, v, out=pr[0])
    np.multiply(w, v, out=pr[1])
    np.multiply(w, w, out=pr[2])
    qa, qb, qc = np.add(pr[:, 0], pr[:, 1])
    qc -= ri2
    disc = qb * qb - qa * qc
    root = np.sqrt(np.maximum(disc, 0.0))
    sr = np.empty((2, m))
    np.subtract(-qb, root, out=sr[0])
    np.subtract(root, qb, out=sr[1])
    sr /= np.where(qa > 0.0, qa, 1.0)
    # the crossing points (2, m), valid ones: a real pair of roots inside the range, where
    # both bodies are first hit (p . (p - c) < 0: the near side of a circle; see _crossing_arcs)
    px = p0[0] + sr * v[0]
    py = p0[1] + sr * v[1]
    ok = (sr >= -smax) & (sr <= smax)
    ok &= (disc > 0.0) & (qa > 0.0)
    ok &= px * (px - fx) + py * (py - fy) < 0.0
    if nk:
        ok[:, :nk] &= px[:, :nk] * (px[:, :nk] - fj[0]) + py[:, :nk] * (py[:, :nk] - fj[1]) < 0.0
    # the arcs' ends (4, m): the overlap's lower end, the points' bearings relative to the
    # target's centre direction (clamped to the overlap, a missing point at the upper end,
    # in order), the upper end; the arcs are [cut_k, cut_k+1]
    cut = np.empty((4, m))
    lo_c = np.take(lo_p, idx, out=cut[0])
    hi_c = np.take(hi_p, idx, out=cut[3])
    bt = cut[1:3]
    np.arctan2(fx * py - fy * px, fx * px + fy * py, out=bt)
    np.copyto(bt, hi_c, where=~ok)
    _clip(bt, lo_c, hi_c, out=bt)
    bt.sort(axis=0)
    ang = cut[1:3] + cut[2:4]  # the ray through the middle of each arc past a crossing point
    ang *= 0.5
    ang += phi[tg]
    cu, su = np.cos(ang), np.sin(ang)
    qi = fx * cu + fy * su
    t_i = qi - np.sqrt(np.maximum(qi * qi + (ri2 - fi[3]), 0.0))
    wins = cut[1:] > cut[:-1]
    wins[0] &= first  # the first arc: the one-ray decision at the overlap's lower end
    if nk:
        qj = fj[0] * cu[:, :nk] + fj[1] * su[:, :nk]
        wins[1:, :nk] &= qj - np.sqrt(np.maximum(qj * qj + (fj[2] * fj[2] - fj[3]), 0.0)) < t_i[:, :nk]
    if nk < m:
        den = cu[:, nk:] * sg[3] - su[:, nk:] * sg[2]  # cross(u, e)
        good = den != 0.0
        t_s = sg[4] / np.where(good, den, 1.0)
        wins[1:, nk:] &= good & (t_s >= 0.0) & (t_s < t_i[:, nk:])
    ka, pa = wins.nonzero()
    return tg[pa], cut[ka, pa], cut[ka + 1, pa]


def _grouped_union_length(g: IntArray, lo: FloatArray, hi: FloatArray, floor: FloatArray) -> FloatArray:
    """Length of the union of the intervals ``[lo[k], hi[k]]`` of each group ``g[k]`` in
    ``0..len(floor)-1``; (len(floor),).

    Sorted by (group, lo), each interval adds what it extends beyond the running maximum
    of ``hi`` of the earlier intervals of its group. The running maximum restarts at each
    group because it is taken over the complex numbers ``g + i hi``, which numpy orders
    lexicographically; likewise an interval's start is ``max(g + i lo, previous running
    maximum)``: the previous group's maximum is smaller (a new group keeps its own ``lo``),
    the same group's gives ``max(lo, run)``."""
    order = np.lexsort((lo, g))
    gs = g[order]
    hi_s = hi[order]
    key = np.empty(gs.shape[0], dtype=np.complex128)
    key.real = gs
    key.imag = hi_s
    run = np.maximum.accumulate(key)
    start = np.empty(gs.shape[0], dtype=np.complex128)
    start.real = gs
    start.imag = lo[order]
    np.maximum(start[1:], run[:-1], out=start[1:])
    contrib = np.maximum(hi_s - start.imag, 0.0)
    return np.bincount(gs, weights=contrib, minlength=floor.shape[0])  # type: ignore[return-value]
