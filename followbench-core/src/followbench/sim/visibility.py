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

from followbench.sim.world import StaticWorld
from followbench.types import FloatArray, VisibilitySpec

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


def visible_fractions(
    sensor_xy: FloatArray | tuple[float, float],
    sensor_theta: float,
    people_xy: FloatArray,
    people_r: FloatArray,
    static_world: StaticWorld,
    spec: VisibilitySpec,
) -> FloatArray:
    """Visible fraction of each person's angular extent seen from the sensor, shape (N,),
    values in [0, 1]; see the module docstring for the exact definition. ``sensor_xy``
    (m) and ``sensor_theta`` (rad) are the sensor pose in the world frame; ``people_xy``
    (N, 2) and ``people_r`` (N,) the people's centres and radii (m)."""
    sx, sy = float(sensor_xy[0]), float(sensor_xy[1])
    n = people_r.shape[0]
    out = np.zeros(n)
    if n == 0:
        return out
    rng_m = spec.range_m
    fx = people_xy[:, 0] - sx
    fy = people_xy[:, 1] - sy
    d2 = fx * fx + fy * fy
    d = np.sqrt(d2)
    in_range = d - people_r <= rng_m
    inside = d <= people_r
    # the sensor sits inside the disk: it fills the view, whatever the FOV or occluders
    out[in_range & inside] = 1.0
    tgt = np.flatnonzero(in_range & ~inside)
    if tgt.shape[0] == 0:
        return out
    full_fov = spec.fov_rad >= _TWO_PI - 1e-12

    # ---- disk occluders (rows of a table): people in range (the targets, first), then
    #      circle obstacles in range; id -1 for obstacles
    tab = np.vstack((fx, fy, people_r, np.arange(n, dtype=np.float64), d))[:, tgt]
    circ = static_world.circles
    if circ.shape[0]:
        gx = circ[:, 0] - sx
        gy = circ[:, 1] - sy
        gd = np.hypot(gx, gy)
        keep = (gd - circ[:, 2] <= rng_m) & (gd > circ[:, 2])
        if keep.any():
            ctab = np.vstack((gx, gy, circ[:, 2], np.full(gx.shape[0], -1.0), gd))[:, keep]
            tab = np.concatenate((tab, ctab), axis=1)
    ox, oy, orad, _, od = tab
    nt = tgt.shape[0]
    opsi = np.arctan2(oy, ox)
    s_a = np.minimum(orad / od, 1.0)  # sin of the half-extent
    c_a = np.sqrt(1.0 - s_a * s_a)
    ohalf = np.arcsin(s_a)
    # unit vector of each disk's lower tangent ray (its centre direction turned by -half)
    lx = (ox * c_a + oy * s_a) / od
    ly = (oy * c_a - ox * s_a) / od
    oa = orad * orad - od * od  # first hit along unit u: q - sqrt(q^2 + oa), q = f . u
    phi, hw = opsi[:nt, None], ohalf[:nt, None]  # (T, 1)
    tx, ty, ta = ox[:nt, None], oy[:nt, None], oa[:nt, None]
    tlx, tly = lx[:nt, None], ly[:nt, None]

    def target_hit(ux: FloatArray, uy: FloatArray) -> FloatArray:
        q = tx * ux + ty * uy
        return q - np.sqrt(np.maximum(q * q + ta, 0.0))  # type: ignore[no-any-return]

    # The overlap's lower end is the lower tangent of the target or of the occluder: a ray
    # in the (closed) overlap, computed without trigonometry on (T, J) arrays.
    rel = _wrap_diff(opsi - phi)  # (T, J) occluder bearing relative to the target's
    lo_d = np.maximum(rel - ohalf, -hw)
    hi_d = np.minimum(rel + ohalf, hw)
    use_t = rel - ohalf <= -hw
    ux = np.where(use_t, tlx, lx)
    uy = np.where(use_t, tly, ly)
    q = ox * ux + oy * uy
    t_occ = q - np.sqrt(np.maximum(q * q + oa, 0.0))
    front = (hi_d > lo_d) & (t_occ < target_hit(ux, uy))
    front[:, :nt] &= ~np.eye(nt, dtype=bool)  # a person never occludes itself
    los, his, fronts = [lo_d], [hi_d], [front]

    # ---- segment occluders: front-facing polygon edges whose line is within range
    segs = static_world.segments
    if segs.shape[0]:
        ax = segs[:, 0, 0] - sx
        ay = segs[:, 0, 1] - sy
        ex = segs[:, 1, 0] - segs[:, 0, 0]
        ey = segs[:, 1, 1] - segs[:, 0, 1]
        num = ax * ey - ay * ex  # cross(a - s, e)
        keep = np.abs(num) <= rng_m * np.hypot(ex, ey)
        # back faces of a closed polygon never occlude more than its front faces do
        keep &= num * static_world.segment_facing > 0.0
        if keep.any():
            ax, ay, ex, ey, num = np.vstack((ax, ay, ex, ey, num))[:, keep]
            bx, by = ax + ex, ay + ey
            a1 = np.arctan2(ay, ax)
            delta = _wrap_diff(np.arctan2(by, bx) - a1)
            half = 0.5 * np.abs(delta)
            lower_a = delta >= 0.0  # the endpoint at the arc's lower end
            px = np.where(lower_a, ax, bx)
            py = np.where(lower_a, ay, by)
            pd = np.hypot(px, py)
            rel = _wrap_diff(a1 + 0.5 * delta - phi)
            lo_s = np.maximum(rel - half, -hw)
            hi_s = np.minimum(rel + half, hw)
            use_t = rel - half <= -hw
            ux = np.where(use_t, tlx, px / pd)
            uy = np.where(use_t, tly, py / pd)
            denom = ux * ey - uy * ex
            ok = (hi_s > lo_s) & (denom != 0.0)
            t_seg = np.divide(num, denom, out=np.full(denom.shape, np.inf), where=ok)
            los.append(lo_s)
            his.append(hi_s)
            fronts.append(ok & (t_seg >= 0.0) & (t_seg < target_hit(ux, uy)))

    # ---- field of view: the blocked arc (and its copy one turn down), in i's frame
    if not full_fov:
        half_fov = 0.5 * spec.fov_rad
        df = _wrap_diff(sensor_theta - phi)  # (T, 1)
        lo_f = np.maximum(np.hstack((df + half_fov, df - _TWO_PI + half_fov)), -hw)
        hi_f = np.minimum(np.hstack((df + _TWO_PI - half_fov, df - half_fov)), hw)
        los.append(lo_f)
        his.append(hi_f)
        fronts.append(hi_f > lo_f)

    front = np.concatenate(fronts, axis=1) if len(fronts) > 1 else fronts[0]
    lo_all = np.concatenate(los, axis=1) if len(los) > 1 else los[0]
    hi_all = np.concatenate(his, axis=1) if len(his) > 1 else his[0]
    cols = front.any(axis=0)  # only occluders that cover some target enter the sort
    if not cols.all():
        front, lo_all, hi_all = front[:, cols], lo_all[:, cols], hi_all[:, cols]
    if front.shape[1] == 0:
        out[tgt] = 1.0
        return out
    lo_all = np.where(front, lo_all, -hw)
    hi_all = np.where(front, hi_all, -hw)
    covered = union_length(lo_all, hi_all, -hw[:, 0])
    out[tgt] = np.clip(1.0 - covered / (2.0 * hw[:, 0]), 0.0, 1.0)
    return out
