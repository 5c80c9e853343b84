"""ORCA crowds (van den Berg, Guy, Lin & Manocha 2011) with RVO2 semantics.

Two engines compute the same model:

* ``numpy``: this module's vectorised implementation. All agent and obstacle half-planes
  ("ORCA lines") of all agents are built with array operations, then RVO2's incremental
  2D linear programs (``linearProgram1/2/3``) run for all agents in lockstep: one pass
  over the line slots, each pass a handful of array operations over the agents whose
  current solution violates that slot's line.
* ``rvo2``: the C++ RVO2 library through the ``pyrvo`` bindings (float32), with the
  robot constraint added here (RVO2 has no non-reciprocating agents, see below).

Model (both engines):

* Each agent is a disk of ORCA radius ``max(radius, (radius + 0.1 + safe_dist) / 2)`` (m):
  two equal agents keep the centre distance ``radius + 0.1 + safe_dist`` of the released
  code's combined radius (0.9 m for r = 0.3, safe_dist = 0.5: a 0.3 m surface gap), and an
  agent keeps ``(0.1 + safe_dist - radius) / 2`` beyond its body from walls.
* Agent neighbours: the ``max_neighbors`` nearest other agents whose centres are closer
  than ``neighbor_dist`` (RVO2); obstacle edges closer than
  ``time_horizon_obst * v_max + r`` that face the agent (RVO2).
* Reciprocity: agents share avoidance half-and-half (the line through ``v + u/2``).
* The robot is a disk of radius ``R`` (its circumradius) moving at its own velocity that
  does not run ORCA: an agent that reacts to it takes full responsibility (the line
  through ``v + u``) and keeps a surface gap of ``safe_dist`` (combined radius
  ``radius + safe_dist + R``). It is considered when closer than ``neighbor_dist`` and
  never displaces one of the ``max_neighbors`` agents. Agents with
  ``reacts_to_robot = False`` (the target) do not see it.
* Circular obstacles become circumscribed 16-gons (RVO2 has only polygons).
* After ORCA, velocity changes are clipped to ``a_max * dt`` and speeds to ``v_max``
  (the released code ignored acceleration).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping, Sequence
from itertools import chain, repeat
from typing import Any, ClassVar

import numpy as np
from scipy.spatial import cKDTree

from followbench.errors import FollowbenchError
from followbench.params import ParamSpec
from followbench.sim.crowd._common import (
    ObstacleVertices,
    VelocityLimits,
    agent_arrays,
    apply_limits,
    build_obstacles,
    resolve_agent_params,
)
from followbench.sim.world import count_nonzero
from followbench.types import AgentSpec, BoolArray, FloatArray, IntArray

#: RVO2's epsilon for (near-)parallel lines.
RVO_EPSILON = 1e-5

#: How far (m/s) RVO2's float32 velocity must lie beyond the robot line for the rvo2
#: engine to take the float64 re-solve's last step directly (see ``_Rvo2Engine``).
_SURE_VIOLATION = 1e-3


def _consume(it: Any) -> None:
    """Run an iterator of calls for their side effects."""
    deque(it, maxlen=0)


#: The released ir-sim ORCA inflates each agent's radius by 0.1 m before adding safe_dist.
RELEASED_INFLATION_M = 0.1

_PER_AGENT = ("safe_dist", "time_horizon", "time_horizon_obst", "neighbor_dist", "max_neighbors")


# --------------------------------------------------------------------------- linear programs


def _det(ax: FloatArray, ay: FloatArray, bx: FloatArray, by: FloatArray) -> FloatArray:
    return ax * by - ay * bx


def linear_program2(
    px: FloatArray,
    py: FloatArray,
    dx: FloatArray,
    dy: FloatArray,
    valid: BoolArray,
    radius: FloatArray,
    opt: FloatArray,
    direction_opt: bool,
) -> tuple[FloatArray, IntArray]:
    """RVO2's ``linearProgram2`` for A problems at once.

    Lines are given as (A, K) arrays of points ``(px, py)`` and unit directions
    ``(dx, dy)``; the feasible side of a line is its left. ``valid`` (A, K) masks unused
    slots. ``radius`` (A,) is the speed limit (m/s), ``opt`` (A, 2) the preferred
    velocity (or, with ``direction_opt``, a unit direction to go furthest in).

    Returns the result (A, 2) and, per problem, the index of the line where the
    program became infeasible (``K`` if it did not), as RVO2.
    """
    a_n, k_n = px.shape
    res = np.array(opt, dtype=float, copy=True)
    if direction_opt:
        res *= radius[:, None]
    else:
        n = np.hypot(res[:, 0], res[:, 1])
        out = n * n > radius * radius
        if out.any():
            res[out] *= (radius[out] / n[out])[:, None]
    fail = np.full(a_n, k_n, dtype=np.int64)
    active = np.ones(a_n, dtype=bool)
    for i in range(k_n):
        viol = active & valid[:, i] & (_det(dx[:, i], dy[:, i], px[:, i] - res[:, 0], py[:, i] - res[:, 1]) > 0.0)
        if not viol.any():
            continue
        idx = np.flatnonzero(viol)
        ok, new = _linear_program1(
            px[idx], py[idx], dx[idx], dy[idx], valid[idx], i, radius[idx], opt[idx], direction_opt
        )
        res[idx[ok]] = new[ok]
        bad = idx[~ok]
        fail[bad] = i
        active[bad] = False
    return res, fail


def _linear_program1(
    px: FloatArray,
    py: FloatArray,
    dx: FloatArray,
    dy: FloatArray,
    valid: BoolArray,
    i: int,
    radius: FloatArray,
    opt: FloatArray,
    direction_opt: bool,
) -> tuple[BoolArray, FloatArray]:
    """RVO2's ``linearProgram1`` on line ``i`` against lines ``0..i-1``, for each row."""
    pix, piy, dix, diy = px[:, i], py[:, i], dx[:, i], dy[:, i]
    dot = pix * dix + piy * diy
    disc = dot * dot + radius * radius - (pix * pix + piy * piy)
    ok = disc >= 0.0
    sq = np.sqrt(np.maximum(disc, 0.0))
    t_left = -dot - sq
    t_right = -dot + sq
    if i > 0:
        vj = valid[:, :i]
        djx, djy = dx[:, :i], dy[:, :i]
        denom = _det(dix[:, None], diy[:, None], djx, djy)
        numer = _det(djx, djy, pix[:, None] - px[:, :i], piy[:, None] - py[:, :i])
        par = np.abs(denom) <= RVO_EPSILON
        ok &= ~np.any(vj & par & (numer < 0.0), axis=1)
        use = vj & ~par
        with np.errstate(divide="ignore", invalid="ignore"):
            t = numer / np.where(use, denom, 1.0)
        right = use & (denom >= 0.0)
        left = use & (denom < 0.0)
        t_right = np.minimum(t_right, np.min(np.where(right, t, np.inf), axis=1))
        t_left = np.maximum(t_left, np.max(np.where(left, t, -np.inf), axis=1))
        ok &= t_left <= t_right
    if direction_opt:
        t_sel = np.where(opt[:, 0] * dix + opt[:, 1] * diy > 0.0, t_right, t_left)
    else:
        t_sel = np.clip(dix * (opt[:, 0] - pix) + diy * (opt[:, 1] - piy), t_left, t_right)
    return ok, np.column_stack((pix + t_sel * dix, piy + t_sel * diy))


