"""Compiled kernels of the MPC family's hot path (numba, ``@njit(cache=True, fastmath=False)``).

At the MPC's sizes (horizon 10, at most 5 obstacle slots, 4 edges) a numpy call costs 1-20 us
whatever it computes, and one ``plan()`` made about 1500 of them (docs/planners-mpc.md,
"Timings"). These kernels do the same arithmetic as the numpy code they replace, operation for
operation, in loops: exact IEEE semantics (no fast-math, no fused multiply-add, numpy's error
model: a division by zero gives inf / nan, never an exception), every sum in the order numpy
sums it (:func:`pairwise_sum` for whole-array sums, left to right along a short last axis, as
numpy's reductions and einsum do at these sizes), ``argmin`` keeping the first minimum. So the
plans are the ones of the numpy code bit for bit; each kernel is tested against its numpy
reference (tests/planners/test_mpc_kernels.py), which stays in the code as the documented
definition:

* :func:`box_polygon_distance` <- ``geometry._box_polygon_distance_numpy``;
  :func:`point_polygon_distance` <- ``geometry._point_polygon_distance_numpy``;
* :func:`rollout` <- ``rda._rollout_numpy``; :func:`project` <- ``RDASolver._project_numpy``;
* :func:`qp_values` <- ``RDASolver._qp_values_numpy`` (the certificate dual step of the
  accelerated variant, the default; the other variants use the numpy code);
* :func:`certificate_step` <- the certificate branch of the ADMM iteration in
  ``RDASolver._dual_step_numpy`` (rectangles, points and disks; other polygons use the numpy code).

The compiled code is cached beside this file (``__pycache__``); where that directory is not
writable numba compiles in memory at the first call of each process instead (about a few
seconds, docs/planners-mpc.md).
"""

from __future__ import annotations

import itertools
import math

import numpy as np

from followbench.types import FloatArray
from followbench_planners._jit import jit

__all__ = [
    "argsort4_table",
    "box_polygon_distance",
    "certificate_step",
    "pairwise_sum",
    "point_polygon_distance",
    "project",
    "qp_values",
    "rollout",
    "two_smallest",
    "warm_up",
]

_jit = jit


#: geometry._MIN_EDGE squared: shorter edges are padding
_MIN_EDGE2 = 1e-9 * 1e-9


@_jit
def pairwise_sum(a: FloatArray) -> float:  # pragma: no cover - compiled
    """The sum of a 1-D contiguous array in numpy's order (``np.add.reduce``'s pairwise
    summation: blocks of 128 split in halves, eight accumulators inside a block)."""
    n = a.size
    if n < 8:
        res = -0.0
        for i in range(n):
            res += a[i]
        return res
    if n <= 128:
        r0, r1, r2, r3 = a[0], a[1], a[2], a[3]
        r4, r5, r6, r7 = a[4], a[5], a[6], a[7]
        i = 8
        end = n - n % 8
        while i < end:
            r0 += a[i]
            r1 += a[i + 1]
            r2 += a[i + 2]
            r3 += a[i + 3]
            r4 += a[i + 4]
            r5 += a[i + 5]
            r6 += a[i + 6]
            r7 += a[i + 7]
            i += 8
        res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
        while i < n:
            res += a[i]
            i += 1
        return res
    n2 = n // 2
    n2 -= n2 % 8
    return pairwise_sum(a[:n2]) + pairwise_sum(a[n2:])


# ----------------------------------------------------------------------------- geometry


