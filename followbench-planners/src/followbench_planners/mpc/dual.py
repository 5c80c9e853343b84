"""The RDA dual sub-problem ("LamMuZ"), solved exactly for many obstacle slots and time
steps at once.

RDA (Han et al., RA-L 2023) keeps, for every obstacle ``m`` and step ``t``, the dual
multipliers ``lambda`` (obstacle half-spaces ``A x <= b``) and ``mu`` (robot half-spaces
``G y <= h``) of the distance between the robot's rectangle at the nominal pose
``(p, R)`` and the obstacle. Given the ADMM's scaled multipliers ``zeta`` (distance) and
``xi`` (alignment, a 2-vector), the sub-problem is::

    min_{lambda >= 0, mu >= 0, |A^T lambda| <= 1}
        rho/2 * neg(lambda^T (A p - b) - mu^T h - r - d + zeta)^2
        + rho2/2 * |G^T mu + R^T A^T lambda + xi|^2

(``neg(x) = min(x, 0)``; the released code also carries a slack ``z >= 0`` inside the
first term, whose minimiser is ``z = max(0, .)``: eliminated here, it leaves exactly this
problem.) The released code hands each of these to ECOS through cvxpy.

**Exact reformulation.** The problem depends on ``lambda`` only through the separating
direction ``y = A^T lambda`` (world frame) and ``lambda^T b``, and on ``mu`` only through
``q = G^T mu`` and ``mu^T h``. For a given ``y`` the best ``lambda`` makes
``lambda^T b = sigma_O(y)``, the support function of the obstacle (LP duality:
``min {b^T lambda : A^T lambda = y, lambda >= 0} = max {y^T x : A x <= b}``), and for a
given ``q`` the best ``mu`` makes ``mu^T h = sigma_R(q) = hx |q1| + hy |q2|`` (the
rectangle's support function). In the robot's body frame (``y~ = R^T y``, obstacle vertices
``v~_j = R^T (v_j - p)``) and with ``e = q + y~ + xi`` (the alignment residual) this is::

    min_{|y~| <= 1, e, s >= 0}  rho/2 s^2 + rho2/2 |e|^2
    s.t.  s >= -kappa + (v~_j - g)^T y~ + g^T (e - xi)   for every vertex j and
                                                        g in {(+-hx, +-hy)}

with ``kappa = zeta - d - r``: five variables, ``4 E + 1`` linear constraints and one ball.
``lambda`` and ``mu`` are recovered in closed form (``lambda`` on the two obstacle normals
whose cone contains ``y``, ``mu = (q+, q-)``) and give the same objective.

**Three cases.** If the nominal pose keeps the distance (the signed distance ``dist`` between
the rectangle and the obstacle satisfies ``kappa + dist - sigma_R(xi) >= 0``), the
geometric certificate -- ``y~`` the unit normal of the shortest segment between them,
``e = 0`` -- has objective 0, the global minimum; among the minimisers it is the one that
certifies the largest distance (the released ECOS returns an arbitrary interior point of
that optimal set). Every other (m, t) goes to a batched primal-dual interior-point method on
the five-variable problem (Mehrotra predictor-corrector, all problems in one set of numpy
calls, to a duality gap of 1e-10). If the nominal rectangle *overlaps* the obstacle, the
bound ``lambda^T (A p - b) - mu^T h`` is at most 0 for every feasible multiplier (its maximum,
0, is reached at ``lambda = 0``): the minimiser shrinks ``y`` toward 0 and the state/control
step loses the gradient that would push the trajectory out, so a plan that has entered an
obstacle stays in it (the released solver drives into a box ahead of it this way). There the
signed-distance certificate is used instead (``penetration=True``): ``y~`` the unit axis of
least overlap (separating-axis test), ``e = 0``, whose bound is minus the penetration depth
and whose gradient points out of the obstacle (the signed-distance form of OBCA, Zhang,
Liniger and Borrelli 2021, takes ``|A^T lambda| = 1`` for the same reason).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from followbench.types import FloatArray
from followbench_planners.mpc.geometry import box_polygon_distance

__all__ = ["DualSolution", "lambda_from_direction", "solve_dual"]

#: sign patterns of the robot's support: g = s * (hx, hy)
_SIGNS = np.array([[1.0, 1.0], [1.0, -1.0], [-1.0, 1.0], [-1.0, -1.0]])


@dataclass(frozen=True, slots=True, kw_only=True)
class DualSolution:
    """Solution of the dual sub-problems of ``N`` (slot, step) pairs.

    ``y_body`` (N, 2): ``R^T A^T lambda``; ``q`` (N, 2): ``G^T mu`` (body frame); ``value``
    (N,): the distance certificate ``lambda^T (A p - b) - mu^T h`` (before the radius offset);
    ``alignment`` (N, 2): ``q + y_body`` (the unscaled alignment residual H); ``closed_form``
    (N,): solved by the geometric certificate; ``ipm_iterations``: of the batched
    interior-point method (0 if every pair was closed-form); ``distance`` (N,): the signed
    distance between the nominal rectangle and the obstacle (radius not subtracted)."""

    y_body: FloatArray
    q: FloatArray
    value: FloatArray
    alignment: FloatArray
    closed_form: FloatArray
    ipm_iterations: int
    #: (N,) the signed distance of the nominal rectangle to the obstacle (before the radius offset)
    distance: FloatArray
    #: (N, 2) the rectangle's closest point (body frame), where the certificate touches it
    box_point: FloatArray


def _support_box(q: FloatArray, hx: float, hy: float) -> FloatArray:
    return hx * np.abs(q[..., 0]) + hy * np.abs(q[..., 1])


def solve_dual(
    verts_body: FloatArray,
    hx: float,
    hy: float,
    kappa: FloatArray,
    xi: FloatArray,
    rho: float,
    rho2: float,
    tol: float = 1e-10,
    max_iter: int = 40,
    penetration: bool = True,
    certificate: bool = False,
) -> DualSolution:
    """Solve ``N`` dual sub-problems (see the module docstring).

    ``verts_body`` (N, E, 2): the obstacle's vertices in the nominal body frame
    (counter-clockwise, padded by repeating the last one; a point for a disk); ``kappa`` (N,)
    ``= zeta - d - r``; ``xi`` (N, 2) the scaled alignment multiplier (body frame);
    ``rho``, ``rho2`` the penalties. ``penetration``: where the nominal rectangle overlaps the
    obstacle, return the signed-distance certificate instead of the sub-problem's minimiser
    (module docstring). ``certificate``: the sub-problem with the alignment ``H = 0`` imposed
    exactly instead of penalised (``rho2 -> inf``): then its minimiser is the distance
    certificate everywhere (it maximises the bound), in closed form."""
    v = np.asarray(verts_body, float)
    n = int(v.shape[0])
    kappa = np.asarray(kappa, float).reshape(n)
    xi = np.asarray(xi, float).reshape(n, 2)
    y = np.zeros((n, 2))
    e = np.zeros((n, 2))
    closed = np.zeros(n)
    iters = 0
    dist = np.zeros(n)
    point = np.zeros((n, 2))
    if n and certificate:
        # the alignment imposed exactly (rho2 = inf): the certificate is the minimiser everywhere, and its
        # bound is the signed distance itself (the gap along the separating / least-overlap axis)
        dist, normal, bpt = box_polygon_distance(v, hx, hy)
        value = dist
        if not penetration and bool((dist <= 0.0).any()):  # the dual bound's maximum there: y = 0, bound 0
            inside = dist <= 0.0
            normal = np.where(inside[:, None], 0.0, normal)
            value = np.where(inside, 0.0, dist)
        return DualSolution(
            y_body=normal,
            q=-normal,
            value=value,
            alignment=np.zeros((n, 2)),
            closed_form=np.ones(n),
            ipm_iterations=0,
            distance=dist,
            box_point=bpt,
        )
    if n:
        dist, normal, bpt = box_polygon_distance(v, hx, hy)
        point[:] = bpt
        ok = (dist > 0) & (kappa + dist - _support_box(xi, hx, hy) >= 0)
        # penetrating nominal: the signed-distance certificate (see the module docstring)
        if penetration:
            ok |= dist <= 0
        y[ok] = normal[ok]
        closed[ok] = 1.0
        rest = np.flatnonzero(~ok)
        if rest.size:
            hint = np.where((dist[rest] > 0)[:, None], 0.5 * normal[rest], 0.0)
            yb, eb, iters = _ipm(v[rest], hx, hy, kappa[rest], xi[rest], rho, rho2, hint, tol, max_iter)
            y[rest] = yb
            e[rest] = eb
    q = e - y - xi
    value = -(v * y[:, None, :]).sum(-1).max(axis=1) - _support_box(q, hx, hy) if n else np.zeros(0)
    return DualSolution(
        y_body=y,
        q=q,
        value=value,
        alignment=q + y,
        closed_form=closed,
        ipm_iterations=iters,
        distance=dist,
        box_point=point,
    )


def _ipm(
    v: FloatArray,
    hx: float,
    hy: float,
    kappa: FloatArray,
    xi: FloatArray,
    rho: float,
    rho2: float,
    y0: FloatArray,
    tol: float,
    max_iter: int,
) -> tuple[FloatArray, FloatArray, int]:
    """Batched primal-dual interior point on x = (y1, y2, e1, e2, s):

    min rho/2 s^2 + rho2/2 |e|^2  s.t.  C x + c0 >= 0 (K rows),  g(x) = 1 - |y|^2 = sg >= 0.

    Row k = (vertex j, sign pattern g): c = s + kappa - (v_j - g)^T y - g^T e + g^T xi; the
    last row is s >= 0. The linear rows start strictly feasible (y = y0 inside the ball, e = 0,
    s above every row) and stay so; the ball carries a slack ``sg`` (as IPOPT treats a
    nonlinear inequality), so that a step is never cut short by the ball's curvature.
    Mehrotra predictor-corrector; problems that have converged are frozen."""
    n, ne = int(v.shape[0]), int(v.shape[1])
    g = _SIGNS * np.array([hx, hy])  # (4, 2)
    k = 4 * ne + 1
    C = np.zeros((n, k, 5))
    w = v[:, :, None, :] - g[None, None, :, :]  # (N, E, 4, 2)
    C[:, :-1, 0:2] = -w.reshape(n, 4 * ne, 2)
    C[:, :-1, 2:4] = -np.broadcast_to(g, (ne, 4, 2)).reshape(4 * ne, 2)
    C[:, :, 4] = 1.0
    c0 = np.zeros((n, k))
    c0[:, :-1] = kappa[:, None] + np.broadcast_to((xi @ g.T)[:, None, :], (n, ne, 4)).reshape(n, 4 * ne)
    x = np.zeros((n, 5))
    x[:, 0:2] = y0
    sl0 = np.einsum("nki,ni->nk", C, x) + c0
    x[:, 4] = np.maximum(0.0, -sl0.min(axis=1)) + 1.0
    sl = np.einsum("nki,ni->nk", C, x) + c0
    z = 1.0 / sl
    sg = 1.0 - (x[:, 0:2] ** 2).sum(1)
    nu = 1.0 / sg
    diag = np.array([0.0, 0.0, rho2, rho2, rho])
    act = np.arange(n)  # the problems still iterating (converged ones are frozen)
    it = 0
    for it in range(1, max_iter + 1):  # noqa: B007
        xa, za, sla, sga, nua, Ca = x[act], z[act], sl[act], sg[act], nu[act], C[act]
        Cta = Ca.transpose(0, 2, 1)
        grad_f = diag * xa
        grad_g = np.zeros((int(act.size), 5))
        grad_g[:, 0:2] = -2.0 * xa[:, 0:2]
        r_g = 1.0 - (xa[:, 0:2] ** 2).sum(1) - sga
        r_d = grad_f - np.einsum("nik,nk->ni", Cta, za) - nua[:, None] * grad_g
        mu_avg = ((za * sla).sum(1) + nua * sga) / (k + 1)
        scale = 1.0 + np.abs(grad_f).max(1)
        conv = (mu_avg < tol) & (np.abs(r_d).max(1) < 1e-6 * scale) & (np.abs(r_g) < 1e-9)
        conv |= (mu_avg < 1e-3 * tol) & (np.abs(r_g) < 1e-9)
        if conv.any():
            keep = ~conv
            act = act[keep]
            if act.size == 0:
                break
            xa, za, sla, sga, nua, Ca, Cta = xa[keep], za[keep], sla[keep], sga[keep], nua[keep], Ca[keep], Cta[keep]
            grad_f, grad_g, r_g, mu_avg = grad_f[keep], grad_g[keep], r_g[keep], mu_avg[keep]
        na = int(act.size)
        H = np.einsum("nik,nk,nkj->nij", Cta, za / sla, Ca)
        H[:, 0, 0] += 2.0 * nua
        H[:, 1, 1] += 2.0 * nua
        H[:, 2, 2] += rho2
        H[:, 3, 3] += rho2
        H[:, 4, 4] += rho
        H += (nua / sga)[:, None, None] * grad_g[:, :, None] * grad_g[:, None, :]
        try:
            Hinv = np.linalg.inv(H)
        except np.linalg.LinAlgError:
            break  # numerically singular at the end of the path: keep the current iterate

        zero = np.zeros(na)
        kk = (Hinv, grad_f, grad_g, Ca, Cta, za, sla, nua, sga, r_g)
        dx, cdx, dz, dsg, dnu = _ipm_direction(kk, np.zeros((na, k)), zero)
        a_aff = _ipm_step(za, sla, nua, sga, cdx, dz, dsg, dnu, 1.0)
        sl_a = np.maximum(sla + a_aff[:, None] * cdx, 0.0)
        z_a = np.maximum(za + a_aff[:, None] * dz, 0.0)
        mu_aff = ((sl_a * z_a).sum(1) + np.maximum(sga + a_aff * dsg, 0.0) * np.maximum(nua + a_aff * dnu, 0.0)) / (
            k + 1
        )
        sigma = np.clip((mu_aff / np.maximum(mu_avg, 1e-300)) ** 3, 0.0, 1.0)
        tau = (sigma * mu_avg)[:, None]
        # Mehrotra's second-order correction of the complementarity products
        dx, cdx, dz, dsg, dnu = _ipm_direction(kk, tau - cdx * dz, tau[:, 0] - dsg * dnu)
        a = _ipm_step(za, sla, nua, sga, cdx, dz, dsg, dnu, 0.995)
        xa = xa + a[:, None] * dx
        x[act] = xa
        z[act] = za + a[:, None] * dz
        nu[act] = nua + a * dnu
        sg[act] = sga + a * dsg
        sl[act] = sla + a[:, None] * cdx  # (positive by the step rule; recomputing C x + c0 loses it to rounding)
    y, e = x[:, 0:2].copy(), x[:, 2:4].copy()
    bad = ~(np.isfinite(y).all(1) & np.isfinite(e).all(1))
    if bad.any():  # numerical breakdown (not seen in the tests): back to the feasible start
        y[bad], e[bad] = y0[bad], 0.0
    ny = np.sqrt((y * y).sum(1))
    y /= np.maximum(ny, 1.0)[:, None]  # inside the ball to rounding
    return y, e, it


def _ipm_direction(
    kk: tuple[FloatArray, ...], target_l: FloatArray, target_b: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    """Newton direction of :func:`_ipm` toward z_k sl_k = target_l, nu sg = target_b, g(x) = sg."""
    Hinv, grad_f, grad_g, Ca, Cta, za, sla, nua, sga, r_g = kk
    rhs = (
        -grad_f + np.einsum("nik,nk->ni", Cta, target_l / sla) + grad_g * (target_b / sga - (nua / sga) * r_g)[:, None]
    )
    dx = np.einsum("nij,nj->ni", Hinv, rhs)
    cdx = np.einsum("nki,ni->nk", Ca, dx)
    dz = target_l / sla - za - (za / sla) * cdx
    dsg = (grad_g * dx).sum(1) + r_g
    dnu = target_b / sga - nua - (nua / sga) * dsg
    return dx, cdx, dz, dsg, dnu


def _ipm_step(
    za: FloatArray,
    sla: FloatArray,
    nua: FloatArray,
    sga: FloatArray,
    cdx: FloatArray,
    dz: FloatArray,
    dsg: FloatArray,
    dnu: FloatArray,
    frac: float,
) -> FloatArray:
    """The longest step in (0, 1] keeping the slacks and the multipliers positive (fraction ``frac``)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        a = np.where(cdx < 0, -frac * sla / cdx, np.inf).min(1)
        a = np.minimum(a, np.where(dz < 0, -frac * za / dz, np.inf).min(1))
        a = np.minimum(a, np.where(dnu < 0, -frac * nua / dnu, np.inf))
        a = np.minimum(a, np.where(dsg < 0, -frac * sga / dsg, np.inf))
    return np.minimum(a, 1.0)