def linear_program3(
    px: FloatArray,
    py: FloatArray,
    dx: FloatArray,
    dy: FloatArray,
    valid: BoolArray,
    n_obst: int,
    begin: IntArray,
    radius: FloatArray,
    result: FloatArray,
) -> FloatArray:
    """RVO2's ``linearProgram3``: minimise the largest violation of the agent lines while
    keeping the obstacle lines (slots ``0..n_obst-1``) hard, for A problems in lockstep.

    ``begin`` (A,) is the slot where ``linear_program2`` failed; ``result`` (A, 2) its
    partial result. Returns the new result.
    """
    res = np.array(result, dtype=float, copy=True)
    a_n, k_n = px.shape
    distance = np.zeros(a_n)
    for i in range(k_n):
        viol = (
            valid[:, i]
            & (i >= begin)
            & (_det(dx[:, i], dy[:, i], px[:, i] - res[:, 0], py[:, i] - res[:, 1]) > distance)
        )
        if not viol.any():
            continue
        idx = np.flatnonzero(viol)
        dix, diy = dx[idx, i][:, None], dy[idx, i][:, None]
        pix, piy = px[idx, i][:, None], py[idx, i][:, None]
        # Projected lines: the obstacle lines, then one bisector per earlier agent line.
        m = i - n_obst if i > n_obst else 0
        qpx = np.empty((idx.size, n_obst + m))
        qpy = np.empty_like(qpx)
        qdx = np.empty_like(qpx)
        qdy = np.empty_like(qpx)
        qv = np.zeros((idx.size, n_obst + m), dtype=bool)
        qpx[:, :n_obst], qpy[:, :n_obst] = px[idx, :n_obst], py[idx, :n_obst]
        qdx[:, :n_obst], qdy[:, :n_obst] = dx[idx, :n_obst], dy[idx, :n_obst]
        qv[:, :n_obst] = valid[idx, :n_obst]
        if m > 0:
            sl = slice(n_obst, i)
            djx, djy, pjx, pjy = dx[idx, sl], dy[idx, sl], px[idx, sl], py[idx, sl]
            det_ij = _det(dix, diy, djx, djy)
            par = np.abs(det_ij) <= RVO_EPSILON
            same = par & (dix * djx + diy * djy > 0.0)
            with np.errstate(divide="ignore", invalid="ignore"):
                s = _det(djx, djy, pix - pjx, piy - pjy) / np.where(par, 1.0, det_ij)
            qpx[:, n_obst:] = np.where(par, 0.5 * (pix + pjx), pix + s * dix)
            qpy[:, n_obst:] = np.where(par, 0.5 * (piy + pjy), piy + s * diy)
            bx, by = djx - dix, djy - diy
            bn = np.hypot(bx, by)
            with np.errstate(divide="ignore", invalid="ignore"):
                qdx[:, n_obst:] = np.where(bn > 0, bx / bn, 0.0)
                qdy[:, n_obst:] = np.where(bn > 0, by / bn, 0.0)
            qv[:, n_obst:] = valid[idx, sl] & ~same & (bn > 0)
        opt = np.column_stack((-dy[idx, i], dx[idx, i]))
        new, fail = linear_program2(qpx, qpy, qdx, qdy, qv, radius[idx], opt, True)
        good = fail >= qpx.shape[1]
        res[idx[good]] = new[good]
        distance[idx] = _det(dx[idx, i], dy[idx, i], px[idx, i] - res[idx, 0], py[idx, i] - res[idx, 1])
    return res


def solve_orca_lp(
    px: FloatArray,
    py: FloatArray,
    dx: FloatArray,
    dy: FloatArray,
    valid: BoolArray,
    n_obst: int,
    vmax: FloatArray,
    pref: FloatArray,
) -> FloatArray:
    """The ORCA velocity of each agent: LP2 towards the preferred velocity, LP3 where
    that is infeasible (RVO2's ``computeNewVelocity`` tail). Slots ``0..n_obst-1`` hold
    obstacle lines (hard in LP3), the rest agent lines."""
    if px.shape[1] == 0:
        return apply_limits(np.zeros_like(pref), pref, vmax, np.full(vmax.shape, np.inf), 1.0)
    res, fail = linear_program2(px, py, dx, dy, valid, vmax, pref, False)
    bad = fail < px.shape[1]
    if bad.any():
        idx = np.flatnonzero(bad)
        res[idx] = linear_program3(
            px[idx], py[idx], dx[idx], dy[idx], valid[idx], n_obst, fail[idx], vmax[idx], res[idx]
        )
    return res


def _lp1_scalar(
    lines: list[tuple[float, float, float, float]], i: int, radius: float, ox: float, oy: float, direction_opt: bool
) -> tuple[float, float] | None:
    """Scalar :func:`_linear_program1` (for the few agents the robot line is added to).

    ``if t < t_right: t_right = t`` is exactly ``t_right = min(t_right, t)`` (the builtin
    keeps the first argument unless the second compares less; NaN included), without the
    call; likewise for ``max``."""
    px, py, dx, dy = lines[i]
    dot = px * dx + py * dy
    disc = dot * dot + radius * radius - (px * px + py * py)
    if disc < 0.0:
        return None
    sq = math.sqrt(disc)
    t_left, t_right = -dot - sq, -dot + sq
    eps = RVO_EPSILON
    for j in range(i):
        qx, qy, ex, ey = lines[j]
        denom = dx * ey - dy * ex
        numer = ex * (py - qy) - ey * (px - qx)
        if abs(denom) <= eps:
            if numer < 0.0:
                return None
            continue
        t = numer / denom
        if denom >= 0.0:
            if t < t_right:
                t_right = t
        elif t > t_left:
            t_left = t
        if t_left > t_right:
            return None
    if direction_opt:
        t = t_right if ox * dx + oy * dy > 0.0 else t_left
    else:
        t = min(max(dx * (ox - px) + dy * (oy - py), t_left), t_right)
    return px + t * dx, py + t * dy


def _lp2_scalar(
    lines: list[tuple[float, float, float, float]], radius: float, ox: float, oy: float, direction_opt: bool
) -> tuple[float, float, int]:
    """Scalar :func:`linear_program2`: (x, y, index of the failing line or len(lines))."""
    if direction_opt:
        rx, ry = ox * radius, oy * radius
    else:
        n = math.hypot(ox, oy)
        rx, ry = (ox * radius / n, oy * radius / n) if n > radius else (ox, oy)
    for i, (px, py, dx, dy) in enumerate(lines):
        if dx * (py - ry) - dy * (px - rx) > 0.0:
            new = _lp1_scalar(lines, i, radius, ox, oy, direction_opt)
            if new is None:
                return rx, ry, i
            rx, ry = new
    return rx, ry, len(lines)