@_jit
def _box_pair(
    v: FloatArray, hx: float, hy: float, dist: FloatArray, normal: FloatArray, box: FloatArray, n: int
) -> None:  # pragma: no cover - compiled
    """Pair ``n`` of :func:`box_polygon_distance` (``v`` (N, E, 2))."""
    e_ = v.shape[1]
    best = math.inf
    bi = 0
    gx = gy = 0.0
    bx = by = 0.0
    # (a) polygon vertices to the box: clamp
    for e in range(e_):
        px, py = v[n, e, 0], v[n, e, 1]
        cx = min(max(px, -hx), hx)
        cy = min(max(py, -hy), hy)
        ddx = cx - px
        ddy = cy - py
        d2 = ddx * ddx + ddy * ddy
        if d2 < best or (bi == 0 and e == 0):
            best, bi, gx, gy, bx, by = d2, e, ddx, ddy, cx, cy
    # (b) box corners to polygon edges (corner-major candidates after the E vertex ones)
    for k in range(4):
        chx = hx if (k == 0 or k == 3) else -hx
        chy = hy if k < 2 else -hy
        for e in range(e_):
            nx_ = e + 1 if e + 1 < e_ else 0
            px, py = v[n, e, 0], v[n, e, 1]
            edx = v[n, nx_, 0] - px
            edy = v[n, nx_, 1] - py
            ee = edx * edx + edy * edy
            inv_ee = 1.0 / ee if ee > _MIN_EDGE2 else 0.0
            rx = chx - px
            ry = chy - py
            t = rx * edx + ry * edy
            t *= inv_ee
            t = max(t, 0.0)
            t = min(t, 1.0)
            ddx = rx - t * edx
            ddy = ry - t * edy
            d2 = ddx * ddx + ddy * ddy
            if d2 < best:
                best, bi, gx, gy, bx, by = d2, e_ + k * e_ + e, ddx, ddy, chx, chy
    d = math.sqrt(best)
    # separating axes: +x, -x, +y, -y (box) and the polygon's outward normals
    vmaxx = vmaxy = -math.inf
    vminx = vminy = math.inf
    for e in range(e_):
        px, py = v[n, e, 0], v[n, e, 1]
        vmaxx = max(vmaxx, px)
        vmaxy = max(vmaxy, py)
        vminx = min(vminx, px)
        vminy = min(vminy, py)
    depth = vmaxx + hx
    j = 0
    o = hx - vminx
    if o < depth:
        depth, j = o, 1
    o = vmaxy + hy
    if o < depth:
        depth, j = o, 2
    o = hy - vminy
    if o < depth:
        depth, j = o, 3
    ux = uy = 0.0
    for e in range(e_):
        nx_ = e + 1 if e + 1 < e_ else 0
        px, py = v[n, e, 0], v[n, e, 1]
        edx = v[n, nx_, 0] - px
        edy = v[n, nx_, 1] - py
        ee = edx * edx + edy * edy
        if ee > _MIN_EDGE2:
            inv_ln = 1.0 / math.sqrt(ee)
            nrx = edy * inv_ln
            nry = edx * -inv_ln
            sa = nrx * px + nry * py
            sa += abs(nrx) * hx
            sa += abs(nry) * hy
            if sa < depth:
                depth, j, ux, uy = sa, 4 + e, nrx, nry
    if depth <= 0.0 and d > 0.0:
        inv = 1.0 / d
        dist[n] = d
        normal[n, 0] = gx * inv
        normal[n, 1] = gy * inv
        box[n, 0] = bx
        box[n, 1] = by
        return
    if j < 4:
        ux = 1.0 if j == 0 else (-1.0 if j == 1 else 0.0)
        uy = 1.0 if j == 2 else (-1.0 if j == 3 else 0.0)
    normal[n, 0] = ux
    normal[n, 1] = uy
    dist[n] = -max(depth, 0.0)
    box[n, 0] = (-np.sign(ux) * hx) if abs(ux) > 1e-12 else 0.0
    box[n, 1] = (-np.sign(uy) * hy) if abs(uy) > 1e-12 else 0.0


@_jit
def box_polygon_distance(
    v: FloatArray, hx: float, hy: float, dist: FloatArray, normal: FloatArray, box: FloatArray
) -> None:  # pragma: no cover - compiled
    """:func:`~followbench_planners.mpc.geometry.box_polygon_distance` of ``v`` (N, E, 2) into
    ``dist`` (N,), ``normal`` (N, 2), ``box`` (N, 2)."""
    for n in range(v.shape[0]):
        _box_pair(v, hx, hy, dist, normal, box, n)


# ----------------------------------------------------------------------------- roll-out, projection