def lambda_from_direction(y_world: FloatArray, A: FloatArray, real: FloatArray, rect: FloatArray) -> FloatArray:
    """``lambda >= 0`` (N, E) with ``A^T lambda = y`` and ``lambda^T b = sigma_O(y)`` (the best
    representation of the direction ``y`` (N, 2)): ``y`` decomposed on the two consecutive
    real edge normals whose cone contains it (the normal cone of the vertex between them).
    ``A`` (N, E, 2) unit normals (zero rows for padding), ``real`` (N, E) the real-edge mask,
    ``rect`` (N,) rows whose normals are (n, n', -n, -n') with n' the left normal of n (a
    rectangle, or a point's axis normals): there ``lambda = max(0, A y)`` directly."""
    y = np.asarray(y_world, float)
    e = int(A.shape[1])
    lam = np.maximum(np.einsum("nek,nk->ne", A, y), 0.0)
    gen = np.flatnonzero(~np.asarray(rect, bool))
    if gen.size == 0:
        return lam
    Ag, yg, realb = A[gen], y[gen], np.asarray(real, float)[gen] > 0
    ng = int(gen.size)
    # index of the next real edge after k (cyclic); the smallest offset wins
    idx = np.arange(e)
    nxt = np.broadcast_to(idx, (ng, e)).copy()
    for off in range(e - 1, 0, -1):
        cand = (idx + off) % e
        nxt = np.where(realb[:, cand], cand[None, :], nxt)
    a1 = Ag
    a2 = np.take_along_axis(Ag, nxt[..., None], axis=1)
    det = a1[..., 0] * a2[..., 1] - a1[..., 1] * a2[..., 0]  # > 0 for a convex counter-clockwise turn
    safe = np.where(det > 1e-12, det, 1.0)
    c1 = (yg[:, None, 0] * a2[..., 1] - yg[:, None, 1] * a2[..., 0]) / safe
    c2 = (a1[..., 0] * yg[:, None, 1] - a1[..., 1] * yg[:, None, 0]) / safe
    tol = 1e-9 * (1.0 + np.abs(yg).sum(1))[:, None]
    valid = realb & (det > 1e-12) & (c1 >= -tol) & (c2 >= -tol)
    out = np.zeros((ng, e))
    rows = np.flatnonzero(valid.any(axis=1))
    k1 = valid.argmax(axis=1)[rows]
    k2 = nxt[rows, k1]
    out[rows, k1] += np.maximum(c1[rows, k1], 0.0)
    out[rows, k2] += np.maximum(c2[rows, k1], 0.0)
    lam[gen] = out
    return lam