def solve_orca_lp_scalar(
    lines: list[tuple[float, float, float, float]], n_obst: int, vmax: float, pref: tuple[float, float]
) -> tuple[float, float]:
    """Scalar :func:`solve_orca_lp` for one agent: ``lines`` as (px, py, dx, dy), the
    first ``n_obst`` of them obstacle lines."""
    rx, ry, fail = _lp2_scalar(lines, vmax, pref[0], pref[1], False)
    if fail >= len(lines):
        return rx, ry
    distance = 0.0
    for i in range(fail, len(lines)):
        px, py, dx, dy = lines[i]
        if dx * (py - ry) - dy * (px - rx) <= distance:
            continue
        proj = list(lines[:n_obst])
        for j in range(n_obst, i):
            qx, qy, ex, ey = lines[j]
            det_ij = dx * ey - dy * ex
            if abs(det_ij) <= RVO_EPSILON:
                if dx * ex + dy * ey > 0.0:
                    continue
                lx, ly = 0.5 * (px + qx), 0.5 * (py + qy)
            else:
                s = (ex * (py - qy) - ey * (px - qx)) / det_ij
                lx, ly = px + s * dx, py + s * dy
            bx, by = ex - dx, ey - dy
            bn = math.hypot(bx, by)
            if bn > 0.0:
                proj.append((lx, ly, bx / bn, by / bn))
        nx_, ny_, f2 = _lp2_scalar(proj, vmax, -dy, dx, True)
        if f2 >= len(proj):
            rx, ry = nx_, ny_
        distance = dx * (py - ry) - dy * (px - rx)
    return rx, ry


# --------------------------------------------------------------------------- ORCA lines