@_jit
def point_polygon_distance(px: float, py: float, v: FloatArray, out: FloatArray) -> None:  # pragma: no cover - compiled
    """``geometry._point_polygon_distance_numpy`` of the point (px, py) and polygons ``v`` (K, E, 2)
    into ``out`` (K,): the same operations per edge (the minimum over the edges is exact in any
    order)."""
    K, E = v.shape[0], v.shape[1]
    for k in range(K):
        best = math.inf
        inside = True
        any_real = False
        for e in range(E):
            n = e + 1 if e + 1 < E else 0
            vx = v[k, e, 0] - px
            vy = v[k, e, 1] - py
            ex = (v[k, n, 0] - px) - vx
            ey = (v[k, n, 1] - py) - vy
            ee = ex * ex + ey * ey
            real = ee > _MIN_EDGE2
            t = -(vx * ex + vy * ey) / (ee if real else 1.0)
            t = 0.0 if t < 0.0 else (1.0 if t > 1.0 else t)
            qx = vx + t * ex
            qy = vy + t * ey
            q2 = qx * qx + qy * qy
            if q2 < best:
                best = q2
            if real:
                any_real = True
                if not (ey * vx - ex * vy >= 0.0):
                    inside = False
        out[k] = 0.0 if (inside and any_real) else math.sqrt(best)


@_jit
def _sinc_taylor(a: float) -> float:  # pragma: no cover - compiled
    a2 = a * a
    return 1.0 + a2 * (-1.0 / 6.0 + a2 * (1.0 / 120.0 + a2 * (-1.0 / 5040.0 + a2 * (1.0 / 362880.0))))


@_jit
def _dsinc_taylor(a: float) -> float:  # pragma: no cover - compiled
    a2 = a * a
    return a * (-1.0 / 3.0 + a2 * (1.0 / 30.0 + a2 * (-1.0 / 840.0 + a2 * (1.0 / 45360.0))))


@_jit
def _sinc_closed(a: float) -> float:  # pragma: no cover - compiled
    if abs(a) < 1e-4:
        return 1.0 - a * a / 6.0
    return math.sin(a) / a


@_jit
def _dsinc_closed(a: float) -> float:  # pragma: no cover - compiled
    if abs(a) < 1e-4:
        return -a / 3.0
    return (a * math.cos(a) - math.sin(a)) / (a * a)


@_jit
def rollout(
    state: FloatArray, u: FloatArray, dt: float, exact: bool, out: FloatArray, arcs: FloatArray
) -> None:  # pragma: no cover - compiled
    """``rda._rollout``: the states (T+1, 3) of controls ``u`` (T, 2) into ``out``, and into
    ``arcs`` (6, T) its sinc(w dt / 2), mid-step heading, their cosine and sine, and the cosine
    and sine of theta_1..theta_T."""
    T = u.shape[0]
    out[0, 0] = state[0]
    out[0, 1] = state[1]
    acc = 0.0
    out[0, 2] = 0.0 + state[2]
    for t in range(T):
        acc += u[t, 1] * dt
        out[t + 1, 2] = acc + state[2]
    hdt = 0.5 * dt
    big = False
    if exact:
        for t in range(T):
            if abs(hdt * u[t, 1]) > 0.2:
                big = True
    ax = 0.0
    ay = 0.0
    for t in range(T):
        if exact:
            half = hdt * u[t, 1]
            s = _sinc_closed(half) if big else _sinc_taylor(half)
            phi = out[t, 2] + half
        else:
            s = 1.0
            phi = out[t, 2]
        step = u[t, 0] * dt * s
        c = math.cos(phi)
        sn = math.sin(phi)
        ax += step * c
        ay += step * sn
        out[t + 1, 0] = ax + state[0]
        out[t + 1, 1] = ay + state[1]
        arcs[0, t] = s
        arcs[1, t] = phi
        arcs[2, t] = c
        arcs[3, t] = sn
        arcs[4, t] = math.cos(out[t + 1, 2])
        arcs[5, t] = math.sin(out[t + 1, 2])


