"""Analytic, occlusion-aware visibility of people (exact interval arithmetic, no raster).

Definition (also in docs/simulator.md, "Visibility"). Seen from the sensor at ``s``,
person ``i`` (centre ``c_i``, radius ``r_i``, distance ``d_i = |c_i - s|``) covers the arc
of directions ``E_i = [phi_i - a_i, phi_i + a_i]`` with ``phi_i`` the bearing of ``c_i``
and ``a_i = asin(r_i / d_i)``. A direction ``u`` in ``E_i`` is *occluded* when

* it lies outside the field of view ``|wrap(u - sensor_theta)| > fov / 2``, or
* the ray from ``s`` along ``u`` meets an occluder before it meets disk ``i``.
  Occluders are every static polygon edge, every circle obstacle and every *other*
  person's disk.

The visible fraction is ``f_i = 1 - |occluded part of E_i| / |E_i|`` (angular measure,
computed exactly as the length of a union of intervals), and ``f_i = 0`` when the disk is
out of range (``d_i - r_i > range_m``). If the sensor is inside disk ``i``, ``f_i = 1``
(when the FOV allows). The person is *visible* when ``f_i >= min_visible_fraction``.

How "before" is decided exactly: an occluder ``j`` covers an arc ``O_j`` (a disk: ``psi_j
+- asin(r_j / d_j)``; a segment: the arc between its endpoints). Along every direction in
``O_j ∩ E_i`` both are hit, and since ``j`` does not intersect disk ``i`` (people do not
overlap each other or obstacles), which one is hit first cannot change inside that
connected arc (a change would need a common boundary point). So one ray, through the
middle of ``O_j ∩ E_i``, decides for the whole overlap: ``j`` occludes exactly
``O_j ∩ E_i`` or nothing. (For overlapping bodies, e.g. during a collision, the same
midpoint rule is applied and the result is an approximation.)
"""

from __future__ import annotations

import math

import numpy as np

from followbench.sim.lidar import DT_D, DT_HALF, DT_PHI, DT_R, DT_RATIO, disk_terms
from followbench.sim.world import StaticWorld, count_nonzero
from followbench.types import FloatArray, IntArray, VisibilitySpec

__all__ = ["union_length", "visible_fractions"]

_TWO_PI = 2.0 * math.pi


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


