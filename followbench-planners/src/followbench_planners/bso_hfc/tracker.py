"""MPC tracker of BSO-HFC: a condensed linear-time-varying QP solved by OSQP.

Released (MedlarTea/follow-bench ``socialRPF/BSO_HFC_planner/mpc_tracker.py``, parameters
``bso_hfc_params.yaml``):

* state (x, y, yaw, v, w) in the robot frame at the plan time (the robot at the origin with its
  measured v, w), input the accelerations (a_v, a_w); one step of ``dt`` (0.1 s):
  ``v' = v + a_v dt``, ``w' = w + a_w dt``, ``x' = x + v' dt cos(yaw)``, ``y' = y + v' dt
  sin(yaw)``, ``yaw' = yaw + w' dt``, linearised about the reference;
* the reference is the spline resampled at ``dt`` over the ``horizon`` (20 steps; held at its
  end beyond it): positions, tangent headings, speeds and turn rates from its differences,
  accelerations from theirs;
* cost ``sum q_pos |p - p_ref|^2 + q_yaw (yaw - yaw_ref)^2 + q_v (v - v_ref)^2 + q_w (w -
  w_ref)^2`` (terminal weights at the last step) ``+ sum r . (u - u_ref)^2 + sum rd . (u_k -
  u_{k-1})^2`` with the previous command's input before the first; weights 20 / 12 / 2 / 2,
  terminal 28 / 16 / 0.8 / 1.0, r (0.14, 0.12), rd (0.03, 0.02);
* inputs boxed by the robot's acceleration limits; OSQP with ``max_iter`` 60, eps 1e-4, no
  polishing, warm start from the previous solution shifted by one step;
* the command is the first predicted (v, w), clipped to the limits, with v >= 0 (no reverse).

Differences (``released`` value in brackets):

* the QP is set up **once**: the input space is condensed with constant velocity maps (v and w
  are linear in the inputs without linearisation error) and only the position rows change
  with the reference, so each call updates P's values, q, l and u in place (the release
  built the dense QP in Python loops and a new OSQP solver every call);
* ``velocity_constraints`` [false]: the predicted v and w are kept within the robot's limits
  (no reverse: v >= 0) inside the QP; the release only clipped the command afterwards;
* ``linearisation="rollout"`` [``"reference"``]: the position rows are linearised about the
  robot's predicted motion (the previous solution shifted by a step, from the measured state),
  as in real-time-iteration MPC; the release linearised about the reference itself, which is
  wrong wherever the reference heads away from the robot's heading (a reference behind the
  robot made driving forward look like approaching it);
* ``accept_max_iter`` [false]: a solve that stops at ``max_iter`` still gives its iterate
  (clipped to the input box); the release then fell back to the reference's own
  accelerations, open loop.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import osqp
from scipy import sparse

from followbench.types import FloatArray

__all__ = ["MPCTracker", "TrackerParams", "TrackerResult", "reference_from_samples"]

_OK = {osqp.SolverStatus.OSQP_SOLVED, osqp.SolverStatus.OSQP_SOLVED_INACCURATE}


@dataclass(frozen=True, slots=True, kw_only=True)
class TrackerParams:
    """Tracker parameters (SI units; released ``bso_hfc_params.yaml`` ``mpc``)."""

    horizon: int = 20
    dt_s: float = 0.1
    max_iter: int = 60
    eps: float = 1e-4
    warm_start: bool = True
    allow_reverse: bool = False
    q_pos: float = 20.0
    q_yaw: float = 12.0
    q_v: float = 2.0
    q_w: float = 2.0
    qf_pos: float = 28.0
    qf_yaw: float = 16.0
    qf_v: float = 0.8
    qf_w: float = 1.0
    r_acc: tuple[float, float] = (0.14, 0.12)
    rd_acc: tuple[float, float] = (0.03, 0.02)
    v_min_mps: float = -2.0
    v_max_mps: float = 2.0
    w_max_radps: float = math.pi
    a_max_mps2: float = 2.0
    alpha_max_radps2: float = math.pi
    velocity_constraints: bool = True
    accept_max_iter: bool = True
    linearisation: str = "rollout"


@dataclass(frozen=True, slots=True)
class TrackerResult:
    """The command (v, w), the predicted positions (N + 1, 2) in the robot frame, OSQP's
    iterations and status value, and whether its solution was used."""

    v: float
    w: float
    predicted: FloatArray
    iterations: int
    status: int
    solved: bool


def reference_from_samples(
    samples: FloatArray, headings: FloatArray, times_s: FloatArray, horizon: int, dt_s: float
) -> tuple[FloatArray, FloatArray]:
    """Reference states (N + 1, 5) = (x, y, yaw, v, w) and inputs (N, 2) = (a_v, a_w) at
    ``dt_s`` steps from a time-stamped path (released ``_build_reference``): positions and
    (unwrapped) headings interpolated in time and held at the end, speed and turn rate from
    forward differences, accelerations from theirs. The speed is negative where the path runs
    against its heading (a reversing reference; the release's paths never did)."""
    pts = np.asarray(samples, float).reshape(-1, 2)
    t = np.asarray(times_s, float).reshape(-1) - float(times_s[0])
    yaw_s = np.unwrap(np.asarray(headings, float).reshape(-1))
    if pts.shape[0] == 1 or t[-1] <= 1e-9:
        pts = np.repeat(pts[:1], 2, axis=0)
        yaw_s = np.repeat(yaw_s[:1], 2)
        t = np.array([0.0, dt_s])
    tk = dt_s * np.arange(horizon + 2)
    x = np.interp(tk, t, pts[:, 0])
    y = np.interp(tk, t, pts[:, 1])
    yaw = np.interp(tk, t, yaw_s)
    dx, dy = np.diff(x), np.diff(y)
    # signed: negative where the path runs against its heading (a reversing reference)
    speed = np.copysign(np.hypot(dx, dy), dx * np.cos(yaw[:-1]) + dy * np.sin(yaw[:-1]) + 0.0) / dt_s  # (N + 1,)
    w = np.diff(yaw) / dt_s
    states = np.column_stack((x[:-1], y[:-1], yaw[:-1], speed, w))
    inputs = np.column_stack((np.diff(speed), np.diff(w))) / dt_s  # (N, 2)
    return states, inputs


class MPCTracker:
    """The tracking MPC, its OSQP problem set up once at construction."""

    def __init__(self, params: TrackerParams) -> None:
        self.params = p = params
        N, dt = p.horizon, p.dt_s
        if N < 2:
            raise ValueError(f"tracker horizon must be >= 2, got {N}")
        if p.linearisation not in ("rollout", "reference"):
            raise ValueError(f"linearisation must be rollout or reference, got {p.linearisation!r}")
        nu = 2 * N
        self.N, self.nu = N, nu
        # v_k = v0 + dt sum_{j<k} a_v,j ; w_k likewise with a_w (k = 0 .. N)
        low = np.tril(np.ones((N + 1, N)), -1) * dt  # (N+1, N)
        Lv = np.zeros((N + 1, nu))
        Lw = np.zeros((N + 1, nu))
        Lv[:, 0::2] = low
        Lw[:, 1::2] = low
        # yaw_k = yaw0 + k dt w0 + dt sum_{j=1..k} (Lw_j U)
        Ly = np.zeros((N + 1, nu))
        Ly[1:] = dt * np.cumsum(Lw[1:], axis=0)
        self.Lv, self.Lw, self.Ly = Lv, Lw, Ly
        # constant part of P: input effort and input smoothness
        r = np.tile(np.asarray(p.r_acc, float), N)
        rd = np.tile(np.asarray(p.rd_acc, float), N)
        D = np.eye(nu) - np.eye(nu, k=-2)
        self.r, self.rd, self.D = r, rd, D
        self.P_const = 2.0 * (np.diag(r) + D.T @ (rd[:, None] * D))
        # state weights per predicted step k = 1..N (terminal at N)
        wpos = np.full(N, p.q_pos)
        wpos[-1] = p.qf_pos
        wyaw = np.full(N, p.q_yaw)
        wyaw[-1] = p.qf_yaw
        wv = np.full(N, p.q_v)
        wv[-1] = p.qf_v
        ww = np.full(N, p.q_w)
        ww[-1] = p.qf_w
        self.w_rows = np.concatenate((wpos, wpos, wyaw, wv, ww))
        self.M_const = np.vstack((Ly[1:], Lv[1:], Lw[1:]))  # rows of yaw, v, w (3N, nu)
        # P's upper triangle in CSC order (column by column)
        cols, rows = np.meshgrid(np.arange(nu), np.arange(nu))
        mask = rows <= cols
        order = np.lexsort((rows[mask], cols[mask]))
        self._iu = (rows[mask][order], cols[mask][order])
        P0 = sparse.csc_matrix((np.ones(len(order)), (self._iu[0], self._iu[1])), shape=(nu, nu))
        # constraints: the input box, then v_k and w_k for k = 1..N
        A = sparse.vstack((sparse.eye(nu), sparse.csc_matrix(Lv[1:]), sparse.csc_matrix(Lw[1:]))).tocsc()
        self.m = A.shape[0]
        self._box_l = np.tile([-p.a_max_mps2, -p.alpha_max_radps2], N)
        self._box_u = -self._box_l
        self.v_lo = 0.0 if not p.allow_reverse else p.v_min_mps
        self.solver = osqp.OSQP()
        self.solver.setup(
            P=P0,
            q=np.zeros(nu),
            A=A,
            l=np.full(self.m, -1e30),
            u=np.full(self.m, 1e30),
            verbose=False,
            warm_starting=p.warm_start,
            polishing=False,
            max_iter=p.max_iter,
            eps_abs=p.eps,
            eps_rel=p.eps,
        )
        self.reset()

    def reset(self) -> None:
        """Forget the previous input and solution (the release resets on a mode change)."""
        self.prev_input = np.zeros(2)
        self.prev_solution: FloatArray | None = None

    # ------------------------------------------------------------------ one call

    def track(
        self,
        samples: FloatArray,
        headings: FloatArray,
        times_s: FloatArray,
        v0: float,
        w0: float,
        reverse: bool = False,
    ) -> TrackerResult:
        """Track a time-stamped path (robot frame, starting at the robot) from the measured
        speed ``v0`` (m/s) and turn rate ``w0`` (rad/s); ``reverse`` allows v < 0 for this
        call (giving way)."""
        p = self.params
        v_lo = p.v_min_mps if reverse else self.v_lo
        N, dt = self.N, p.dt_s
        xr, ur = reference_from_samples(samples, headings, times_s, N, dt)
        # the robot's yaw (0) aligned with the reference's first heading (released _align_angle)
        yaw0 = xr[0, 2] + ((0.0 - xr[0, 2] + math.pi) % (2.0 * math.pi) - math.pi)
        k = np.arange(N + 1)
        yaw_c = yaw0 + k * dt * w0  # constant part of yaw_k
        shifted = (
            np.concatenate((self.prev_solution[2:], self.prev_solution[-2:]))
            if self.prev_solution is not None
            else None
        )
        if p.linearisation == "rollout":
            # about the predicted motion: the previous solution shifted (else constant v, w) from the robot
            a = (shifted if shifted is not None else np.zeros(self.nu)).reshape(-1, 2)
            vbar = v0 + dt * np.cumsum(a[:, 0])  # v_1 .. v_N
            wbar = w0 + dt * np.cumsum(a[:, 1])
            psi = np.concatenate(([yaw0], yaw0 + dt * np.cumsum(wbar[:-1])))  # yaw_0 .. yaw_{N-1}
            vnext = vbar
        else:  # released: about the reference
            psi = xr[:N, 2]
            vnext = xr[:N, 3] + ur[:, 0] * dt
        c, s = np.cos(psi), np.sin(psi)
        # p_{k+1} = p_k + dt cos(psi_k) v_{k+1} - dt v'_k sin(psi_k) (yaw_k - psi_k)   (and y)
        Vn = self.Lv[1:]  # v_{j+1}, j = 0..N-1
        Yj = self.Ly[:N]
        ax = dt * c[:, None] * Vn - (dt * vnext * s)[:, None] * Yj
        ay = dt * s[:, None] * Vn + (dt * vnext * c)[:, None] * Yj
        bx = dt * c * v0 - dt * vnext * s * (yaw_c[:N] - psi)
        by = dt * s * v0 + dt * vnext * c * (yaw_c[:N] - psi)
        Mx = np.cumsum(ax, axis=0)
        My = np.cumsum(ay, axis=0)
        px = np.cumsum(bx)
        py = np.cumsum(by)
        M = np.vstack((Mx, My, self.M_const))  # (5N, nu)
        offset = np.concatenate((px, py, yaw_c[1:], np.full(N, v0), np.full(N, w0)))
        target = np.concatenate((xr[1:, 0], xr[1:, 1], xr[1:, 2], xr[1:, 3], xr[1:, 4]))
        b = target - offset
        Mw = M * self.w_rows[:, None]
        P = 2.0 * (M.T @ Mw) + self.P_const
        u_ref = ur.ravel()
        prev = np.zeros(self.nu)
        prev[:2] = self.prev_input
        q = -2.0 * (Mw.T @ b) - 2.0 * self.r * u_ref - 2.0 * self.D.T @ (self.rd * prev)
        l = np.empty(self.m)
        u = np.empty(self.m)
        nu = self.nu
        l[:nu], u[:nu] = self._box_l, self._box_u
        if p.velocity_constraints:
            # v_k, w_k within the limits, relaxed to what the acceleration limits can reach from v0, w0
            reach_v = p.a_max_mps2 * dt * k[1:]
            reach_w = p.alpha_max_radps2 * dt * k[1:]
            l[nu : nu + N] = np.minimum(v_lo, v0 + reach_v) - v0
            u[nu : nu + N] = np.maximum(p.v_max_mps, v0 - reach_v) - v0
            l[nu + N :] = np.minimum(-p.w_max_radps, w0 + reach_w) - w0
            u[nu + N :] = np.maximum(p.w_max_radps, w0 - reach_w) - w0
        else:
            l[nu:] = -1e30
            u[nu:] = 1e30
        self.solver.update(Px=P[self._iu], q=q, l=l, u=u)
        if p.warm_start:
            self.solver.warm_start(x=shifted if shifted is not None else np.clip(u_ref, self._box_l, self._box_u))
        res = self.solver.solve(raise_error=False)
        status = int(res.info.status_val)
        x = res.x
        usable = x is not None and np.all(np.isfinite(x))
        solved = usable and (status in _OK or (p.accept_max_iter and status == osqp.SolverStatus.OSQP_MAX_ITER_REACHED))
        if solved:
            U = np.clip(np.asarray(x, float), self._box_l, self._box_u)
            self.prev_solution = U.copy()
        else:
            U = np.clip(u_ref, self._box_l, self._box_u)  # released: the reference's own inputs
        self.prev_input = U[:2].copy()
        v_cmd = min(max(v0 + U[0] * dt, v_lo), p.v_max_mps)
        w_cmd = min(max(w0 + U[1] * dt, -p.w_max_radps), p.w_max_radps)
        return TrackerResult(
            v=float(v_cmd),
            w=float(w_cmd),
            predicted=self.rollout(v0, w0, U, v_lo),
            iterations=int(res.info.iter),
            status=status,
            solved=bool(solved),
        )

    def rollout(self, v0: float, w0: float, U: FloatArray, v_lo: float | None = None) -> FloatArray:
        """Nonlinear rollout (N + 1, 2) of an input sequence from the origin (released)."""
        p = self.params
        dt = p.dt_s
        a = U.reshape(-1, 2)
        v = np.clip(v0 + dt * np.cumsum(a[:, 0]), self.v_lo if v_lo is None else v_lo, p.v_max_mps)
        w = np.clip(w0 + dt * np.cumsum(a[:, 1]), -p.w_max_radps, p.w_max_radps)
        yaw = dt * np.cumsum(w)
        yaw_prev = np.concatenate(([0.0], yaw[:-1]))
        x = np.concatenate(([0.0], np.cumsum(v * dt * np.cos(yaw_prev))))
        y = np.concatenate(([0.0], np.cumsum(v * dt * np.sin(yaw_prev))))
        return np.column_stack((x, y))