@_jit
def project(
    u: FloatArray, lo: FloatArray, hi: FloatArray, rv: float, rw: float, out: FloatArray
) -> None:  # pragma: no cover - compiled
    """``RDASolver._project``: each control clipped to its box (T, 2) and to the rate limits
    ``rv``, ``rw`` from the previous one, into ``out``."""
    pv = pw = 0.0
    for t in range(u.shape[0]):
        lv, lw, hv, hw = lo[t, 0], lo[t, 1], hi[t, 0], hi[t, 1]
        if t:
            lv, hv = max(lv, pv - rv), min(hv, pv + rv)
            lw, hw = max(lw, pw - rw), min(hw, pw + rw)
        v, w = u[t, 0], u[t, 1]
        pv = lv if v < lv else (hv if v > hv else v)
        pw = lw if w < lw else (hw if w > hw else w)
        out[t, 0] = pv
        out[t, 1] = pw


# ----------------------------------------------------------------------------- the QP values


def argsort4_table() -> np.ndarray:
    """``np.argsort`` of four numbers by their pattern of ties (256, 4): row ``sum_k r_k 4^k`` for
    the dense ranks ``r`` (0 = smallest, equal numbers equal ranks). numpy's sort of four numbers
    is a comparison sort, so its order depends on that pattern alone; it is not stable (a SIMD
    network on some machines), so the table is taken from the running numpy itself."""
    table = np.full((256, 4), -1, np.int64)
    for r in itertools.product(range(4), repeat=4):
        if sorted(set(r)) == list(range(max(r) + 1)):
            table[r[0] + 4 * r[1] + 16 * r[2] + 64 * r[3]] = np.argsort(np.array(r, float))
    return table


@_jit
def two_smallest(x: FloatArray, table: np.ndarray) -> tuple[int, int]:  # pragma: no cover - compiled
    """The first two indices of ``np.argsort(x)`` for four numbers ``x`` (``table``:
    :func:`argsort4_table`); (-1, -1) if one is NaN."""
    key = 0
    w = 1
    for k in range(4):
        if x[k] != x[k]:
            return -1, -1
        rk = 0
        for j in range(4):
            if x[j] < x[k]:
                first = True
                for i in range(j):
                    if x[i] == x[j]:
                        first = False
                if first:
                    rk += 1
        key += rk * w
        w *= 4
    return table[key, 0], table[key, 1]


