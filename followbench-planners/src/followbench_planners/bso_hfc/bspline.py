"""B-spline back end of BSO-HFC: a cubic spline with uniform knot spacing, optimised with
L-BFGS-B and analytic gradients.

Released (MedlarTea/follow-bench ``socialRPF/BSO_HFC_planner/bspline_opt.py``, parameters
``bso_hfc_params.yaml``; paper Alg. bsohfc and Tab. appendixHyperparams):

* ``n_ctrl`` (10) control points of a degree-``p`` (3) spline with knot spacing ``dt`` and
  clamped ends (open uniform knots: the curve starts at the first control point, the robot,
  and ends at the last, the front-end goal); ``n_samples`` (40) samples at equal times over
  the ``n_ctrl - p`` spans;
* the seed is the Hybrid A* path; the first and last ``p`` control points stay fixed, the
  ``n_ctrl - 2p`` (4) inner ones are optimised inside the map window (box bounds);
* cost ``w_c sum max(0, d_thr - D(P_i))^2`` over the inner points (D: bilinear distance
  transform) ``+ w_g sum |P_i - g_i|^2`` (g: the guidance path resampled to ``n_ctrl``
  points) ``+ w_s sum |J_k|^2 + w_d (sum max(0, |V|^2 - v_max^2)^2 + sum max(0, |A|^2 -
  a_max^2)^2)`` over the velocity V, acceleration A and jerk J control points that involve an
  inner point; weights 40 / 1.5 / 20 / 0.02, d_thr 4.0 m, v_max 2.0 m/s, a_max 1.0 m/s^2;
* scipy L-BFGS-B, at most 60 iterations.

The jerk is taken over ``dt^3`` (``smoothness="timed"``, released), so ``w_s`` counts
``1 / dt^6`` times: 1e4 to 1e6 at the usual 0.1 - 0.4 s knot spacings. The smoothness term then
outweighs the clearance and guidance terms wherever they disagree, and the optimiser mostly
smooths the A* path between its fixed ends; the paper's weights (and d_thr = 4 m) are tuned to
that balance. ``smoothness="polygon"`` takes the control polygon's third differences instead
(Fast-Planner, EGO-Planner; Zhou et al. 2019, 2021): with the same weights the 4 m clearance
term then dominates and bends the path away from everything within 4 m, the followed person
included, so it is an option, not the default.

What we do differently (each behind a switch, ``released`` value in brackets):

* ``analytic gradients`` (the release let L-BFGS-B difference the cost numerically: 9
  evaluations per gradient of the 8 variables): exact gradients of every term; the bilinear distance is
  differentiated inside its cell;
* ``timing="clamped"`` [``"released"``]: the velocity, acceleration and jerk control points
  are those of the clamped knot vector (the end spans have the shorter knot intervals), and the
  seed control points sit at the spline's Greville abscissae along the A* path, so that a
  straight path is traversed at constant speed ``d_j / dt``. The release seeded the points at
  equal arc length and took differences over ``dt`` as if the knots were uniform, so the
  first and last spans really ran 3x faster than ``v_ref`` and the feasibility terms did not
  see it;
* ``accept="best"`` [``"success"``]: keep the optimiser's point whenever it lowers the cost;
  the release discarded it unless scipy reported success, which it does not when the 60
  iterations run out;
* ``ftol=2.2e-7`` [2.2e-9, scipy's default]: L-BFGS-B stops when an iteration lowers the cost
  by less than this fraction; the tighter default spends its iterations on sub-millimetre
  moves of the control points;
* ``collision_check=true`` [false]: the optimised curve is checked at its samples; if it comes
  closer to an obstacle than the robot's radius (``clearance_m``) where the seed's curve did
  not, the seed is kept. With the released smoothness scaling (above) the optimiser otherwise
  cuts the A* detour straight through the obstacle it went round;
* ``time_reallocation=true`` [false]: after the optimisation, if the sampled spline is faster
  than ``v_max`` or accelerates harder than ``a_max``, stretch ``dt`` by
  ``max(v / v_max, sqrt(a / a_max))`` (Zhou et al. 2019, Fast-Planner), so that the spline
  handed to the tracker respects both limits (at its samples; the soft ``w_d = 0.02`` terms
  alone do not).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import BSpline
from scipy.optimize import fmin_l_bfgs_b

from followbench.types import FloatArray
from followbench_planners.common.occupancy import OccupancyGrid

__all__ = ["SplineOptimizer", "SplineParams", "SplineResult", "resample_polyline"]


@dataclass(frozen=True, slots=True, kw_only=True)
class SplineParams:
    """Back-end parameters (SI units; paper Tab. appendixHyperparams, released
    ``bso_hfc_params.yaml``)."""

    degree: int = 3
    n_ctrl: int = 10
    n_samples: int = 40
    max_iter: int = 60
    ftol: float = 2.220446049250313e-07
    d_thr_m: float = 4.0
    w_c: float = 40.0
    w_g: float = 1.5
    w_s: float = 20.0
    w_d: float = 0.02
    v_max_mps: float = 2.0
    a_max_mps2: float = 1.0
    timing: str = "clamped"
    smoothness: str = "timed"
    accept: str = "best"
    time_reallocation: bool = True
    collision_check: bool = True
    clearance_m: float = 0.445


@dataclass(frozen=True, slots=True)
class SplineResult:
    """The optimised spline (grid frame): ``control_points`` (N, 2), knot spacing ``dt_s``
    (after any time reallocation), ``samples`` (S, 2) at ``times_s`` (S,), the tangent
    headings (S,), sampled speed (S,) and acceleration norm (S,), the optimiser's
    ``iterations`` and ``evaluations``, the costs before and after, the reallocation factor
    (1 = none) and whether the optimised points were ``rejected`` by the collision check."""

    control_points: FloatArray
    dt_s: float
    samples: FloatArray
    times_s: FloatArray
    headings: FloatArray
    speed_mps: FloatArray
    accel_mps2: FloatArray
    iterations: int
    evaluations: int
    cost_seed: float
    cost: float
    reallocation: float
    rejected: bool = False


def resample_polyline(points: FloatArray, fractions: FloatArray) -> FloatArray:
    """Points at the given arc-length ``fractions`` (in [0, 1]) of a polyline (K, 2)."""
    pts = np.asarray(points, float).reshape(-1, 2)
    if pts.shape[0] == 1:
        return np.repeat(pts, len(fractions), axis=0)
    seg = np.hypot(*np.diff(pts, axis=0).T)
    s = np.concatenate(([0.0], np.cumsum(seg)))
    if s[-1] <= 1e-12:
        return np.repeat(pts[:1], len(fractions), axis=0)
    t = np.asarray(fractions, float) * s[-1]
    return np.column_stack((np.interp(t, s, pts[:, 0]), np.interp(t, s, pts[:, 1])))


def _derivative_matrix(knots: FloatArray, degree: int, n: int) -> FloatArray:
    """(n - 1, n): control points of the derivative (per unit knot) of a spline with
    ``knots`` and ``degree``, as a linear map of its ``n`` control points."""
    d = np.zeros((n - 1, n))
    for i in range(n - 1):
        span = knots[i + degree + 1] - knots[i + 1]
        if span > 0:
            d[i, i + 1] = degree / span
            d[i, i] = -degree / span
    return d


class SplineOptimizer:
    """Precomputed bases and difference operators for one :class:`SplineParams`."""

    def __init__(self, params: SplineParams) -> None:
        p = params
        if p.degree < 1 or p.n_ctrl < 2 * p.degree + 1:
            raise ValueError(f"a degree-{p.degree} spline with fixed ends needs >= {2 * p.degree + 1} control points")
        if p.timing not in ("clamped", "released"):
            raise ValueError(f"timing must be clamped or released, got {p.timing!r}")
        if p.smoothness not in ("polygon", "timed"):
            raise ValueError(f"smoothness must be polygon or timed, got {p.smoothness!r}")
        if p.accept not in ("best", "success"):
            raise ValueError(f"accept must be best or success, got {p.accept!r}")
        self.params = p
        k, n = p.degree, p.n_ctrl
        spans = n - k
        self.spans = spans
        # open uniform (clamped) knots, in units of dt
        knots = np.concatenate((np.zeros(k), np.arange(spans + 1, dtype=float), np.full(k, float(spans))))
        self.knots = knots
        u = np.linspace(0.0, float(spans), p.n_samples)
        self.u = u
        spl = BSpline(knots, np.eye(n), k, extrapolate=False)
        self.basis = np.nan_to_num(spl(u))  # (S, N)
        self.basis_d1 = np.nan_to_num(spl.derivative(1)(u))  # per unit u
        self.basis_d2 = np.nan_to_num(spl.derivative(2)(u)) if k >= 2 else np.zeros_like(self.basis)
        # velocity / acceleration / jerk control points (per unit u): D1 (n-1, n), D2 (n-2, n), D3 (n-3, n)
        if p.timing == "clamped":
            d1 = _derivative_matrix(knots, k, n)
            d2 = _derivative_matrix(knots[1:-1], k - 1, n - 1) @ d1 if k >= 2 else np.zeros((0, n))
            d3 = _derivative_matrix(knots[2:-2], k - 2, n - 2) @ d2 if k >= 3 else np.zeros((0, n))
            # Greville abscissae: a straight control polygon at these fractions is traversed at constant speed
            grev = np.array([knots[i + 1 : i + k + 1].mean() for i in range(n)]) / spans
        else:
            d1 = np.diff(np.eye(n), axis=0)
            d2 = np.diff(np.eye(n), n=2, axis=0)
            d3 = np.diff(np.eye(n), n=3, axis=0)
            grev = np.linspace(0.0, 1.0, n)
        self.seed_fractions = grev
        free = np.arange(k, n - k)
        self.free = free
        fixed_cols = np.ones(n, bool)
        fixed_cols[free] = False
        self.fixed_cols = fixed_cols

        def window(d: FloatArray) -> FloatArray:
            rows = np.flatnonzero(np.abs(d[:, free]).sum(axis=1) > 0) if d.shape[0] else np.zeros(0, int)
            return d[rows]

        self.d1, self.d2, self.d3 = d1, d2, d3
        self.w1, self.w2, self.w3 = window(d1), window(d2), window(d3)
        self.smooth_q = self.w3.T @ self.w3  # (n, n)
        # what every optimisation's pre-assembled cost (_Problem) reuses
        self._q_ff = self.smooth_q[np.ix_(free, free)]
        self._q_f = self.smooth_q[free]
        self._eye_f = np.eye(len(free))
        self._w12 = np.vstack((self.w1, self.w2))
        k_free = self._w12[:, free]
        self._k_rows = [[(int(j), float(k_free[i, j])) for j in np.flatnonzero(k_free[i])] for i in range(len(k_free))]
        self._k_order = [1] * len(self.w1) + [2] * len(self.w2)  # 1 / dt^order scales the row

    # ------------------------------------------------------------------ seeds

    def seed(self, path_xy: FloatArray) -> FloatArray:
        """Seed control points (N, 2) along a front-end path (K, 2): at the Greville
        fractions of its arc length (``timing="clamped"``) or equal arc length (released)."""
        return resample_polyline(path_xy, self.seed_fractions)

    def guidance(self, path_xy: FloatArray) -> FloatArray:
        """Reference points g_i (N, 2): the guidance path at equal arc length (released)."""
        return resample_polyline(path_xy, np.linspace(0.0, 1.0, self.params.n_ctrl))

    def spacing(self, ctrl: FloatArray) -> float:
        """The representative control-point spacing d_j (m): the mean interior spacing
        (``clamped``: one span, the end spans excluded) or the mean spacing (released)."""
        gaps = np.hypot(*np.diff(ctrl, axis=0).T)
        if self.params.timing == "clamped":
            k = self.params.degree
            gaps = gaps[k - 1 : len(gaps) - k + 1]
        return float(gaps.mean()) if gaps.size else 0.0

    # ------------------------------------------------------------------ cost

    def problem(self, ctrl: FloatArray, guide: FloatArray, grid: OccupancyGrid, dt: float) -> _Problem:
        """The cost of the inner control points for fixed ends ``ctrl`` (N, 2), reference
        points ``guide`` (N, 2), ``grid`` and knot spacing ``dt`` (s), set up for repeated
        evaluation (see :class:`_Problem`)."""
        return _Problem(self, np.asarray(ctrl, float), np.asarray(guide, float), grid, float(dt))

    def cost(
        self,
        x: FloatArray,
        ctrl: FloatArray,
        guide: FloatArray,
        grid: OccupancyGrid,
        dt: float,
        gradient: bool = True,
    ) -> tuple[float, FloatArray | None]:
        """The weighted cost of the inner control points ``x`` (flat, 2 F) with the fixed
        ones of ``ctrl`` (N, 2), and its gradient (2 F,): the direct definition, term by
        term, on the whole control polygon (the optimiser uses the equal, faster
        :meth:`problem`)."""
        p = self.params
        P = np.asarray(ctrl, float).copy()
        free = self.free
        P[free] = np.asarray(x, float).reshape(-1, 2)
        X = P[free]
        dist, dgrad = grid.clearance_gradient(X, gradient=gradient)
        gap = np.maximum(0.0, p.d_thr_m - dist)
        e = X - guide[free]
        inv = 1.0 / dt
        js = inv**3 if p.smoothness == "timed" else 1.0
        J = (self.w3 @ P) * js
        V = (self.w1 @ P) * inv
        A = (self.w2 @ P) * (inv * inv)
        hv = np.maximum(0.0, (V * V).sum(axis=1) - p.v_max_mps**2)
        ha = np.maximum(0.0, (A * A).sum(axis=1) - p.a_max_mps2**2)
        f = (
            p.w_c * float(gap @ gap)
            + p.w_g * float((e * e).sum())
            + p.w_s * float((J * J).sum())
            + p.w_d * float(hv @ hv + ha @ ha)
        )
        if not gradient:
            return f, None
        assert dgrad is not None
        G = (2.0 * p.w_s * js) * (self.w3.T @ J)
        G += self.w1.T @ ((4.0 * p.w_d * inv) * hv[:, None] * V)
        G += self.w2.T @ ((4.0 * p.w_d * inv * inv) * ha[:, None] * A)
        g = G[free]
        g += (-2.0 * p.w_c) * gap[:, None] * dgrad
        g += (2.0 * p.w_g) * e
        return f, g.ravel()

    # ------------------------------------------------------------------ optimise

    def optimize(self, ctrl: FloatArray, guide: FloatArray, grid: OccupancyGrid, dt: float) -> SplineResult:
        """Optimise the inner control points of ``ctrl`` (N, 2) toward the reference points
        ``guide`` (N, 2) on ``grid`` with knot spacing ``dt`` (s)."""
        p = self.params
        ctrl = np.asarray(ctrl, float).copy()
        hs = grid.half_size_m
        x0 = np.clip(ctrl[self.free].ravel(), -hs, hs)
        prob = self.problem(ctrl, guide, grid, dt)
        f0, _ = prob(x0)
        iterations = evaluations = 0
        best_f = f0
        if math.isfinite(f0):
            # scipy's L-BFGS-B (minimize(method="L-BFGS-B") with the same defaults, less set-up)
            xr, fr, d = fmin_l_bfgs_b(
                prob, x0, bounds=[(-hs, hs)] * x0.size, maxiter=p.max_iter, factr=p.ftol / np.finfo(float).eps
            )
            iterations, evaluations = int(d["nit"]), int(d["funcalls"])
            fr = float(fr)
            ok = np.all(np.isfinite(xr)) and math.isfinite(fr)
            if ok and (d["warnflag"] == 0 if p.accept == "success" else fr <= f0):
                cand = ctrl.copy()
                cand[self.free] = np.asarray(xr).reshape(-1, 2)
                rejected = False
                if p.collision_check:
                    # the optimised curve may not come closer to an obstacle than the robot's
                    # radius where the seed's curve did not
                    c_opt = float(grid.clearance(self.basis @ cand).min())
                    if c_opt < p.clearance_m and c_opt < float(grid.clearance(self.basis @ ctrl).min()):
                        rejected = True
                if not rejected:
                    ctrl, best_f = cand, fr
                else:
                    return self.evaluate(ctrl, dt, iterations, evaluations, f0, f0, rejected=True)
        return self.evaluate(ctrl, dt, iterations, evaluations, f0, best_f)

    def evaluate(
        self,
        ctrl: FloatArray,
        dt: float,
        iterations: int = 0,
        evaluations: int = 0,
        cost_seed: float = float("nan"),
        cost: float = float("nan"),
        rejected: bool = False,
    ) -> SplineResult:
        """Samples, headings, speed and acceleration of the spline ``ctrl`` with spacing
        ``dt``; with ``time_reallocation`` the spacing is first stretched to the limits."""
        p = self.params
        pos = self.basis @ ctrl
        d1 = self.basis_d1 @ ctrl
        d2 = self.basis_d2 @ ctrl
        speed_u = np.hypot(d1[:, 0], d1[:, 1])
        acc_u = np.hypot(d2[:, 0], d2[:, 1])
        factor = 1.0
        if p.time_reallocation:
            ratio_v = float(speed_u.max()) / dt / p.v_max_mps
            ratio_a = math.sqrt(float(acc_u.max()) / (dt * dt) / p.a_max_mps2)
            factor = max(1.0, ratio_v, ratio_a)
        dt = dt * factor
        heading = np.arctan2(d1[:, 1], d1[:, 0])
        moving = speed_u > 1e-9
        if not moving.all():
            # hold the last defined tangent over standstill (and the first one before it)
            idx = np.where(moving, np.arange(len(moving)), 0)
            np.maximum.accumulate(idx, out=idx)
            if moving.any():
                first = int(np.argmax(moving))
                idx[: first + 1] = first
                heading = heading[idx]
            else:
                heading = np.zeros_like(heading)
        return SplineResult(
            control_points=ctrl,
            dt_s=float(dt),
            samples=pos,
            times_s=self.u * dt,
            headings=heading,
            speed_mps=speed_u / dt,
            accel_mps2=acc_u / (dt * dt),
            iterations=iterations,
            evaluations=evaluations,
            cost_seed=float(cost_seed),
            cost=float(cost),
            reallocation=float(factor),
            rejected=rejected,
        )


class _Problem:
    """One optimisation's cost in the inner points X (F, 2), terms pre-assembled:

    * guidance + smoothness: ``tr(X^T H X) + 2 tr(X^T B) + c`` with
      ``H = s Q_ff + w_g I`` and ``B = s Q_fc P_fixed - w_g G``, Q the jerk Gram matrix
      ``D3^T D3`` over the jerk rows that touch X, ``s = w_s / dt^6`` (``timed``) or ``w_s``
      (``polygon``);
    * feasibility: ``Y = K X + k``, the velocity (1 / dt) and acceleration (1 / dt^2) rows
      that touch X, each paying ``w_d max(0, |y|^2 - limit^2)^2``;
    * collision: ``w_c max(0, d_thr - D(X_i))^2`` with the bilinear distance D inside the
      window (the box bounds keep X there).

    Evaluated in plain Python floats: for 4 points and 11 feasibility rows that is 3x faster
    than the same arithmetic as small numpy calls. :meth:`SplineOptimizer.cost` is the direct
    numpy definition it is tested against.
    """

    __slots__ = ("B", "H", "c", "dthr", "e", "h", "inv", "k", "krows", "lim2", "n", "wc", "wd")

    def __init__(
        self, opt: SplineOptimizer, ctrl: FloatArray, guide: FloatArray, grid: OccupancyGrid, dt: float
    ) -> None:
        p = opt.params
        free = opt.free
        Pc = ctrl.copy()
        Pc[free] = 0.0
        inv = 1.0 / dt
        s6 = p.w_s * inv**6 if p.smoothness == "timed" else p.w_s
        G = guide[free]
        qp = opt._q_f @ Pc  # (F, 2)
        self.H: list[list[float]] = (s6 * opt._q_ff + p.w_g * opt._eye_f).tolist()
        self.B: list[list[float]] = (s6 * qp - p.w_g * G).tolist()
        # Pc^T Q Pc over the fixed rows only (Pc is zero on the free ones)
        fixed = opt.fixed_cols
        self.c = s6 * float((Pc[fixed] * (opt.smooth_q[fixed] @ Pc)).sum()) + p.w_g * float((G * G).sum())
        scale = (inv, inv * inv)
        self.krows = [[(j, v * scale[o - 1]) for j, v in row] for row, o in zip(opt._k_rows, opt._k_order, strict=True)]
        k = opt._w12 @ Pc
        self.k: list[list[float]] = [
            [a * scale[o - 1], b * scale[o - 1]] for (a, b), o in zip(k.tolist(), opt._k_order, strict=True)
        ]
        self.lim2 = [p.v_max_mps**2 if o == 1 else p.a_max_mps2**2 for o in opt._k_order]
        self.wd, self.wc, self.dthr = p.w_d, p.w_c, p.d_thr_m
        # a zero-copy float view: a few hundred look-ups per optimisation do not pay for tolist()
        self.e = np.ascontiguousarray(grid.distance_m, dtype=np.float64).ravel().data
        self.n = grid.size
        self.inv = 1.0 / grid.resolution_m
        self.h = float(grid.half_cells)

    def __call__(self, x: FloatArray) -> tuple[float, FloatArray]:
        xs = x.tolist()
        X = xs[0::2]
        Y = xs[1::2]
        F = len(X)
        gx = [0.0] * F
        gy = [0.0] * F
        f = self.c
        for i in range(F):
            Hi = self.H[i]
            tx = ty = 0.0
            for j in range(F):
                hij = Hi[j]
                tx += hij * X[j]
                ty += hij * Y[j]
            bx, by = self.B[i]
            f += X[i] * (tx + 2.0 * bx) + Y[i] * (ty + 2.0 * by)
            gx[i] = 2.0 * (tx + bx)
            gy[i] = 2.0 * (ty + by)
        wd = self.wd
        for row, (yx, yy), lim in zip(self.krows, self.k, self.lim2, strict=True):
            for j, kj in row:
                yx += kj * X[j]
                yy += kj * Y[j]
            hv = yx * yx + yy * yy - lim
            if hv > 0.0:
                f += wd * hv * hv
                s = 4.0 * wd * hv
                for j, kj in row:
                    gx[j] += s * kj * yx
                    gy[j] += s * kj * yy
        e, n, inv, hc = self.e, self.n, self.inv, self.h
        dthr, wc = self.dthr, self.wc
        for i in range(F):
            cf = X[i] * inv + hc
            rf = Y[i] * inv + hc
            c0 = min(int(cf), n - 2)
            r0 = min(int(rf), n - 2)
            wx = cf - c0
            wy = rf - r0
            idx = r0 * n + c0
            v00 = e[idx]
            v10 = e[idx + n]
            d01 = e[idx + 1] - v00
            d23 = e[idx + n + 1] - v10
            top = v00 + wx * d01
            bottom = v10 + wx * d23
            gap = dthr - (top + wy * (bottom - top))
            if gap > 0.0:
                f += wc * gap * gap
                s = -2.0 * wc * inv * gap
                gx[i] += s * ((1.0 - wy) * d01 + wy * d23)
                gy[i] += s * (bottom - top)
        g = np.empty(2 * F)
        g[0::2] = gx
        g[1::2] = gy
        return f, g