def agent_lines(
    pos: FloatArray,
    vel: FloatArray,
    radius: FloatArray,
    inv_tau: FloatArray,
    other_pos: FloatArray,
    other_vel: FloatArray,
    other_radius: FloatArray,
    inv_dt: float,
    responsibility: float | FloatArray,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """ORCA half-planes of agents against moving disks (RVO2 agent lines), vectorised.

    ``pos``, ``vel`` (A, 1, 2) or broadcastable to ``other_*`` (A, K, 2); radii (A, 1)
    and (A, K) (m); ``inv_tau`` (A, 1) 1/s; ``responsibility`` 0.5 (reciprocal) or 1.0
    (the other does not avoid). Returns point x, point y, direction x, direction y, (A, K).
    """
    rpx, rpy = other_pos[..., 0] - pos[..., 0], other_pos[..., 1] - pos[..., 1]
    rvx, rvy = vel[..., 0] - other_vel[..., 0], vel[..., 1] - other_vel[..., 1]
    dist_sq = rpx * rpx + rpy * rpy
    comb = radius + other_radius
    comb_sq = comb * comb
    with np.errstate(divide="ignore", invalid="ignore"):
        # no collision: cut-off circle or legs
        wx, wy = rvx - inv_tau * rpx, rvy - inv_tau * rpy
        wl_sq = wx * wx + wy * wy
        dotp = wx * rpx + wy * rpy
        cut = (dotp < 0.0) & (dotp * dotp > comb_sq * wl_sq)
        wl = np.sqrt(wl_sq)
        ux_c, uy_c = wx / wl, wy / wl
        cdx, cdy = uy_c, -ux_c
        cu_x, cu_y = (comb * inv_tau - wl) * ux_c, (comb * inv_tau - wl) * uy_c
        leg = np.sqrt(np.maximum(dist_sq - comb_sq, 0.0))
        left = _det(rpx, rpy, wx, wy) > 0.0
        ldx = np.where(left, rpx * leg - rpy * comb, -(rpx * leg + rpy * comb)) / dist_sq
        ldy = np.where(left, rpx * comb + rpy * leg, -(-rpx * comb + rpy * leg)) / dist_sq
        proj = rvx * ldx + rvy * ldy
        lu_x, lu_y = proj * ldx - rvx, proj * ldy - rvy
        # collision: cut-off circle of one time step
        wx2, wy2 = rvx - inv_dt * rpx, rvy - inv_dt * rpy
        wl2 = np.sqrt(wx2 * wx2 + wy2 * wy2)
        ux2, uy2 = wx2 / wl2, wy2 / wl2
        k_u = comb * inv_dt - wl2
    coll = dist_sq <= comb_sq
    dir_x = np.where(coll, uy2, np.where(cut, cdx, ldx))
    dir_y = np.where(coll, -ux2, np.where(cut, cdy, ldy))
    u_x = np.where(coll, k_u * ux2, np.where(cut, cu_x, lu_x))
    u_y = np.where(coll, k_u * uy2, np.where(cut, cu_y, lu_y))
    bad = ~(np.isfinite(dir_x) & np.isfinite(dir_y) & np.isfinite(u_x) & np.isfinite(u_y))
    if bad.any():  # coincident centres and velocities: no defined direction, no constraint
        dir_x, dir_y = np.where(bad, 1.0, dir_x), np.where(bad, 0.0, dir_y)
        u_x, u_y = np.where(bad, 0.0, u_x), np.where(bad, 0.0, u_y)
    pxl = vel[..., 0] + responsibility * u_x
    pyl = vel[..., 1] + responsibility * u_y
    return pxl, pyl, dir_x, dir_y


def obstacle_lines(
    obst: ObstacleVertices, pos: FloatArray, vel: FloatArray, radius: FloatArray, tau_obst: FloatArray, vmax: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    """RVO2 obstacle ORCA lines of every agent, vectorised over (agent, edge) pairs.

    Returns (N, O) point x, point y, direction x, direction y and a validity mask, slots
    ordered by distance to the edge as RVO2 (O = the most obstacle neighbours of any agent).
    """
    n = pos.shape[0]
    empty = np.zeros((n, 0))
    if obst.n == 0 or n == 0:
        return empty, empty, empty, empty, np.zeros((n, 0), dtype=bool)
    p1 = obst.point
    p2 = obst.point[obst.next]
    ev = p2 - p1
    ev_sq = np.einsum("ij,ij->i", ev, ev)
    # neighbour edges: agent strictly on the right (outer) side, segment distance < range
    r1x = p1[None, :, 0] - pos[:, None, 0]
    r1y = p1[None, :, 1] - pos[:, None, 1]
    side = ev[None, :, 0] * (-r1y) - ev[None, :, 1] * (-r1x)  # det(p2 - p1, pos - p1)
    s = np.clip((-r1x * ev[None, :, 0] - r1y * ev[None, :, 1]) / ev_sq[None, :], 0.0, 1.0)
    cx, cy = -r1x - s * ev[None, :, 0], -r1y - s * ev[None, :, 1]
    dseg = cx * cx + cy * cy
    rng = tau_obst * vmax + radius
    near = (side < 0.0) & (dseg < (rng * rng)[:, None])
    counts = near.sum(axis=1)
    o_n = int(counts.max()) if n else 0
    if o_n == 0:
        return empty, empty, empty, empty, np.zeros((n, 0), dtype=bool)
    order = np.argsort(np.where(near, dseg, np.inf), axis=1, kind="stable")[:, :o_n]
    slot_ok = np.take_along_axis(near, order, axis=1)
    e1 = order  # (N, O) vertex index of obstacle1
    e2 = obst.next[e1]
    P, D, C, PREV = obst.point, obst.direction, obst.convex, obst.prev
    px_, py_ = pos[:, 0:1], pos[:, 1:2]
    vx_, vy_ = vel[:, 0:1], vel[:, 1:2]
    r = radius[:, None]
    rsq = r * r
    inv_t = (1.0 / tau_obst)[:, None]
    rel1x, rel1y = P[e1, 0] - px_, P[e1, 1] - py_
    rel2x, rel2y = P[e2, 0] - px_, P[e2, 1] - py_
    d1 = rel1x * rel1x + rel1y * rel1y
    d2 = rel2x * rel2x + rel2y * rel2y
    ovx, ovy = P[e2, 0] - P[e1, 0], P[e2, 1] - P[e1, 1]
    sp = (-rel1x * ovx - rel1y * ovy) / (ovx * ovx + ovy * ovy)
    lx, ly = -rel1x - sp * ovx, -rel1y - sp * ovy
    dline = lx * lx + ly * ly
    c1, c2 = C[e1], C[e2]

    lpx = np.zeros((n, o_n))
    lpy = np.zeros((n, o_n))
    ldx = np.zeros((n, o_n))
    ldy = np.zeros((n, o_n))
    has = np.zeros((n, o_n), dtype=bool)
    decided = ~slot_ok

    def _norm(x: FloatArray, y: FloatArray) -> tuple[FloatArray, FloatArray]:
        h = np.hypot(x, y)
        h = np.where(h > 0, h, 1.0)
        return x / h, y / h

    with np.errstate(divide="ignore", invalid="ignore"):
        # A: collision with the left vertex
        ca = ~decided & (sp < 0.0) & (d1 <= rsq)
        ax, ay = _norm(-rel1y, rel1x)
        add = ca & c1
        ldx, ldy, has = np.where(add, ax, ldx), np.where(add, ay, ldy), has | add
        decided = decided | ca
        # B: collision with the right vertex
        cb = ~decided & (sp > 1.0) & (d2 <= rsq)
        bx, by = _norm(-rel2y, rel2x)
        add = cb & c2 & (_det(rel2x, rel2y, D[e2, 0], D[e2, 1]) >= 0.0)
        ldx, ldy, has = np.where(add, bx, ldx), np.where(add, by, ldy), has | add
        decided = decided | cb
        # C: collision with the segment
        cc = ~decided & (sp >= 0.0) & (sp <= 1.0) & (dline <= rsq)
        ldx, ldy, has = np.where(cc, -D[e1, 0], ldx), np.where(cc, -D[e1, 1], ldy), has | cc
        decided = decided | cc
        # D: legs; obliquely viewed obstacles collapse onto one vertex
        obl1 = ~decided & (sp < 0.0) & (dline <= rsq)
        obl2 = ~decided & ~obl1 & (sp > 1.0) & (dline <= rsq)
        decided = decided | (obl1 & ~c1) | (obl2 & ~c2)
        a_idx = np.where(obl2, e2, e1)  # obstacle1 after the reassignment
        b_idx = np.where(obl1, e1, e2)  # obstacle2 after the reassignment
        leg1 = np.sqrt(np.maximum(d1 - rsq, 0.0))
        leg2 = np.sqrt(np.maximum(d2 - rsq, 0.0))
        ll1x, ll1y = (rel1x * leg1 - rel1y * r) / d1, (rel1x * r + rel1y * leg1) / d1
        rl1x, rl1y = (rel1x * leg1 + rel1y * r) / d1, (-rel1x * r + rel1y * leg1) / d1
        ll2x, ll2y = (rel2x * leg2 - rel2y * r) / d2, (rel2x * r + rel2y * leg2) / d2
        rl2x, rl2y = (rel2x * leg2 + rel2y * r) / d2, (-rel2x * r + rel2y * leg2) / d2
        usual_l_x = np.where(c1, ll1x, -D[e1, 0])
        usual_l_y = np.where(c1, ll1y, -D[e1, 1])
        usual_r_x = np.where(c2, rl2x, D[e1, 0])
        usual_r_y = np.where(c2, rl2y, D[e1, 1])
        left_x = np.where(obl1, ll1x, np.where(obl2, ll2x, usual_l_x))
        left_y = np.where(obl1, ll1y, np.where(obl2, ll2y, usual_l_y))
        right_x = np.where(obl1, rl1x, np.where(obl2, rl2x, usual_r_x))
        right_y = np.where(obl1, rl1y, np.where(obl2, rl2y, usual_r_y))
        ca_, cb_ = C[a_idx], C[b_idx]
        lnx, lny = D[PREV[a_idx], 0], D[PREV[a_idx], 1]
        lforeign = ca_ & (_det(left_x, left_y, -lnx, -lny) >= 0.0)
        left_x, left_y = np.where(lforeign, -lnx, left_x), np.where(lforeign, -lny, left_y)
        rforeign = cb_ & (_det(right_x, right_y, D[b_idx, 0], D[b_idx, 1]) <= 0.0)
        right_x, right_y = np.where(rforeign, D[b_idx, 0], right_x), np.where(rforeign, D[b_idx, 1], right_y)
        lcx, lcy = inv_t * (P[a_idx, 0] - px_), inv_t * (P[a_idx, 1] - py_)
        rcx, rcy = inv_t * (P[b_idx, 0] - px_), inv_t * (P[b_idx, 1] - py_)
        cvx, cvy = rcx - lcx, rcy - lcy
        same = a_idx == b_idx
        t = np.where(same, 0.5, ((vx_ - lcx) * cvx + (vy_ - lcy) * cvy) / (cvx * cvx + cvy * cvy))
        t_l = (vx_ - lcx) * left_x + (vy_ - lcy) * left_y
        t_r = (vx_ - rcx) * right_x + (vy_ - rcy) * right_y
        ri = r * inv_t
        # E1: project on the left cut-off circle
        e_1 = ~decided & (((t < 0.0) & (t_l < 0.0)) | (same & (t_l < 0.0) & (t_r < 0.0)))
        wx, wy = _norm(vx_ - lcx, vy_ - lcy)
        lpx, lpy = np.where(e_1, lcx + ri * wx, lpx), np.where(e_1, lcy + ri * wy, lpy)
        ldx, ldy, has = np.where(e_1, wy, ldx), np.where(e_1, -wx, ldy), has | e_1
        decided = decided | e_1
        # E2: project on the right cut-off circle
        e_2 = ~decided & (t > 1.0) & (t_r < 0.0)
        wx, wy = _norm(vx_ - rcx, vy_ - rcy)
        lpx, lpy = np.where(e_2, rcx + ri * wx, lpx), np.where(e_2, rcy + ri * wy, lpy)
        ldx, ldy, has = np.where(e_2, wy, ldx), np.where(e_2, -wx, ldy), has | e_2
        decided = decided | e_2
        # E3..E5: the closest of cut-off line, left leg, right leg
        inf = np.inf
        d_cut = np.where((t < 0.0) | (t > 1.0) | same, inf, (vx_ - (lcx + t * cvx)) ** 2 + (vy_ - (lcy + t * cvy)) ** 2)
        d_l = np.where(t_l < 0.0, inf, (vx_ - (lcx + t_l * left_x)) ** 2 + (vy_ - (lcy + t_l * left_y)) ** 2)
        d_r = np.where(t_r < 0.0, inf, (vx_ - (rcx + t_r * right_x)) ** 2 + (vy_ - (rcy + t_r * right_y)) ** 2)
        e_3 = ~decided & (d_cut <= d_l) & (d_cut <= d_r)
        e_4 = ~decided & ~e_3 & (d_l <= d_r)
        e_5 = ~decided & ~e_3 & ~e_4
        fx = np.where(e_3, -D[a_idx, 0], np.where(e_4, left_x, -right_x))
        fy = np.where(e_3, -D[a_idx, 1], np.where(e_4, left_y, -right_y))
        ox = np.where(e_5, rcx, lcx)
        oy = np.where(e_5, rcy, lcy)
        tail = e_3 | (e_4 & ~lforeign) | (e_5 & ~rforeign)
        lpx, lpy = np.where(tail, ox + ri * (-fy), lpx), np.where(tail, oy + ri * fx, lpy)
        ldx, ldy, has = np.where(tail, fx, ldx), np.where(tail, fy, ldy), has | tail

    # "already covered" check against the lines accepted so far (sequential over slots)
    q1x, q1y = inv_t * rel1x, inv_t * rel1y
    q2x, q2y = inv_t * rel2x, inv_t * rel2y
    accepted = np.zeros((n, o_n), dtype=bool)
    for o in range(o_n):
        cand = has[:, o]
        if o > 0 and cand.any():
            cov1 = (
                _det(q1x[:, o : o + 1] - lpx[:, :o], q1y[:, o : o + 1] - lpy[:, :o], ldx[:, :o], ldy[:, :o]) - inv_t * r
                >= -RVO_EPSILON
            )
            cov2 = (
                _det(q2x[:, o : o + 1] - lpx[:, :o], q2y[:, o : o + 1] - lpy[:, :o], ldx[:, :o], ldy[:, :o]) - inv_t * r
                >= -RVO_EPSILON
            )
            covered = np.any(accepted[:, :o] & cov1 & cov2, axis=1)
            cand = cand & ~covered
        accepted[:, o] = cand
    # RVO2 also skips covered edges that would not have produced a line: same result.
    return lpx, lpy, ldx, ldy, accepted


# --------------------------------------------------------------------------- model


class OrcaCrowd:
    """ORCA crowd model (RVO2 semantics); see the module docstring and docs/crowd.md."""

    name: ClassVar[str] = "orca"
    params: ClassVar[tuple[ParamSpec, ...]] = (
        ParamSpec(
            name="safe_dist",
            type="float",
            default=0.5,
            low=0.0,
            high=5.0,
            help="released-code safe distance (m): two agents keep centre distance r + 0.1 + safe_dist; "
            "paper Tab. appendixSimulator: 0.5 dynamic crowds, 0.4 layouts",
        ),
        ParamSpec(
            name="time_horizon",
            type="float",
            default=5.0,
            low=0.01,
            high=100.0,
            help="ORCA time horizon for agents (s); RVO2/CrowdNav convention, not stated in the paper",
        ),
        ParamSpec(
            name="time_horizon_obst",
            type="float",
            default=2.0,
            low=0.01,
            high=100.0,
            help="ORCA time horizon for static obstacles (s); not stated in the paper",
        ),
        ParamSpec(
            name="neighbor_dist",
            type="float",
            default=10.0,
            low=0.0,
            high=1000.0,
            help="centre distance within which agents (and the robot) are neighbours (m)",
        ),
        ParamSpec(
            name="max_neighbors",
            type="int",
            default=10,
            low=0,
            high=1000,
            help="most agent neighbours per agent (RVO2 maxNeighbors); the robot comes on top",
        ),
        ParamSpec(
            name="engine",
            type="str",
            default="rvo2",
            choices=("rvo2", "numpy"),
            help="rvo2: C++ RVO2 via pyrvo (fast, float32); numpy: this package's implementation",
        ),
        ParamSpec(
            name="robot_rule",
            type="str",
            default="full",
            choices=("full", "released"),
            help="how people avoid the robot: full (alone: full responsibility, combined radius ORCA radius + "
            "safe_dist/2 + the robot's circumradius) or released (the fork's: half responsibility, as against a "
            "reciprocating agent, and combined radius r + 0.1 + safe_dist, the robot's size ignored)",
        ),
    )

    def __init__(self) -> None:
        self._n = 0
        self._engine: _NumpyEngine | _Rvo2Engine | None = None

    def reset(
        self,
        agents: Sequence[AgentSpec],
        segments: FloatArray,
        circles: FloatArray,
        params: Mapping[str, Any],
        dt_s: float,
        rng: np.random.Generator,
    ) -> None:
        """Set up for an episode. ``params`` override the defaults of :attr:`params`;
        ``AgentSpec.overrides`` override them per agent (all but ``engine``). ``rng`` is
        unused (ORCA is deterministic)."""
        world, per = resolve_agent_params(self.params, params, agents, "crowd model 'orca'", _PER_AGENT)
        radius, vmax, amax = agent_arrays(agents)
        obst = build_obstacles(segments, circles)
        cfg = _AgentConfig(
            radius=radius,
            orca_radius=np.maximum(radius, 0.5 * (radius + RELEASED_INFLATION_M + per["safe_dist"])),
            released_robot=world["robot_rule"] == "released",
            safe=per["safe_dist"],
            vmax=vmax,
            amax=amax,
            tau=per["time_horizon"],
            tau_obst=per["time_horizon_obst"],
            neighbor_dist=per["neighbor_dist"],
            max_neighbors=per["max_neighbors"].astype(np.int64),
            dt_s=float(dt_s),
        )
        self._n = len(agents)
        self._limits = VelocityLimits(cfg.vmax, cfg.amax, cfg.dt_s)
        if world["engine"] == "numpy":
            self._engine = _NumpyEngine(cfg, obst)
        else:
            self._engine = _Rvo2Engine(cfg, obst)

    @property
    def engine(self) -> str:
        """The engine in use (``numpy`` or ``rvo2``)."""
        return "numpy" if isinstance(self._engine, _NumpyEngine) else "rvo2"

    def step(
        self,
        positions: FloatArray,
        velocities: FloatArray,
        pref_velocities: FloatArray,
        robot: FloatArray,
        reacts_to_robot: np.ndarray,
    ) -> FloatArray:
        """New velocities (N, 2) m/s from positions (N, 2) m, current and preferred
        velocities (N, 2) m/s, the robot disk ``[x, y, vx, vy, r]`` (r = 0: no robot) and
        the (N,) mask of agents that avoid it."""
        if self._engine is None:
            raise FollowbenchError("crowd model 'orca': step() called before reset()")
        pos = np.asarray(positions, dtype=float).reshape(-1, 2)
        vel = np.asarray(velocities, dtype=float).reshape(-1, 2)
        pref = np.asarray(pref_velocities, dtype=float).reshape(-1, 2)
        if pos.shape[0] != self._n:
            raise ValueError(f"crowd model 'orca': expected {self._n} agents, got {pos.shape[0]}")
        if self._n == 0:
            return np.zeros((0, 2))
        rob = np.asarray(robot, dtype=float).reshape(5)
        reacts = np.asarray(reacts_to_robot, dtype=bool).reshape(-1)
        v_orca = self._engine.velocities(pos, vel, pref, rob, reacts)
        return self._limits(vel, v_orca)


class _AgentConfig:
    """Per-agent ORCA parameters as arrays (all (N,))."""

    __slots__ = (
        "amax",
        "dt_s",
        "inv_tau",
        "max_neighbors",
        "neighbor_dist",
        "neighbor_dist_sq",
        "orca_radius",
        "orca_radius_robot",
        "radius",
        "robot_r_scale",
        "robot_resp",
        "safe",
        "tau",
        "tau_obst",
        "vmax",
    )

    def __init__(
        self,
        *,
        radius: FloatArray,
        orca_radius: FloatArray,
        released_robot: bool = False,
        safe: FloatArray,
        vmax: FloatArray,
        amax: FloatArray,
        tau: FloatArray,
        tau_obst: FloatArray,
        neighbor_dist: FloatArray,
        max_neighbors: IntArray,
        dt_s: float,
    ) -> None:
        self.radius, self.orca_radius, self.safe = radius, orca_radius, safe
        self.vmax, self.amax, self.tau, self.tau_obst = vmax, amax, tau, tau_obst
        self.neighbor_dist, self.max_neighbors, self.dt_s = neighbor_dist, max_neighbors, dt_s
        #: derived: 1 / tau, and the ORCA radius against the robot less the robot's radius
        self.inv_tau = 1.0 / tau
        self.neighbor_dist_sq = neighbor_dist**2
        #: the robot line: combined radius orca_radius_robot + robot_r_scale * R, offset
        #: robot_resp * u. Ours: the person alone avoids (responsibility 1) and keeps safe_dist / 2
        #: more than from a person; released (``robot_rule=released``): the fork's ORCA, which
        #: treats the robot as any neighbour (responsibility 1/2) and ignores its radius
        #: (combined radius r + 0.1 + safe_dist, 0.9 m for people of 0.3 m and safe_dist 0.5).
        if released_robot:
            self.orca_radius_robot = radius + RELEASED_INFLATION_M + safe
            self.robot_r_scale, self.robot_resp = 0.0, 0.5
        else:
            self.orca_radius_robot = orca_radius + 0.5 * safe
            self.robot_r_scale, self.robot_resp = 1.0, 1.0


def _robot_lines(
    cfg: _AgentConfig, pos: FloatArray, vel: FloatArray, robot: FloatArray, reacts: BoolArray
) -> tuple[IntArray, FloatArray, FloatArray]:
    """The full-responsibility ORCA line of each reacting agent against the robot.

    Same construction as :func:`agent_lines` (responsibility 1, combined radius
    ``orca_radius + safe_dist/2 + R``), written with complex numbers (fewer numpy calls
    than real pairs). Returns the agents concerned (indices), the line points and
    directions (complex).

    The cut-off-circle and collision branches are evaluated only when some agent takes
    them (``np.where`` with an all-false mask returns the other branch unchanged), and
    positions/velocities are read as complex views of the (N, 2) arrays: the values are
    the same as building ``x + 1j * y``.
    """
    posc = _as_complex(pos)
    rel = complex(robot[0], robot[1]) - posc
    rr, ri = rel.real, rel.imag
    dist_sq = rr * rr + ri * ri
    sel = reacts & (dist_sq < cfg.neighbor_dist_sq)
    idx = sel.nonzero()[0]
    if robot[4] <= 0.0 or idx.shape[0] == 0:
        e = np.zeros(0, dtype=complex)
        return idx, e, e
    velc = _as_complex(vel)
    if idx.shape[0] == pos.shape[0]:
        p, d_sq, v = rel, dist_sq, velc
        comb = cfg.orca_radius_robot + cfg.robot_r_scale * robot[4]
        inv_tau = cfg.inv_tau
    else:
        p, d_sq, v = rel[idx], dist_sq[idx], velc[idx]
        comb = cfg.orca_radius_robot[idx] + cfg.robot_r_scale * robot[4]
        inv_tau = cfg.inv_tau[idx]
    vr = v - complex(robot[2], robot[3])
    inv_dt = 1.0 / cfg.dt_s
    comb_sq = comb * comb
    with np.errstate(divide="ignore", invalid="ignore"):
        w = vr - inv_tau * p
        wl = np.abs(w)
        dotp = (w.conjugate() * p).real
        cut = (dotp < 0.0) & (dotp * dotp > comb_sq * wl * wl)
        leg = np.sqrt(np.maximum(d_sq - comb_sq, 0.0))
        left = (p.conjugate() * w).imag > 0.0
        lc = np.empty(leg.shape, dtype=complex)
        lc.real = leg
        lc.imag = comb
        legdir = np.where(left, p * lc, -(p * lc.conjugate())) / d_sq
        direction = legdir
        u = (vr.conjugate() * legdir).real * legdir - vr
        if count_nonzero(cut):
            uw = w / wl
            direction = np.where(cut, -1j * uw, direction)
            u = np.where(cut, (comb * inv_tau - wl) * uw, u)
        coll = d_sq <= comb_sq
        if count_nonzero(coll):
            w2 = vr - inv_dt * p
            wl2 = np.abs(w2)
            uw2 = w2 / wl2
            direction = np.where(coll, -1j * uw2, direction)
            u = np.where(coll, (comb * inv_dt - wl2) * uw2, u)
    bad = ~(np.isfinite(direction) & np.isfinite(u))
    if count_nonzero(bad):
        direction, u = np.where(bad, 1.0 + 0j, direction), np.where(bad, 0j, u)
    if cfg.robot_resp != 1.0:
        u = cfg.robot_resp * u
    return idx, v + u, direction  # type: ignore[return-value]  # complex-valued 2D vectors


def _as_complex(a: FloatArray) -> np.ndarray:
    """An (N, 2) float array as (N,) complex ``x + iy`` (a view when the layout allows)."""
    return np.ascontiguousarray(a, dtype=np.float64).view(np.complex128).ravel()


class _NumpyEngine:
    def __init__(self, cfg: _AgentConfig, obst: ObstacleVertices) -> None:
        self.cfg = cfg
        self.obst = obst
        self.k_max = int(cfg.max_neighbors.max()) if cfg.max_neighbors.size else 0
        self.nd_max = float(cfg.neighbor_dist.max()) if cfg.neighbor_dist.size else 0.0

    def neighbors(self, pos: FloatArray) -> tuple[IntArray, BoolArray]:
        """RVO2 agent neighbours: (N, K) indices (nearest first) and validity."""
        n = pos.shape[0]
        k = min(self.k_max, n - 1)
        if k <= 0:
            return np.zeros((n, 0), dtype=np.int64), np.zeros((n, 0), dtype=bool)
        tree = cKDTree(pos)
        dist, idx = tree.query(pos, k=k + 1, distance_upper_bound=self.nd_max)
        dist, idx = np.atleast_2d(dist), np.atleast_2d(idx)
        not_self = idx != np.arange(n)[:, None]
        ok = not_self & (idx < n) & (dist < self.cfg.neighbor_dist[:, None])
        # drop self (or, with coincident agents, the surplus column) and keep max_neighbors
        rank = np.cumsum(ok, axis=1)
        ok &= rank <= self.cfg.max_neighbors[:, None]
        order = np.argsort(~ok, axis=1, kind="stable")[:, :k]
        idx = np.take_along_axis(idx, order, axis=1)
        ok = np.take_along_axis(ok, order, axis=1)
        return np.where(ok, idx, 0), ok

    def lines(
        self, pos: FloatArray, vel: FloatArray, robot: FloatArray, reacts: BoolArray
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, BoolArray, int]:
        cfg = self.cfg
        opx, opy, odx, ody, ov = obstacle_lines(self.obst, pos, vel, cfg.orca_radius, cfg.tau_obst, cfg.vmax)
        nb, nv = self.neighbors(pos)
        apx, apy, adx, ady = agent_lines(
            pos[:, None, :],
            vel[:, None, :],
            cfg.orca_radius[:, None],
            (1.0 / cfg.tau)[:, None],
            pos[nb],
            vel[nb],
            cfg.orca_radius[nb],
            1.0 / cfg.dt_s,
            0.5,
        )
        parts_px, parts_py, parts_dx, parts_dy, parts_v = [opx, apx], [opy, apy], [odx, adx], [ody, ady], [ov, nv]
        if robot[4] > 0.0 and reacts.any():
            ridx, rpt, rdir = _robot_lines(cfg, pos, vel, robot, reacts)
            n = pos.shape[0]
            col = np.zeros((n, 4))
            col[ridx] = np.column_stack((rpt.real, rpt.imag, rdir.real, rdir.imag))
            ron = np.zeros(n, dtype=bool)
            ron[ridx] = True
            parts_px.append(col[:, 0:1])
            parts_py.append(col[:, 1:2])
            parts_dx.append(col[:, 2:3])
            parts_dy.append(col[:, 3:4])
            parts_v.append(ron[:, None])
        return (
            np.concatenate(parts_px, axis=1),
            np.concatenate(parts_py, axis=1),
            np.concatenate(parts_dx, axis=1),
            np.concatenate(parts_dy, axis=1),
            np.concatenate(parts_v, axis=1),
            opx.shape[1],
        )

    def velocities(
        self, pos: FloatArray, vel: FloatArray, pref: FloatArray, robot: FloatArray, reacts: BoolArray
    ) -> FloatArray:
        px, py, dx, dy, valid, n_obst = self.lines(pos, vel, robot, reacts)
        return solve_orca_lp(px, py, dx, dy, valid, n_obst, self.cfg.vmax, pref)


class _Rvo2Engine:
    """RVO2 (pyrvo) for agents and obstacles; the robot line is added here.

    The robot is not an RVO2 agent (RVO2 agents are all reciprocal, and the target must
    not see it). After RVO2's step, each reacting agent's full-responsibility robot line
    is checked against its RVO2 velocity; where the velocity violates it, that agent's
    RVO2 lines are read back, the robot line appended, and the LP solved again with
    :func:`solve_orca_lp_scalar` (the same programs as :func:`solve_orca_lp`, scalar,
    since only a few agents need it). Where RVO2's LP2 was feasible this equals solving with the
    robot line from the start (a satisfied constraint does not move a convex optimum).

    Shortcut (same result): the robot line is the last line, so the re-run's LP2 ends, when
    its float64 result over RVO2's lines violates the robot line, with LP1 on the robot line
    against all earlier lines, which depends only on the lines, ``vmax`` and the preferred
    velocity. Where RVO2's float32 velocity violates the robot line by more than
    ``_SURE_VIOLATION`` (1e-3 m/s, far above the float32/float64 difference), that LP1 is
    solved directly; otherwise (borderline, about 1 % of the re-solves while following) or
    if it is infeasible, the full LP2/LP3 runs as before. Checked against the full re-solve
    on 9214 re-solves in following situations: identical.
    """

    def __init__(self, cfg: _AgentConfig, obst: ObstacleVertices) -> None:
        try:
            import pyrvo
        except ImportError:  # pragma: no cover - depends on the environment
            raise FollowbenchError(
                "crowd model 'orca': engine 'rvo2' needs the pyrvo package (pip install pyrvo), or pass engine=numpy"
            ) from None
        self.cfg = cfg
        n = cfg.radius.shape[0]
        sim = pyrvo.RVOSimulator()
        sim.set_time_step(cfg.dt_s)
        for i in range(n):
            sim.add_agent(
                (0.0, 0.0),
                float(cfg.neighbor_dist[i]),
                int(cfg.max_neighbors[i]),
                float(cfg.tau[i]),
                float(cfg.tau_obst[i]),
                float(cfg.orca_radius[i]),
                float(cfg.vmax[i]),
                (0.0, 0.0),
            )
        for loop in obst.loops:
            sim.add_obstacle([(float(x), float(y)) for x, y in loop])
        sim.process_obstacles()
        self.sim = sim
        self.n = n
        self._agents = range(n)
        self._set_pos = sim.set_agent_position
        self._set_vel = sim.set_agent_velocity
        self._set_pref = sim.set_agent_pref_velocity
        self._get_vel = sim.get_agent_velocity
        self._to_tuple = pyrvo.Vector2.to_tuple
        self._vmax: list[float] = cfg.vmax.tolist()
        self._inv_dt = 1.0 / cfg.dt_s
        self._robot_r = math.nan  # the robot radius the cached robot terms are for (nan: none yet)
        self._last_bits: np.ndarray | None = None  # RVO2's velocities after the last step, as int64 bits
        self._robot_c: tuple[FloatArray, FloatArray, FloatArray, FloatArray] = ()  # type: ignore[assignment]

    def velocities(
        self, pos: FloatArray, vel: FloatArray, pref: FloatArray, robot: FloatArray, reacts: BoolArray
    ) -> FloatArray:
        rn = self._agents
        _consume(map(self._set_pos, rn, pos.tolist()))
        # RVO2 keeps each agent's last new velocity (do_step sets velocity_ = newVelocity_),
        # which is what was read back last step: only the velocities that differ from it
        # bit for bit (those the robot line or the limits changed, about 30 %) are set again
        # (setting an equal one stores the same float32). About 4 us less on 31 agents.
        vel = np.ascontiguousarray(vel, dtype=np.float64)
        last = self._last_bits
        if last is None or last.shape != vel.shape:
            _consume(map(self._set_vel, rn, vel.tolist()))
        else:
            # rows with a differing coordinate: the (N, 2) mask read as (N,) uint16
            ch = (vel.view(np.int64) != last).view(np.uint16).reshape(-1).nonzero()[0]
            if ch.shape[0]:
                _consume(map(self._set_vel, ch.tolist(), vel.take(ch, axis=0).tolist()))
        _consume(map(self._set_pref, rn, pref.tolist()))
        self.sim.do_step()
        out = np.fromiter(
            chain.from_iterable(map(self._to_tuple, map(self._get_vel, rn))), dtype=np.float64, count=2 * self.n
        ).reshape(self.n, 2)
        self._last_bits = out.view(np.int64)  # out is not written to (_add_robot copies it)
        if robot[4] > 0.0 and count_nonzero(reacts):
            out = self._add_robot(pos, vel, pref, robot, reacts, out)
        return out

    def _robot_terms(self, r: float) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """Per-agent constants of the robot line for robot radius ``r`` (the same each
        step of an episode): combined radius, its square, times 1/tau, times 1/dt."""
        if r != self._robot_r:
            cfg = self.cfg
            comb = cfg.orca_radius_robot + cfg.robot_r_scale * r
            self._robot_c = (comb, comb * comb, comb * cfg.inv_tau, comb * (1.0 / cfg.dt_s))
            self._robot_r = r
        return self._robot_c

    def _add_robot(
        self, pos: FloatArray, vel: FloatArray, pref: FloatArray, robot: FloatArray, reacts: BoolArray, out: FloatArray
    ) -> FloatArray:
        """RVO2's velocities ``out`` with the robot line added where they violate it.

        The robot line of each agent is :func:`_robot_lines`' (the same expressions, so the
        same values), but evaluated for all agents and masked afterwards (no gathers), with
        the per-episode constants cached (:meth:`_robot_terms`), and without ``errstate``
        unless a divisor is zero. The non-finite fix of :func:`_robot_lines` runs only when
        some violation gap is non-finite (any non-finite direction or offset makes the gap
        non-finite)."""
        cfg = self.cfg
        rx, ry, rvx, rvy, rr_ = robot.tolist()
        terms = self._robot_terms(rr_)
        p = complex(rx, ry) - _as_complex(pos)
        pr, pi = p.real, p.imag
        d_sq = pr * pr + pi * pi
        sel = reacts & (d_sq < cfg.neighbor_dist_sq)
        if not count_nonzero(sel):
            return out
        v = _as_complex(vel)
        vr = v - complex(rvx, rvy)
        w = vr - cfg.inv_tau * p
        wl = np.abs(w)
        n = d_sq.shape[0]
        if count_nonzero(d_sq * wl) == n:
            direction, u = self._robot_line_terms(p, d_sq, vr, w, wl, terms, self._inv_dt)
        else:  # a zero divisor (robot centre on an agent's, or w = 0): as _robot_lines, quietly
            with np.errstate(divide="ignore", invalid="ignore"):
                direction, u = self._robot_line_terms(p, d_sq, vr, w, wl, terms, self._inv_dt)
        if cfg.robot_resp != 1.0:
            u = cfg.robot_resp * u
        res = _as_complex(out)
        pt = v + u
        gap = (direction.conjugate() * (pt - res)).imag  # > 0: RVO2's velocity violates the robot line
        if count_nonzero(np.isfinite(gap)) != n:
            bad = ~(np.isfinite(direction) & np.isfinite(u))
            direction, u = np.where(bad, 1.0 + 0j, direction), np.where(bad, 0j, u)
            pt = v + u
            with np.errstate(invalid="ignore"):
                gap = (direction.conjugate() * (pt - res)).imag
        sel &= gap > 0.0
        sel_idx = sel.nonzero()[0]
        if sel_idx.shape[0] == 0:
            return out
        sim = self.sim
        get_line = sim.get_agent_orca_line
        vmax = self._vmax
        out = out.copy()
        for i, rp, rd, g, (ox, oy) in zip(
            sel_idx.tolist(),
            pt[sel_idx].tolist(),
            direction[sel_idx].tolist(),
            gap[sel_idx].tolist(),
            pref.take(sel_idx, axis=0).tolist(),  # take: cheaper than pref[sel_idx]
            strict=True,
        ):
            vm = vmax[i]
            k = sim.get_agent_num_orca_lines(i)
            lines = [(lpx, lpy, ldx, ldy) for (ldx, ldy), (lpx, lpy) in map(get_line, repeat(i, k), range(k))]
            lines.append((rp.real, rp.imag, rd.real, rd.imag))
            new = None
            if g > _SURE_VIOLATION:
                # RVO2's velocity violates the robot line clearly, so the float64 LP2 over
                # RVO2's lines does too (it differs from RVO2's float32 result by round-off),
                # and appending the robot line as the last line makes LP2 end with exactly
                # this LP1 on it: the same result without re-running LP2 over all lines.
                new = _lp1_scalar(lines, k, vm, ox, oy, False)
            if new is None:  # borderline or infeasible: the full LP2/LP3 with the robot line
                n_obs = k - sim.get_agent_num_agent_neighbors(i)
                new = solve_orca_lp_scalar(lines, n_obs, vm, (ox, oy))
            out[i] = new
        return out

    @staticmethod
    def _robot_line_terms(
        p: np.ndarray,
        d_sq: FloatArray,
        vr: np.ndarray,
        w: np.ndarray,
        wl: FloatArray,
        terms: tuple[FloatArray, FloatArray, FloatArray, FloatArray],
        inv_dt: float,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Direction and offset ``u`` of every agent's robot line: the expressions of
        :func:`_robot_lines` (complex), all agents at once; ``terms`` from :meth:`_robot_terms`.

        The leg direction is ``p * (+-leg + i comb) / |p|^2``: the same value as
        ``_robot_lines``' ``where(left, p * lc, -(p * conj(lc)))`` (negating a factor
        negates the rounded product exactly); where ``leg`` is 0 the signs of zeros could
        differ, but then the agent is in collision and the collision branch replaces both
        direction and offset."""
        comb, comb_sq, comb_it, comb_dt = terms
        dotp = (w.conjugate() * p).real
        cut = (dotp < 0.0) & (dotp * dotp > comb_sq * wl * wl)
        leg = np.sqrt(np.maximum(d_sq - comb_sq, 0.0))
        left = (p.conjugate() * w).imag > 0.0
        lc = comb * 1j  # imag = comb, real = +0: overwritten
        lc.real = np.where(left, leg, -leg)
        direction = p * lc / d_sq
        u = (vr.conjugate() * direction).real * direction - vr
        if count_nonzero(cut):
            uw = w / wl
            direction = np.where(cut, -1j * uw, direction)
            u = np.where(cut, (comb_it - wl) * uw, u)
        coll = d_sq <= comb_sq
        if count_nonzero(coll):
            with np.errstate(divide="ignore", invalid="ignore"):
                w2 = vr - inv_dt * p
                wl2 = np.abs(w2)
                uw2 = w2 / wl2
                direction = np.where(coll, -1j * uw2, direction)
                u = np.where(coll, (comb_dt - wl2) * uw2, u)
        return direction, u