@_jit
def qp_values(
    x0: FloatArray,
    s_bar: FloatArray,
    u_bar: FloatArray,
    arcs: FloatArray,
    ref: FloatArray,
    vref: float,
    lo_u: FloatArray,
    hi_u: FloatArray,
    lam: FloatArray,
    zeta: FloatArray,
    bpt: FloatArray,
    A: FloatArray,
    bt: FloatArray,
    radii: FloatArray,
    cb: FloatArray,
    dt: float,
    exact: bool,
    ws: float,
    wu: float,
    exact_penalty: float,
    M: int,
    tie_m: float,
    argsort4: np.ndarray,
    off: np.ndarray,
    e_th: np.ndarray,
    e_v: np.ndarray,
    e_w: np.ndarray,
    e_cx: np.ndarray,
    e_cy: np.ndarray,
    e_cth: np.ndarray,
    e_cd: np.ndarray,
    q: FloatArray,
    lo: FloatArray,
    hi: FloatArray,
    data: FloatArray,
    wv: FloatArray,
) -> bool:  # pragma: no cover - compiled
    """``RDASolver._qp_values`` for the certificate dual step of the accelerated variant, without
    the extra cost (added by the caller) and with the diagonal P unchanged (its constant part is
    the whole of it here): ``q``, ``lo``, ``hi`` hold the constant parts on entry and the values on
    return; the constraint values are written into ``data`` at the QP's entry indices ``e_*``;
    ``off``: the QP's offsets (iU, iD, iW, r_box_u, r_w, r_cpl); ``wv`` (T, 3): the w entries of the
    dynamics rows (the third column -dt); ``argsort4``: :func:`argsort4_table`. Returns False
    (nothing written) where a corner's projection is NaN (the caller uses the numpy code)."""
    T = u_bar.shape[0]
    n_act = lam.shape[0]
    E = lam.shape[2]
    iU, iW, r_box_u, r_w, r_cpl = off[0], off[2], off[3], off[4], off[5]
    # the two nearest corners first (the only step that can refuse)
    order0 = np.empty(n_act * T, np.int64)
    order1 = np.empty(n_act * T, np.int64)
    proj = np.empty(4)
    ox = np.empty((T, 4))
    oy = np.empty((T, 4))
    for t in range(T):
        c, s = arcs[4, t], arcs[5, t]
        for k in range(4):
            ox[t, k] = c * cb[k, 0] - s * cb[k, 1]
            oy[t, k] = s * cb[k, 0] + c * cb[k, 1]
    yx = np.empty((n_act, T))
    yy = np.empty((n_act, T))
    for m in range(n_act):
        for t in range(T):
            sx = lam[m, t, 0] * A[m, 0, 0]
            sy = lam[m, t, 0] * A[m, 0, 1]
            for e in range(1, E):
                sx += lam[m, t, e] * A[m, e, 0]
                sy += lam[m, t, e] * A[m, e, 1]
            yx[m, t] = sx
            yy[m, t] = sy
            for k in range(4):
                proj[k] = sx * ox[t, k] + sy * oy[t, k]
            # the two nearest corners in numpy's argsort order (ties are common: a certificate normal along
            # a body axis makes two corners project equally)
            a, b = two_smallest(proj, argsort4)
            if a < 0:
                return False
            order0[m * T + t] = a
            order1[m * T + t] = b
    # the tracking part
    m2ws = -2.0 * ws
    for t in range(T):
        for k in range(3):
            q[3 * t + k] = m2ws * ref[t + 1, k]
        q[iU + 2 * t] = -2.0 * wu * vref
    # the dynamics, linearised at the nominal (rda._linearise, with the roll-out's arcs)
    hdt = 0.5 * dt
    big = False
    if exact:
        for t in range(T):
            if abs(hdt * u_bar[t, 1]) > 0.2:
                big = True
    for t in range(T):
        th = s_bar[t, 2]
        v = u_bar[t, 0]
        w = u_bar[t, 1]
        s, c, sn = arcs[0, t], arcs[2, t], arcs[3, t]
        if exact:
            a_ = hdt * w
            ds = _dsinc_closed(a_) if big else _dsinc_taylor(a_)
            ds = hdt * ds
        else:
            ds = 0.0
        vdt = v * dt
        vs = vdt * s
        j00 = -vdt * s * sn
        j10 = vs * c
        j01 = dt * s * c
        j11 = dt * s * sn
        if exact:
            j02 = vdt * (ds * c - s * sn * 0.5 * dt)
            j12 = vdt * (ds * sn + s * c * 0.5 * dt)
        else:
            j02 = j12 = 0.0
        c0 = vs * c - (j00 * th + j02 * w + j01 * v)
        c1 = vs * sn - (j10 * th + j12 * w + j11 * v)
        if t >= 1:
            data[e_th[2 * (t - 1)]] = -j00
            data[e_th[2 * (t - 1) + 1]] = -j10
        data[e_v[2 * t]] = -j01
        data[e_v[2 * t + 1]] = -j11
        wv[t, 0] = -j02
        wv[t, 1] = -j12
        data[e_w[3 * t]] = wv[t, 0]
        data[e_w[3 * t + 1]] = wv[t, 1]
        data[e_w[3 * t + 2]] = wv[t, 2]
        if t == 0:
            c0 += x0[0] + j00 * x0[2]
            c1 += x0[1] + j10 * x0[2]
            lo[2] = x0[2]
        lo[3 * t] = c0
        lo[3 * t + 1] = c1
    for i in range(3 * T):
        hi[i] = lo[i]
    for i in range(2 * T):
        lo[r_box_u + i] = lo_u[i]
        hi[r_box_u + i] = hi_u[i]
    # the coupling rows (two per slot and step, c-major blocks of M T), inactive slots zero / -inf
    MT = M * T
    for r in range(2):
        for i in range(MT):
            data[e_cx[r * MT + i]] = 0.0
            data[e_cy[r * MT + i]] = 0.0
            data[e_cth[r * MT + i]] = 0.0
            data[e_cd[r * MT + i]] = 0.0
            lo[r_cpl + r * MT + i] = -math.inf
    for m in range(n_act):
        for t in range(T):
            i = m * T + t
            c, s = arcs[4, t], arcs[5, t]
            th = s_bar[t + 1, 2]
            lb = lam[m, t, 0] * bt[m, t, 0]
            for e in range(1, E):
                lb += lam[m, t, e] * bt[m, t, e]
            base = lb + radii[m] - zeta[m, t]
            bx, by = bpt[m, t, 0], bpt[m, t, 1]
            yx_, yy_ = yx[m, t], yy[m, t]
            pb = yx_ * (c * bx - s * by) + yy_ * (s * bx + c * by)
            db = yx_ * (-s * bx - c * by) + yy_ * (c * bx - s * by)
            data[e_cx[i]] = yx_
            data[e_cy[i]] = yy_
            data[e_cd[i]] = -1.0
            data[e_cth[i]] = db
            lo[r_cpl + i] = base - pb + db * th
            k0, k1 = order0[i], order1[i]
            p0 = yx_ * ox[t, k0] + yy_ * oy[t, k0]
            p1 = yx_ * ox[t, k1] + yy_ * oy[t, k1]
            d1 = -yx_ * oy[t, k1] + yy_ * ox[t, k1]
            if p1 - p0 < tie_m:
                data[e_cx[MT + i]] = yx_
                data[e_cy[MT + i]] = yy_
                data[e_cd[MT + i]] = -1.0
                data[e_cth[MT + i]] = d1
                lo[r_cpl + MT + i] = base - p1 + d1 * th
            q[iW + i] = exact_penalty
            lo[r_w + i] = 0.0
    return True


