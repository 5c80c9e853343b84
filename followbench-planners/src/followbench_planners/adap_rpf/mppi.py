"""Prediction-aware MPPI for a differential-drive robot, every rollout and cost one batched
torch computation (CPU, float32).

The released Adap-RPF controller (MedlarTea/follow-bench,
``socialRPF/Adap_RPF/mppi_local_control.py``) drives ``pytorch_mppi.MPPI`` (Williams et al.
2017, information-theoretic MPPI) with a unicycle model and a per-step running cost. This
module is the same algorithm, step for step:

1. shift the nominal control sequence ``U`` (T, 2) one step, the new last control zero
   (``pytorch_mppi``: ``shift_nominal_trajectory`` before sampling, ``u_init = 0``);
2. sample K perturbations ``eps ~ N(0, diag(noise_var))`` and clamp ``U + eps`` to the control
   box ``[u_min, u_max]``; the clamped difference is the noise that is scored and averaged;
3. roll the samples out: ``theta' = theta + w dt``, ``x' = x + v cos(theta) dt`` (the heading
   *before* the step, as released), all T steps at once with cumulative sums;
4. running cost of each step (the state after it, step ``t`` against the goal path's point
   ``t``): ``w_goal |p - g_t|^2 + w_obstacle sum relu(safe^2 - d^2) + w_control |u|``, plus
   the perturbation cost ``lambda sum_t U_t . eps_t / var``;
5. weights ``omega = softmax(-(c - min c) / lambda)``; ``U += sum_k omega_k eps_k``; the
   command is ``U[0]``.

What differs from the released cost is selectable (:class:`MPPIConfig`, defaults = ours):

* ``surface_distance``: people's encroachment cost on the clearance between the robot's
  circumcircle and the person's disk (ours) instead of the centre distance (released: with
  ``safe_dist`` 0.8 m the cost only starts 5 cm before a 0.445 m robot touches a 0.3 m person);
* ``static_obstacles``: the scan's obstacle points enter the same encroachment cost (the
  released MPPI sees only the predicted humans, so it drives through walls and boxes);
* ``collision_cost``: a large cost per step and per contact (robot circumcircle overlapping a
  person, the target, or an obstacle point), so that colliding samples get no weight
  (released: none, the soft encroachment is all);
* ``accel_max``: rollouts start from the executed velocity and reach each sampled command
  within the acceleration limits (released: the command is executed at once, which the robot
  cannot do).

Randomness comes from a ``torch.Generator`` the caller seeds (``pytorch_mppi`` draws from torch's
global generator), so that a planner is deterministic given its seed.

Why not ``pytorch_mppi`` itself: it draws its noise from the global generator, calls the
dynamics and the cost once per horizon step in Python (20 x ~30 small-tensor operations),
and brings ``arm-pytorch-utilities``; the whole algorithm is the ~40 batched lines below, which
benchmarks/bench_adap_rpf.py times against it on the same problem.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch

from followbench.types import FloatArray

__all__ = ["BatchedMPPI", "MPPIConfig", "MPPIProblem", "MPPIResult"]

_F32 = torch.float32


@dataclass(frozen=True, slots=True, kw_only=True)
class MPPIConfig:
    """MPPI settings. Defaults: the released ``mppi_default_config`` and ``mppi_settings``
    (``socialRPF/Adap_RPF/mppi_local_control.py``) with our fixes on (see the module doc).

    ``noise_var`` is the diagonal of ``noise_sigma``, a covariance as in ``pytorch_mppi``
    (standard deviations 1.41 m/s and 0.89 rad/s). ``accel_max`` (m/s^2, rad/s^2) limits the
    rollouts' velocity changes; ``None`` executes the sampled command at once (released).
    """

    samples: int = 500
    horizon: int = 20
    dt_s: float = 0.1
    noise_var: tuple[float, float] = (2.0, 0.8)
    u_min: tuple[float, float] = (0.0, -0.5 * math.pi)
    u_max: tuple[float, float] = (2.0, 0.5 * math.pi)
    accel_max: tuple[float, float] | None = (2.0, math.pi)
    robot_radius_m: float = 0.445
    safe_dist_m: float = 0.8
    w_goal: float = 0.5
    w_obstacle: float = 1.5
    w_control: float = 0.05
    surface_distance: bool = True
    static_obstacles: bool = True
    collision_cost: float = 100.0
    #: clearance kept from the target (m) beyond robot circumradius + its radius (collision term only)
    target_clearance_m: float = 0.2


@dataclass(frozen=True, slots=True, kw_only=True)
class MPPIProblem:
    """One call's inputs, world frame, SI units.

    ``goal_path`` (G, 2): rollout step ``t`` (the state after ``t + 1`` steps) is scored
    against ``goal_path[min(t, G - 1)]``. ``people`` (N, >= T, 2): the humans' predicted
    positions at steps 1..T, ``people_radii`` (N,). ``target`` (>= T, 2): the target's
    predicted positions (a collision term only). ``points`` (M, 2): static obstacle points.
    ``velocity``: the executed (v, w), where accel-limited rollouts start. ``lambda_``: the
    temperature.
    """

    pose: tuple[float, float, float]
    goal_path: FloatArray
    velocity: tuple[float, float] = (0.0, 0.0)
    people: FloatArray | None = None
    people_radii: FloatArray | None = None
    target: FloatArray | None = None
    target_radius: float = 0.3
    points: FloatArray | None = None
    lambda_: float = 1.0
    #: lowest speed for this call (m/s), e.g. reversing while giving way; ``None``: ``config.u_min``
    v_min: float | None = None


@dataclass(frozen=True, slots=True, kw_only=True)
class MPPIResult:
    """The command (m/s, rad/s), the weighted mean rollout ``path`` (T + 1, 2) from the
    current position, the updated nominal controls (T, 2) and the cost statistics over the
    K samples: min / mean / max total cost, the weighted mean cost, the effective sample size
    1 / sum(omega^2), and the fraction of samples without any contact."""

    v: float
    w: float
    path: FloatArray
    controls: FloatArray
    cost_min: float
    cost_mean: float
    cost_max: float
    cost_weighted: float
    ess: float
    collision_free: float
    lambda_: float


class BatchedMPPI:
    """The MPPI controller state (the nominal control sequence) and its solver.

    ``generator`` supplies every random draw (the initial sequence, as ``pytorch_mppi``
    samples it from the noise, and the perturbations)."""

    def __init__(self, config: MPPIConfig, generator: torch.Generator) -> None:
        if config.samples < 1 or config.horizon < 1:
            raise ValueError(f"MPPI needs samples >= 1 and horizon >= 1, got {config.samples}, {config.horizon}")
        self.cfg = config
        self.gen = generator
        var = torch.tensor(config.noise_var, dtype=_F32)
        self._std = var.sqrt()
        self._inv_var = 1.0 / var
        self._lo = torch.tensor(config.u_min, dtype=_F32)
        self._hi = torch.tensor(config.u_max, dtype=_F32)
        self._dmax = (
            None if config.accel_max is None else torch.tensor(config.accel_max, dtype=_F32) * float(config.dt_s)
        )
        self._steps = torch.arange(config.horizon)
        self.U = self._noise(config.horizon)

    def _noise(self, *shape: int) -> torch.Tensor:
        return torch.randn(*shape, 2, generator=self.gen, dtype=_F32) * self._std

    def reset(self) -> None:
        """Forget the nominal sequence (a fresh noise sample, as ``pytorch_mppi.MPPI.reset``)."""
        self.U = self._noise(self.cfg.horizon)

    def rollout(self, controls: torch.Tensor, pose: tuple[float, float, float], velocity: tuple[float, float]):  # type: ignore[no-untyped-def]
        """Executed controls (K, T, 2) and positions relative to the start (K, T, 2) of
        commanded ``controls`` (K, T, 2) from ``pose`` with executed ``velocity``."""
        cfg = self.cfg
        dt = float(cfg.dt_s)
        if self._dmax is None:
            ex = controls
        else:
            # a sequential rate limit over T steps of (K, 2) rows: numpy on contiguous per-step planes has
            # a fifth of torch's per-call overhead here
            c = np.ascontiguousarray(controls.numpy().transpose(1, 0, 2))  # (T, K, 2)
            out = np.empty_like(c)
            cur = np.empty((c.shape[1], 2), dtype=c.dtype)
            cur[:] = np.asarray(velocity, dtype=c.dtype)
            lo_, hi_ = np.empty_like(cur), np.empty_like(cur)
            dmax = self._dmax.numpy()
            for t in range(c.shape[0]):
                np.subtract(cur, dmax, out=lo_)
                np.add(cur, dmax, out=hi_)
                np.maximum(c[t], lo_, out=lo_)
                np.minimum(lo_, hi_, out=out[t])
                cur = out[t]
            ex = torch.from_numpy(out).transpose(0, 1).contiguous()
        v, w = ex[..., 0], ex[..., 1]
        th_after = torch.cumsum(w, 1).mul_(dt).add_(float(pose[2]))
        th_before = th_after - w * dt
        step = v * dt
        dx = torch.cumsum(step * torch.cos(th_before), 1)
        dy = torch.cumsum(step * torch.sin(th_before), 1)
        pos = torch.stack((dx, dy), -1)
        return ex, pos

    def solve(self, prob: MPPIProblem) -> MPPIResult:
        cfg = self.cfg
        K, T = cfg.samples, cfg.horizon
        ox, oy = float(prob.pose[0]), float(prob.pose[1])
        origin = np.array([ox, oy])
        # 1. shift the nominal sequence (pytorch_mppi: before sampling; the new last control u_init = 0)
        U = torch.roll(self.U, -1, 0)
        U[-1] = 0.0
        # 2. perturb and clamp; the noise scored is what is left after clamping
        eps = self._noise(K, T)
        lo = self._lo
        if prob.v_min is not None:
            lo = torch.tensor((min(float(prob.v_min), float(cfg.u_max[0])), float(cfg.u_min[1])), dtype=_F32)
        pa = torch.clamp(U + eps, lo, self._hi)
        eps = pa - U
        # 3. rollouts (positions relative to the robot: float32 keeps mm precision)
        _, pos = self.rollout(pa, prob.pose, prob.velocity)
        px, py = pos[..., 0], pos[..., 1]
        # 4. running costs, (K, T)
        goal = np.asarray(prob.goal_path, float).reshape(-1, 2)
        gi = np.minimum(np.arange(T), goal.shape[0] - 1)
        g = torch.from_numpy((goal[gi] - origin).astype(np.float32))
        cost = (px - g[:, 0]).square_() + (py - g[:, 1]).square_()
        cost *= cfg.w_goal
        cost += cfg.w_control * torch.sqrt(pa[..., 0].square() + pa[..., 1].square())
        hits = torch.zeros((K, T), dtype=_F32)
        R = float(cfg.robot_radius_m)
        safe2 = float(cfg.safe_dist_m) ** 2
        # the rollouts' bounding box: people and points farther than their reach from it cost nothing
        box = torch.stack((px.min(), px.max(), py.min(), py.max())).tolist()
        if prob.people is not None and np.asarray(prob.people).shape[0]:
            ppl = np.asarray(prob.people, float)[:, :T]
            if ppl.shape[1] < T:  # pad with the last predicted position
                ppl = np.concatenate([ppl, np.repeat(ppl[:, -1:], T - ppl.shape[1], axis=1)], axis=1)
            ppl = ppl - origin
            radii = np.full(ppl.shape[0], 0.3) if prob.people_radii is None else np.asarray(prob.people_radii, float)
            contact_np = radii + R
            reach = contact_np + (float(cfg.safe_dist_m) if cfg.surface_distance else 0.0)
            if not cfg.surface_distance:
                reach = np.maximum(reach, float(cfg.safe_dist_m))
            ex = np.maximum(np.maximum(box[0] - ppl[..., 0], ppl[..., 0] - box[1]), 0.0)
            ey = np.maximum(np.maximum(box[2] - ppl[..., 1], ppl[..., 1] - box[3]), 0.0)
            near = (ex * ex + ey * ey).min(axis=1) < reach * reach
            if near.any():
                c = torch.from_numpy(ppl[near].transpose(1, 0, 2).astype(np.float32))  # (T, N, 2)
                contact = torch.from_numpy(contact_np[near].astype(np.float32))
                # squared distances (T, K, N) as |p|^2 + |c|^2 - 2 p.c: one batched matmul
                P = pos.transpose(0, 1).contiguous()  # (T, K, 2)
                d2 = torch.baddbmm((c * c).sum(-1)[:, None, :], P, c.transpose(1, 2), alpha=-2.0)
                d2.add_((P * P).sum(-1, keepdim=True)).clamp_(min=0.0)
                if cfg.surface_distance:
                    clear = d2.sqrt_().sub_(contact)
                    hits += (clear < 0).sum(-1).T
                    enc = torch.relu(safe2 - clear.clamp_(min=0.0).square_())
                else:
                    hits += (d2 < contact.square()).sum(-1).T
                    enc = torch.relu(safe2 - d2)
                cost += cfg.w_obstacle * enc.sum(-1).T
        n_points = 0
        if cfg.static_obstacles and prob.points is not None and np.asarray(prob.points).shape[0]:
            q = torch.from_numpy((np.asarray(prob.points, float) - origin).astype(np.float32))
            reach_pts = float(cfg.safe_dist_m) + R
            near = (
                (q[:, 0] >= box[0] - reach_pts)
                & (q[:, 0] <= box[1] + reach_pts)
                & (q[:, 1] >= box[2] - reach_pts)
                & (q[:, 1] <= box[3] + reach_pts)
            )
            q = q[near]
            n_points = int(q.shape[0])
            if n_points:
                s = pos.reshape(-1, 2)
                d2 = torch.addmm((q * q).sum(1)[None, :], s, q.T, beta=1.0, alpha=-2.0)
                d2min = d2.min(1).values.add_((s * s).sum(1)).clamp_(min=0.0)
                clear = d2min.sqrt_().sub_(R).reshape(K, T)
                hits += clear < 0
                cost += cfg.w_obstacle * torch.relu(safe2 - clear.clamp(min=0.0).square())
        if prob.target is not None:
            tp = np.asarray(prob.target, float).reshape(-1, 2)[:T]
            if tp.shape[0] < T:
                tp = np.concatenate([tp, np.repeat(tp[-1:], T - tp.shape[0], axis=0)])
            c = torch.from_numpy((tp - origin).astype(np.float32))
            d2 = (px - c[:, 0]).square_() + (py - c[:, 1]).square_()
            hits += d2 < (R + float(prob.target_radius) + float(cfg.target_clearance_m)) ** 2
        if cfg.collision_cost > 0.0:
            cost += float(cfg.collision_cost) * hits
        lam = float(prob.lambda_)
        total = cost.sum(1) + lam * (eps * (U * self._inv_var)).sum((1, 2))
        # 5. weights and update
        beta = total.min()
        wts = torch.exp((total - beta) / -lam)
        wts /= wts.sum()
        self.U = U + torch.einsum("k,ktn->tn", wts, eps)
        mean_path = torch.einsum("k,ktn->tn", wts, pos).double().numpy() + origin
        path = np.concatenate([origin[None, :], mean_path])
        u0 = self.U[0].tolist()
        return MPPIResult(
            v=float(u0[0]),
            w=float(u0[1]),
            path=path,
            controls=self.U.double().numpy(),
            cost_min=float(beta),
            cost_mean=float(total.mean()),
            cost_max=float(total.max()),
            cost_weighted=float((wts * total).sum()),
            ess=float(1.0 / (wts * wts).sum()),
            collision_free=float((hits.sum(1) == 0).to(_F32).mean()),
            lambda_=lam,
        )