def _segment_cache(static_world: StaticWorld, rng_m: float) -> tuple[FloatArray, ...]:
    """Pose-independent edge data, computed once per compiled world (and range) and kept
    in its ``cache``: starts a (2, M), range * |e| (M,), facing (M,) with ``e = b - a``,
    and a (7, M) work array whose rows 4, 5 hold ``e`` (rows 0-3 and 6 are overwritten by
    each call: ``a - s`` (x, y), ``(a - s) + e`` (x, y) and ``cross(a - s, e)``)."""
    cache = static_world.cache
    key = ("visibility", rng_m)
    got = cache.get(key)
    if got is None:
        segs = static_world.segments
        a0 = np.ascontiguousarray(segs[:, 0, :].T)
        e = np.ascontiguousarray((segs[:, 1, :] - segs[:, 0, :]).T)
        work = np.zeros((7, segs.shape[0]))
        work[4:6] = e
        got = (a0, rng_m * np.hypot(e[0], e[1]), static_world.segment_facing, work)
        cache[key] = got
    return got  # type: ignore[no-any-return]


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
    by (person, lower end) and a running maximum that restarts at each person). 2D
    quantities are kept as (2, K) arrays, so that a gather (``take``: much cheaper than
    ``a[:, idx]``), a product or a choice handles both coordinates in one call (each value
    is computed by the same formula)."""
    sx, sy = float(sensor_xy[0]), float(sensor_xy[1])
    n = people_r.shape[0]
    out = np.zeros(n)
    if n == 0:
        return out
    rng_m = spec.range_m
    if people_terms is None:
        people_terms = disk_terms(sx, sy, np.asarray(people_xy, dtype=np.float64).reshape(-1, 2), people_r)
    d = people_terms[DT_D]
    cand_t = d - people_r <= rng_m  # in range
    inside = d <= people_r
    if count_nonzero(inside):
        # the sensor sits inside the disk: it fills the view, whatever the FOV or occluders
        out[cand_t & inside] = 1.0
        cand_t &= ~inside
    tgt = cand_t.nonzero()[0]
    nt = tgt.shape[0]
    if nt == 0:
        return out
    full_fov = spec.fov_rad >= _TWO_PI - 1e-12

    # ---- disk occluders: people in range (the targets, first), then circle obstacles in range
    # rows fx, fy, d2, d, r / d (= sin of the half-extent: d > r here), its asin, bearing, r
    tt = people_terms if nt == n else people_terms.take(tgt, axis=1)
    oxy, od, s_a, ohalf, opsi, orad = tt[0:2], tt[DT_D], tt[DT_RATIO], tt[DT_HALF], tt[DT_PHI], tt[DT_R]
    circ = static_world.circles
    if circ.shape[0]:
        gx = circ[:, 0] - sx
        gy = circ[:, 1] - sy
        gd = np.hypot(gx, gy)
        keep = (gd - circ[:, 2] <= rng_m) & (gd > circ[:, 2])
        if count_nonzero(keep):
            gr = circ[keep, 2]
            g_xy = np.stack((gx[keep], gy[keep]))
            g_d = gd[keep]
            g_s = np.minimum(gr / g_d, 1.0)
            oxy = np.concatenate((oxy, g_xy), axis=1)
            od = np.concatenate((od, g_d))
            s_a = np.concatenate((s_a, g_s))
            ohalf = np.concatenate((ohalf, np.arcsin(g_s)))
            opsi = np.concatenate((opsi, np.arctan2(g_xy[1], g_xy[0])))
            orad = np.concatenate((orad, gr))
    nd = od.shape[0]
    c_a = np.sqrt(1.0 - s_a * s_a)
    # unit vector of each disk's lower tangent ray (its centre direction turned by -half):
    # ((ox c + oy s) / d, (oy c - ox s) / d), the products of both coordinates at once
    pc = oxy * c_a
    ps = oxy * s_a
    lxy = np.empty((2, nd))
    np.add(pc[0], ps[1], out=lxy[0])
    np.subtract(pc[1], ps[0], out=lxy[1])
    lxy /= od
    oa = orad * orad - od * od  # first hit along unit u: q - sqrt(q^2 + oa), q = f . u
    phi, hw = opsi[:nt], ohalf[:nt]
    neg_hw = -hw

    # ---- segment occluders: front-facing polygon edges whose line is within range
    n_seg = 0
    if static_world.segments.shape[0]:
        a0, rlen, facing, work = _segment_cache(static_world, rng_m)
        ax = np.subtract(a0[0], sx, out=work[0])
        ay = np.subtract(a0[1], sy, out=work[1])
        num = np.subtract(ax * work[5], ay * work[4], out=work[6])  # cross(a - s, e)
        # back faces of a closed polygon never occlude more than its front faces do
        keep = ((np.abs(num) <= rlen) & (num * facing > 0.0)).nonzero()[0]
        if keep.shape[0]:
            np.add(work[0:2], work[4:6], out=work[2:4])  # b - s = (a - s) + e
            # rows: a - s (x, y), b - s (x, y), e (x, y), cross(a - s, e)
            kept = work.take(keep, axis=1)
            axy, bxy = kept[0:2], kept[2:4]
            ang = np.arctan2(kept[1:4:2], kept[0:4:2])  # bearings of a and b (one call)
            a1 = ang[0]
            dlt = ang[1] - a1
            adl = np.abs(dlt)
            if count_nonzero(adl > 3.0):
                delta = _wrap_diff(dlt)
                half = 0.5 * np.abs(delta)
            else:  # |dlt| <= 3 < pi: rint(dlt / 2 pi) = 0 and dlt - 0.0 == dlt (as _wrap_diff)
                delta = dlt
                half = 0.5 * adl
            # the endpoint at the arc's lower end
            pxy = np.where(delta >= 0.0, axy, bxy)
            n_seg = keep.shape[0]
            psi = np.concatenate((opsi, a1 + 0.5 * delta))
            halves = np.concatenate((ohalf, half))
            olxy = np.concatenate((lxy, pxy / np.hypot(pxy[0], pxy[1])), axis=1)
    if n_seg == 0:
        psi, halves, olxy = opsi, ohalf, lxy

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
        out[tgt] = 1.0
        return out
    # the ray through the overlap's lower end: the target's lower tangent or the occluder's
    # (lo == -hw exactly when rm <= -hw: lo is max(rm, -hw)); the targets are the first
    # columns of olxy, so one gather picks either
    uxy = olxy.take(np.where(lo_p == neg_hw[ti], ti, oj), axis=1)
    k_d = int(count_nonzero(cand[:nd]))  # pairs are occluder-major: disks first, then edges
    # first hits along u of the target (all pairs) and of the disk occluders (the first k_d
    # pairs) in one pass: t = q - sqrt(max(q^2 + oa, 0)), q = f . u
    if k_d:
        jt = np.concatenate((ti, oj[:k_d]))
        pq = oxy.take(jt, axis=1)
        np.multiply(pq[:, :npair], uxy, out=pq[:, :npair])
        np.multiply(pq[:, npair:], uxy[:, :k_d], out=pq[:, npair:])
    else:
        jt = ti
        pq = oxy.take(jt, axis=1) * uxy
    q = pq[0] + pq[1]
    t_hit = q - np.sqrt(np.maximum(q * q + oa.take(jt), 0.0))
    t_tgt = t_hit[:npair]
    if k_d == npair:
        front = t_hit[npair:] < t_tgt
    else:
        front = np.empty(npair, dtype=bool)
        np.less(t_hit[npair:], t_tgt[:k_d], out=front[:k_d])
        js = oj[k_d:] - nd
        ux = uxy[0, k_d:]
        uy = uxy[1, k_d:]
        es = kept[4:7].take(js, axis=1)  # e (x, y), cross(a - s, e)
        denom = ux * es[1] - uy * es[0]
        ok = denom != 0.0
        if count_nonzero(ok) == ok.shape[0]:
            t_seg = es[2] / denom
            np.logical_and(t_seg >= 0.0, t_seg < t_tgt[k_d:], out=front[k_d:])
        else:
            t_seg = es[2] / np.where(ok, denom, 1.0)  # where denom == 0 (ok false) the value is not used
            np.logical_and(ok & (t_seg >= 0.0), t_seg < t_tgt[k_d:], out=front[k_d:])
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
        out[tgt] = 1.0
        return out
    covered = _grouped_union_length(g, lo_e, hi_e, neg_hw)
    out[tgt] = np.minimum(np.maximum(1.0 - covered / (2.0 * hw), 0.0), 1.0)
    return out


def _grouped_union_length(g: IntArray, lo: FloatArray, hi: FloatArray, floor: FloatArray) -> FloatArray:
    """Length of the union of the intervals ``[lo[k], hi[k]]`` of each group ``g[k]`` in
    ``0..len(floor)-1``, all at or above ``floor[g]``; (len(floor),).

    Sorted by (group, lo); the running maximum of ``hi`` restarts at each group because it
    is taken over the complex numbers ``g + i hi``, which numpy orders lexicographically."""
    order = np.lexsort((lo, g))
    gs = g[order]
    lo_s = lo[order]
    hi_s = hi[order]
    key = np.empty(gs.shape[0], dtype=np.complex128)
    key.real = gs
    key.imag = hi_s
    run = np.maximum.accumulate(key).imag
    prev = floor[gs]
    same = gs[1:] == gs[:-1]
    prev[1:] = np.where(same, run[:-1], prev[1:])  # run >= floor: every hi lies above it
    contrib = np.maximum(hi_s - np.maximum(lo_s, prev), 0.0)
    return np.bincount(gs, weights=contrib, minlength=floor.shape[0])  # type: ignore[return-value]