# ----------------------------------------------------------------------------- the dual step


@_jit
def certificate_step(
    verts: FloatArray,
    s_bar: FloatArray,
    arcs: FloatArray,
    hx: float,
    hy: float,
    radii: FloatArray,
    d_bar: FloatArray,
    lam: FloatArray,
    mu: FloatArray,
    z: FloatArray,
    zeta: FloatArray,
    bpt: FloatArray,
    A: FloatArray,
    bt: FloatArray,
    h4: FloatArray,
    beta: float,
    penetration: bool,
    lam_new: FloatArray,
    mu_new: FloatArray,
    z_new: FloatArray,
    zeta_new: FloatArray,
    bpt_new: FloatArray,
    dist_t: FloatArray,
    parts: FloatArray,
) -> float:  # pragma: no cover - compiled
    """The certificate branch of the ADMM iteration for rectangle / point slots: the distance
    certificates at the nominal ``s_bar`` (the obstacles ``verts`` (Ma, T, E, 2) in each step's
    body frame, :func:`box_polygon_distance`), their multipliers (``lambda = max(0, A y)``,
    ``mu = (q+, q-)``), the undamped dual residual (returned; its lambda / mu / z parts into
    ``parts`` (3,)), the damped update with weight ``beta`` (< 1) and the new zeta, the
    clearance of each step ``dist_t`` (T,)."""
    Ma, T, E = verts.shape[0], verts.shape[1], verts.shape[2]
    body = np.empty((Ma * T, E, 2))
    for m in range(Ma):
        for t in range(T):
            c, s = arcs[4, t], arcs[5, t]
            for e in range(E):
                dx = verts[m, t, e, 0] - s_bar[t + 1, 0]
                dy = verts[m, t, e, 1] - s_bar[t + 1, 1]
                body[m * T + t, e, 0] = c * dx + s * dy
                body[m * T + t, e, 1] = -s * dx + c * dy
    dist = np.empty(Ma * T)
    normal = np.empty((Ma * T, 2))
    box = np.empty((Ma * T, 2))
    box_polygon_distance(body, hx, hy, dist, normal, box)
    value = np.empty((Ma, T))
    for t in range(T):
        dist_t[t] = math.inf
    for m in range(Ma):
        for t in range(T):
            i = m * T + t
            nx_, ny_ = normal[i, 0], normal[i, 1]
            val = dist[i]
            if not penetration and dist[i] <= 0.0:
                nx_ = ny_ = 0.0
                val = 0.0
            dist_t[t] = min(dist_t[t], dist[i] - radii[m])
            c, s = arcs[4, t], arcs[5, t]
            wx = c * nx_ - s * ny_
            wy = s * nx_ + c * ny_
            for e in range(E):
                lam_new[m, t, e] = max(A[m, e, 0] * wx + A[m, e, 1] * wy, 0.0)
            qx, qy = -nx_, -ny_
            mu_new[m, t, 0] = max(qx, 0.0)
            mu_new[m, t, 1] = max(qy, 0.0)
            mu_new[m, t, 2] = max(-qx, 0.0)
            mu_new[m, t, 3] = max(-qy, 0.0)
            bpt_new[m, t, 0] = box[i, 0]
            bpt_new[m, t, 1] = box[i, 1]
            value[m, t] = val
    sq = np.empty(Ma * T * E)
    sq4 = np.empty(Ma * T * 4)
    sqz = np.empty(Ma * T)
    for m in range(Ma):
        for t in range(T):
            g = value[m, t] - radii[m] - d_bar[t]
            z_new[m, t] = max(0.0, zeta[m, t] + g)
            dz = z_new[m, t] - z[m, t]
            sqz[m * T + t] = dz * dz
            for e in range(E):
                dl = lam_new[m, t, e] - lam[m, t, e]
                sq[(m * T + t) * E + e] = dl * dl
            for k in range(4):
                dm = mu_new[m, t, k] - mu[m, t, k]
                sq4[(m * T + t) * 4 + k] = dm * dm
    pl, pm, pz = pairwise_sum(sq), pairwise_sum(sq4), pairwise_sum(sqz)
    parts[0], parts[1], parts[2] = pl / Ma, pm / Ma, pz / Ma
    dual = ((pl + pm) + pz) / Ma
    if beta < 1.0:
        for m in range(Ma):
            for t in range(T):
                px, py = s_bar[t + 1, 0], s_bar[t + 1, 1]
                val = 0.0
                for e in range(E):
                    lam_new[m, t, e] = lam[m, t, e] + beta * (lam_new[m, t, e] - lam[m, t, e])
                    gap = (A[m, e, 0] * px + A[m, e, 1] * py) - bt[m, t, e]
                    if e == 0:
                        val = lam_new[m, t, e] * gap
                    else:
                        val += lam_new[m, t, e] * gap
                sup = 0.0
                for k in range(4):
                    mu_new[m, t, k] = mu[m, t, k] + beta * (mu_new[m, t, k] - mu[m, t, k])
                    if k == 0:
                        sup = mu_new[m, t, k] * h4[k]
                    else:
                        sup += mu_new[m, t, k] * h4[k]
                for k in range(2):
                    bpt_new[m, t, k] = bpt[m, t, k] + beta * (bpt_new[m, t, k] - bpt[m, t, k])
                g = (val - sup) - radii[m] - d_bar[t]
                z_new[m, t] = max(0.0, zeta[m, t] + g)
                zeta_new[m, t] = zeta[m, t] + g - z_new[m, t]
    else:
        for m in range(Ma):
            for t in range(T):
                g = value[m, t] - radii[m] - d_bar[t]
                zeta_new[m, t] = zeta[m, t] + g - z_new[m, t]
    return dual


_WARM = False


def warm_up() -> None:
    """Compile (or load from the cache) every kernel with the argument types the solver uses; once
    per process (:class:`~followbench_planners.mpc.rda.RDASolver` calls it when it is built)."""
    global _WARM
    if _WARM:
        return
    _WARM = True
    T, E = 2, 4
    v = np.zeros((1, E, 2))
    v[0, :, 0] = (1.0, 2.0, 2.0, 1.0)
    v[0, :, 1] = (-1.0, -1.0, 1.0, 1.0)
    box_polygon_distance(v, 0.3, 0.2, np.empty(1), np.empty((1, 2)), np.empty((1, 2)))
    point_polygon_distance(0.0, 0.0, v, np.empty(1))
    pairwise_sum(np.zeros(3))
    u = np.zeros((T, 2))
    project(u, u, u, 0.1, 0.1, np.empty((T, 2)))
    s_bar = np.zeros((T + 1, 3))
    arcs = np.zeros((6, T))
    rollout(np.zeros(3), u, 0.1, True, s_bar, arcs)
