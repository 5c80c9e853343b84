"""The reference check of the RDA solver: the same MPC problem as one generic nonlinear
program, OBCA style (Zhang, Liniger and Borrelli, "Optimization-Based Collision Avoidance",
IEEE TCST 2021), solved by IPOPT through CasADi.

Same cost, dynamics, limits and obstacle slots as :class:`~followbench_planners.mpc.rda.RDASolver`;
the distance constraints are written with their dual multipliers as decision variables
(no ADMM, no penalties)::

    min  ws sum_t |s_t - s_ref,t|^2 + wu sum_t (v_t - v_ref)^2 - slack_gain sum_t d_t
    s.t. s_{t+1} = f(s_t, u_t), limits as in RDASolver, min_sd <= d_t <= max_sd,
         lambda_mt^T (A_m p_t - b_mt) - mu_mt^T h - r_m >= d_t,
         G^T mu_mt + R(theta_t)^T A_m^T lambda_mt = 0,  |A_m^T lambda_mt|^2 <= 1,
         lambda_mt >= 0, mu_mt >= 0

(strong duality makes the first line "the rectangle keeps distance d_t + r_m from
obstacle m"). :func:`evaluate_plan` scores any plan against this problem the same way, so
the two solvers' costs and constraint violations can be set side by side
(``benchmarks/bench_mpc.py``, ``tests/planners/test_rda.py``).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from followbench.types import FloatArray, IntArray
from followbench_planners.mpc.geometry import box_polygon_distance, halfspaces, to_body
from followbench_planners.mpc.rda import RDAConfig, RDAObstacles, _reachable, plan_cost, rollout

__all__ = ["PlanScore", "ReferenceResult", "ReferenceSolver", "evaluate_plan"]

_POINT_A = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]])


@dataclass(frozen=True, slots=True, kw_only=True)
class PlanScore:
    """A plan (controls and safety distances) scored against the MPC problem.

    ``cost``: the objective with the states rolled out exactly from the controls and each
    ``d_t`` lowered to the clearance the plan actually has (``min(d_t, clearance_t)``: the
    largest feasible safety distance for these controls); ``violation``: the largest violation
    of any constraint by that plan (m, m/s or rad/s): a clearance below ``min_sd``, a control
    outside its box, a control step beyond the acceleration limits, the first control outside
    the one-step window of the executed velocity; ``claimed_excess``: how far the plan's own
    ``d_t`` exceeded its clearance (m; 0 for a consistent plan)."""

    cost: float
    violation: float
    claimed_excess: float
    clearance: FloatArray


def evaluate_plan(
    config: RDAConfig,
    state: FloatArray,
    velocity: tuple[float, float],
    reference: FloatArray,
    ref_speed: float,
    obstacles: RDAObstacles,
    controls: FloatArray,
    safety: FloatArray,
) -> PlanScore:
    """Score ``controls`` (T, 2) and ``safety`` (T,) for the problem (see :class:`PlanScore`).
    ``reference`` (T+1, 3) as the solver used it (headings unwrapped)."""
    cfg = config
    T = cfg.horizon
    u = np.asarray(controls, float)
    s = rollout(np.asarray(state, float), u, cfg.dt_s, cfg.dynamics)
    K = len(obstacles)
    if K:
        verts = obstacles.at(np.arange(1, T + 1), cfg.dt_s)  # (K, T, E, 2)
        poses = np.broadcast_to(s[1:], (K, T, 3)).reshape(-1, 3)
        d = box_polygon_distance(to_body(verts.reshape(K * T, -1, 2), poses), 0.5 * cfg.length_m, 0.5 * cfg.width_m)[0]
        clear = (d.reshape(K, T) - obstacles.radii[:, None]).min(axis=0)
    else:
        clear = np.full(T, np.inf)
    sd = np.asarray(safety, float)
    d_eval = np.minimum(np.minimum(sd, clear), cfg.max_sd_m)
    cost = plan_cost(cfg, s, u, d_eval, reference, ref_speed)
    viol = [float(np.max(cfg.min_sd_m - d_eval, initial=0.0))]
    viol.append(float(np.max(u[:, 0] - cfg.v_max_mps, initial=0.0)))
    viol.append(float(np.max(cfg.v_min_mps - u[:, 0], initial=0.0)))
    viol.append(float(np.max(np.abs(u[:, 1]) - cfg.w_max_radps, initial=0.0)))
    du = np.abs(np.diff(u, axis=0))
    viol.append(float(np.max(du[:, 0] - cfg.a_max_mps2 * cfg.dt_s, initial=0.0)))
    viol.append(float(np.max(du[:, 1] - cfg.alpha_max_radps2 * cfg.dt_s, initial=0.0)))
    if cfg.tie_first_control:
        vlo, vhi = _reachable(velocity[0], cfg.a_max_mps2, cfg.decel_max_mps2, cfg.dt_s)
        wlo, whi = _reachable(velocity[1], cfg.alpha_max_radps2, cfg.alpha_max_radps2, cfg.dt_s)
        viol.append(max(0.0, vlo - u[0, 0], u[0, 0] - vhi, wlo - u[0, 1], u[0, 1] - whi))
    return PlanScore(
        cost=cost,
        violation=max(viol),
        claimed_excess=float(np.max(sd - clear, initial=0.0)),
        clearance=clear,
    )


@dataclass(frozen=True, slots=True, kw_only=True)
class ReferenceResult:
    """IPOPT's answer: ``controls`` (T, 2), ``safety_distances`` (T,), ``states`` (T+1, 3),
    ``cost`` (its objective), ``status`` (IPOPT's return status), ``success``, ``solve_time_s``."""

    controls: FloatArray
    safety_distances: FloatArray
    states: FloatArray
    cost: float
    status: str
    success: bool
    solve_time_s: float


class ReferenceSolver:
    """The OBCA nonlinear program of one problem shape (horizon, ``slots`` obstacles of
    ``max_edges`` edges), built once with CasADi and solved with IPOPT for any data."""

    def __init__(self, config: RDAConfig, slots: int, ipopt_tol: float = 1e-8, max_iter: int = 3000) -> None:
        self.config = cfg = config
        self.slots = M = int(slots)
        T, E, dt = cfg.horizon, cfg.max_edges, cfg.dt_s
        hx, hy = 0.5 * cfg.length_m, 0.5 * cfg.width_m
        h = ca.DM([hx, hy, hx, hy])
        X = ca.SX.sym("X", 3, T + 1)
        U = ca.SX.sym("U", 2, T)
        D = ca.SX.sym("D", T)
        L = ca.SX.sym("L", E, M * T)
        Mu = ca.SX.sym("Mu", 4, M * T)
        # parameters: x0 (3), reference (3 (T+1)), v_ref, slot data A (M E 2), b (M T E), r (M)
        x0 = ca.SX.sym("x0", 3)
        ref = ca.SX.sym("ref", 3, T + 1)
        vref = ca.SX.sym("vref")
        Ap = ca.SX.sym("A", E, 2 * M)
        bp = ca.SX.sym("b", E, M * T)
        rp = ca.SX.sym("r", M)
        cost = (
            cfg.ws * ca.sumsqr(X[:, 1:] - ref[:, 1:]) + cfg.wu * ca.sumsqr(U[0, :] - vref) - cfg.slack_gain * ca.sum1(D)
        )
        g = [X[:, 0] - x0]
        lbg = [0.0] * 3
        ubg = [0.0] * 3
        for t in range(T):
            th, v, w = X[2, t], U[0, t], U[1, t]
            if cfg.dynamics == "exact":
                a = 0.5 * dt * w
                sinc = ca.if_else(ca.fabs(a) < 1e-4, 1.0 - a * a / 6.0, ca.sin(a) / a)
                phi = th + a
                step = v * dt * sinc
            else:
                phi = th
                step = v * dt
            nxt = ca.vertcat(X[0, t] + step * ca.cos(phi), X[1, t] + step * ca.sin(phi), th + w * dt)
            g.append(X[:, t + 1] - nxt)
            lbg += [0.0] * 3
            ubg += [0.0] * 3
        for t in range(T - 1):
            g.append(U[:, t + 1] - U[:, t])
            lbg += [-cfg.a_max_mps2 * dt, -cfg.alpha_max_radps2 * dt]
            ubg += [cfg.a_max_mps2 * dt, cfg.alpha_max_radps2 * dt]
        for m in range(M):
            A = Ap[:, 2 * m : 2 * m + 2]  # (E, 2)
            for t in range(T):
                col = m * T + t
                lam = L[:, col]
                mu = Mu[:, col]
                p = X[0:2, t + 1]
                th = X[2, t + 1]
                R = ca.vertcat(ca.horzcat(ca.cos(th), -ca.sin(th)), ca.horzcat(ca.sin(th), ca.cos(th)))
                # lambda^T (A p - b) - mu^T h - r >= d
                g.append(ca.dot(lam, ca.mtimes(A, p) - bp[:, col]) - ca.dot(mu, h) - rp[m] - D[t])
                lbg.append(0.0)
                ubg.append(ca.inf)
                # G^T mu + R^T A^T lambda = 0, G = [I; -I]
                g.append(mu[0:2] - mu[2:4] + ca.mtimes(R.T, ca.mtimes(A.T, lam)))
                lbg += [0.0, 0.0]
                ubg += [0.0, 0.0]
                g.append(ca.sumsqr(ca.mtimes(A.T, lam)))
                lbg.append(-ca.inf)
                ubg.append(1.0)
        w_all = ca.vertcat(ca.vec(X), ca.vec(U), D, ca.vec(L), ca.vec(Mu))
        params = ca.vertcat(x0, ca.vec(ref), vref, ca.vec(Ap), ca.vec(bp), rp)
        self._nlp = {"x": w_all, "f": cost, "g": ca.vertcat(*g), "p": params}
        self._lbg = np.array(lbg, float)
        self._ubg = np.array(ubg, float)
        opts: dict[str, Any] = {
            "ipopt.print_level": 0,
            "print_time": 0,
            "ipopt.tol": ipopt_tol,
            "ipopt.max_iter": max_iter,
            "ipopt.sb": "yes",
        }
        self._solver = ca.nlpsol("obca", "ipopt", self._nlp, opts)
        self._sizes = (3 * (T + 1), 2 * T, T, E * M * T, 4 * M * T)

    def _slot_data(self, obstacles: RDAObstacles, slot_index: IntArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        cfg = self.config
        T, E, M = cfg.horizon, cfg.max_edges, self.slots
        A = np.zeros((M, E, 2))
        b = np.zeros((M, T, E))
        r = np.zeros(M)
        idx = np.asarray(slot_index, np.int64)
        for m, k in enumerate(idx.tolist()):
            v0 = obstacles.vertices[k]
            Ak, bk, _ = halfspaces(v0[None])
            Ak, bk = Ak[0], bk[0]
            if int(obstacles.counts[k]) == 1:
                Ak = np.zeros((E, 2))
                Ak[:4] = _POINT_A
                bk = Ak @ v0[0]
            shift = obstacles.displacement(np.arange(1, T + 1), cfg.dt_s)[k]  # (T, 2)
            A[m] = Ak
            b[m] = bk[None, :] + shift @ Ak.T
            r[m] = obstacles.radii[k]
        return A, b, r

    def solve(
        self,
        state: FloatArray,
        velocity: tuple[float, float],
        reference: FloatArray,
        ref_speed: float,
        obstacles: RDAObstacles,
        slot_index: IntArray,
        init_controls: FloatArray | None = None,
    ) -> ReferenceResult:
        """Solve for the obstacles ``slot_index`` (the slots of an RDASolver result), with
        ``reference`` (T+1, 3) (headings unwrapped); start from ``init_controls`` (T, 2) rolled
        out (default: zeros), with multipliers from the distance certificate there."""
        cfg = self.config
        T, E, M = cfg.horizon, cfg.max_edges, self.slots
        t0 = time.perf_counter()
        x0 = np.asarray(state, float)[:3]
        A, b, r = self._slot_data(obstacles, slot_index)
        p = np.concatenate(
            [
                x0,
                np.asarray(reference, float).T.reshape(-1, order="F"),
                [ref_speed],
                A.transpose(1, 0, 2).reshape(E, 2 * M).reshape(-1, order="F"),
                b.transpose(2, 0, 1).reshape(E, M * T).reshape(-1, order="F"),
                r,
            ]
        )
        u0 = np.zeros((T, 2)) if init_controls is None else np.asarray(init_controls, float)
        s0 = rollout(x0, u0, cfg.dt_s, cfg.dynamics)
        lam0, mu0, d0 = self._certificates(s0, obstacles, slot_index, A)
        w0 = np.concatenate(
            [
                s0.T.reshape(-1, order="F"),
                u0.T.reshape(-1, order="F"),
                d0,
                lam0.reshape(-1, order="F"),
                mu0.reshape(-1, order="F"),
            ]
        )
        n_x, n_u, n_d, _, _ = self._sizes
        lbx = np.full(w0.shape, -np.inf)
        ubx = np.full(w0.shape, np.inf)
        o = n_x
        lbx[o : o + n_u : 2], ubx[o : o + n_u : 2] = cfg.v_min_mps, cfg.v_max_mps
        lbx[o + 1 : o + n_u : 2], ubx[o + 1 : o + n_u : 2] = -cfg.w_max_radps, cfg.w_max_radps
        if cfg.tie_first_control:
            vlo, vhi = _reachable(velocity[0], cfg.a_max_mps2, cfg.decel_max_mps2, cfg.dt_s)
            wlo, whi = _reachable(velocity[1], cfg.alpha_max_radps2, cfg.alpha_max_radps2, cfg.dt_s)
            lbx[o] = max(lbx[o], vlo)
            ubx[o] = min(ubx[o], vhi)
            lbx[o + 1] = max(lbx[o + 1], wlo)
            ubx[o + 1] = min(ubx[o + 1], whi)
        o += n_u
        lbx[o : o + n_d], ubx[o : o + n_d] = cfg.min_sd_m, cfg.max_sd_m
        o += n_d
        lbx[o:] = 0.0
        w0 = np.clip(w0, lbx, ubx)
        res = self._solver(x0=w0, p=p, lbx=lbx, ubx=ubx, lbg=self._lbg, ubg=self._ubg)
        stats = self._solver.stats()
        w = np.asarray(res["x"]).reshape(-1)
        X = w[:n_x].reshape(T + 1, 3)
        Uo = w[n_x : n_x + n_u].reshape(T, 2)
        Do = w[n_x + n_u : n_x + n_u + n_d]
        return ReferenceResult(
            controls=Uo,
            safety_distances=Do,
            states=X,
            cost=float(res["f"]),
            status=str(stats.get("return_status", "")),
            success=bool(stats.get("success", False)),
            solve_time_s=time.perf_counter() - t0,
        )

    def _certificates(
        self, states: FloatArray, obstacles: RDAObstacles, slot_index: IntArray, A: FloatArray
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Multipliers (E, M T), (4, M T) of the distance certificates at ``states`` and the
        safety distances they allow (T,), as IPOPT's starting point."""
        cfg = self.config
        T, E, M = cfg.horizon, cfg.max_edges, self.slots
        hx, hy = 0.5 * cfg.length_m, 0.5 * cfg.width_m
        lam = np.zeros((E, M * T))
        mu = np.zeros((4, M * T))
        d = np.full(T, cfg.max_sd_m)
        idx = np.asarray(slot_index, np.int64)
        if idx.size == 0:
            return lam, mu, d
        verts = obstacles.at(np.arange(1, T + 1), cfg.dt_s)[idx]  # (M, T, E, 2)
        poses = np.broadcast_to(states[1:], (M, T, 3)).reshape(-1, 3)
        dist, nrm, _ = box_polygon_distance(to_body(verts.reshape(M * T, E, 2), poses), hx, hy)
        th = poses[:, 2]
        c, s = np.cos(th), np.sin(th)
        yw = np.stack([c * nrm[:, 0] - s * nrm[:, 1], s * nrm[:, 0] + c * nrm[:, 1]], axis=1)
        Ar = np.repeat(A, T, axis=0)  # (M T, E, 2)
        lam = np.maximum(np.einsum("nek,nk->ne", Ar, yw), 0.0).T  # exact for rectangles and points
        mu = np.concatenate([np.maximum(-nrm, 0.0), np.maximum(nrm, 0.0)], axis=1).T
        clear = (dist.reshape(M, T) - obstacles.radii[idx][:, None]).min(axis=0)
        d = np.clip(clear, cfg.min_sd_m, cfg.max_sd_m)
        return lam, mu, d


def best_of(results: list[ReferenceResult]) -> ReferenceResult:
    """The lowest-cost successful result (or the lowest-cost one if none succeeded)."""
    ok = [r for r in results if r.success and math.isfinite(r.cost)]
    pool = ok or results
    return min(pool, key=lambda r: r.cost)
