"""An RDA-style MPC solver (Han et al., "RDA: An Accelerated Collision Free Motion Planner
for Autonomous Navigation in Cluttered Environments", RA-L 2023), written for followbench.

**Problem.** Over a horizon of ``T`` steps of ``dt`` the differential-drive robot (state
``s_t = (x, y, theta)``, control ``u_t = (v, w)``) tracks reference poses while its
rectangle keeps a *safety distance* ``d_t`` from every obstacle slot::

    min  ws sum_{t=1..T} |s_t - s_ref,t|^2 + wu sum_{t=0..T-1} (v_t - v_ref)^2 - slack_gain sum_t d_t
    s.t. s_{t+1} = f(s_t, u_t),  s_0 = current state
         u_min <= u_t <= u_max,  |u_{t+1} - u_t| <= (a_max, alpha_max) dt,
         u_0 reachable from the executed velocity in one step       (tie_first_control)
         min_sd <= d_t <= max_sd
         dist(robot(s_t), O_{m,t}) >= d_t + r_m  for every slot m    (r_m: a disk's radius)

The distance constraint is written through its dual (OBCA): for multipliers
``lambda >= 0`` (obstacle half-spaces ``A x <= b``), ``mu >= 0`` (robot half-spaces
``G y <= h``) with ``|A^T lambda| <= 1`` and ``G^T mu + R(theta)^T A^T lambda = 0``,
``lambda^T (A p - b) - mu^T h`` is a lower bound of the distance (equal at the optimum). The
products of multipliers and poses make the problem bi-convex; RDA splits it by ADMM into

(a) the state/control problem (states, controls, distances) with the multipliers fixed, and
(b) one small dual problem per obstacle slot (and time step) with the trajectory fixed,

coupled through the scaled multipliers ``zeta`` (distance) and ``xi`` (alignment)::

    (a)  min J(s, u, d) + ro1/2 sum neg(I_mt(p_t) - r_m - d_t + zeta_mt)^2
                        + ro2/2 sum |mu_mt^T G + lambda_mt^T A R(theta_t) + xi_mt|^2
    (b)  the same two penalties, minimised over (lambda_mt, mu_mt)  (:mod:`.dual`)
    zeta <- min(0, zeta + I - r - d),  xi <- xi + H

and stops when the primal residual ``|H|`` and the dual residual (the mean change of the
multipliers) are below ``tolerance``, or after ``max_iterations``. The multipliers, the
safety distances and the controls are kept for the next call (the warm start that spreads
the ADMM over successive control steps).

**How it is solved here.** (a) is a sparse QP: the rotation is linearised about the nominal
heading (as released), the dynamics about the nominal trajectory, and ``neg(.)^2`` becomes a
slack ``w >= 0, w >= -I`` with cost ``ro1/2 w^2``. It is set up once per problem shape for
OSQP and updated in place every iteration (same sparsity pattern), warm-started from the
previous solution. (b) is solved exactly in :func:`~followbench_planners.mpc.dual.solve_dual`
(a closed-form certificate where the distance is kept, a batched interior-point method
elsewhere), vectorised over every slot and step. No cvxpy, no process pool.

**Differences from the released ``rda_solver.py``** (each selectable, see
:class:`RDAConfig`): the first control is tied to the executed velocity
(``tie_first_control``); the dynamics are the exact unicycle arcs the simulator integrates
(``dynamics="exact"``; released: forward Euler); the dual block uses the same ``ro1`` as the
primal one (``dual_penalty="ro1"``; released: 1, which is not a consistent ADMM); the warm start
shifts the controls and multipliers by one step and follows each obstacle from slot to slot
(``warm_start="matched"``; released: slot ``m`` inherits whatever slot ``m`` held, unshifted);
unused slots are inactive (``slot_padding="none"``; released: the last obstacle repeated);
slots are ordered by the exact distance to the robot's rectangle (released: the nearest
vertex to the robot's centre); the slack ``z`` of the accelerated variant is solved in closed
form (``z = max(0, .)``; released: whatever point of the optimal interval ECOS returns).
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any, Literal, NamedTuple

import numpy as np
import numpy.typing as npt
import osqp
import scipy.sparse as sp

from followbench.types import FloatArray, IntArray, RobotSpec
from followbench_planners.mpc import _kernels
from followbench_planners.mpc.dual import lambda_from_direction, solve_dual
from followbench_planners.mpc.geometry import (
    _box_polygon_distance_numpy,
    box_polygon_distance,
    halfspaces,
    pad_polygons,
    point_polygon_distance,
    to_body,
)

__all__ = [
    "RDAConfig",
    "RDAObstacles",
    "RDAResult",
    "RDASolver",
    "plan_cost",
    "rollout",
    "trajectory_distances",
]

DynamicsModel = Literal["exact", "euler"]
WarmStart = Literal["matched", "released"]
SlotPadding = Literal["none", "repeat"]
DualPenalty = Literal["ro1", "one"]
DualStep = Literal["certificate", "admm"]

#: certificate step: the update is damped (halved, down to _BETA_MIN) whenever the dual
#: residual shrinks by less than this factor from one iteration to the next
_CONTRACTION = 0.5
_BETA_MIN = 0.125
#: the first proximal weight on the controls after a step that increased the merit
_PROX0 = 4.0
#: a second corner whose projection on the separating direction is within this of the closest one
#: gets its own coupling row (m)
_TIE_M = 0.1
#: coupling rows per (slot, step): the robot corners nearest the obstacle along the separating direction
_ROWS = 2
#: the robot's corners in the body frame (unit half-extents)
_CORNERS = np.array([[1.0, 1.0], [-1.0, 1.0], [-1.0, -1.0], [1.0, -1.0]])

#: axis normals of a point obstacle (a degenerate box): its multipliers live on them
_POINT_A = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]])
#: numpy's argsort of four numbers by their pattern of ties (the compiled QP values order the robot's corners
#: as the numpy code does)
_ARGSORT4 = _kernels.argsort4_table()
#: OSQP's infinity (OSQP_INFTY): bounds beyond it are clamped to it, as ``OSQP.update`` does
_OSQP_INFTY = 1e30


@dataclass(frozen=True, slots=True, kw_only=True)
class RDAConfig:
    """The problem specification: horizon, weights, limits, obstacle slots and the ADMM.

    Defaults are the released Follow-Bench MPC (MedlarTea/follow-bench
    ``socialRPF/example/robot_person_following/rda_planner_diff.py``: receding 10, ws 10,
    wu 1, slack_gain 10, 5 obstacles x 4 edges, 4 iterations; ``RDA_planner/rda_solver.py``:
    ro1 200, ro2 1, min_sd 0.1, max_sd 1.0, iter_threshold 0.2, accelerated) and the paper's
    Tab. appendixHyperparams (N_hor = 10, d_safe in [0.1, 1.0], epsilon 0.2, K = 4). The robot
    limits come from :meth:`from_robot`.
    """

    horizon: int = 10
    dt_s: float = 0.1
    length_m: float = 0.70
    width_m: float = 0.55
    v_min_mps: float = -2.0
    v_max_mps: float = 2.0
    w_max_radps: float = math.pi
    a_max_mps2: float = 2.0
    alpha_max_radps2: float = math.pi
    decel_max_mps2: float = 2.0
    ws: float = 10.0
    wu: float = 1.0
    ref_speed_mps: float = 4.0
    slack_gain: float = 10.0
    ro1: float = 200.0
    ro2: float = 1.0
    #: linear (exact) penalty on the distance violation, added to ro1's quadratic one (ours;
    #: released 0: the quadratic penalty alone lets a plan enter an obstacle whenever tracking
    #: pulls harder than ro1 times the violation)
    exact_penalty: float = 1000.0
    min_sd_m: float = 0.1
    max_sd_m: float = 1.0
    max_iterations: int = 4
    tolerance: float = 0.2
    max_obstacles: int = 5
    max_edges: int = 4
    accelerated: bool = True
    dual_step: DualStep = "certificate"
    #: inside an obstacle, the signed-distance certificate (ours; released: the dual bound, 0 for
    #: every multiplier there, so no gradient out of it)
    penetration_certificate: bool = True
    tie_first_control: bool = True
    dynamics: DynamicsModel = "exact"
    dual_penalty: DualPenalty = "ro1"
    warm_start: WarmStart = "matched"
    slot_padding: SlotPadding = "none"
    #: a new obstacle inherits the multipliers of the previous slot whose (predicted) centre is
    #: this close (m), with ``warm_start="matched"``
    match_radius_m: float = 0.5
    osqp_eps: float = 1e-4
    osqp_max_iter: int = 1000

    @classmethod
    def from_robot(cls, robot: RobotSpec, dt_s: float = 0.1, **overrides: object) -> RDAConfig:
        """The configuration for a robot's footprint and limits (braking at
        ``decel_max_mps2``, default ``a_max_mps2``), with keyword overrides."""
        dec = robot.decel_max_mps2 if robot.decel_max_mps2 is not None else robot.a_max_mps2
        base = cls(
            dt_s=dt_s,
            length_m=robot.length_m,
            width_m=robot.width_m,
            v_min_mps=robot.v_min_mps,
            v_max_mps=robot.v_max_mps,
            w_max_radps=robot.w_max_radps,
            a_max_mps2=robot.a_max_mps2,
            alpha_max_radps2=robot.alpha_max_radps2,
            decel_max_mps2=dec,
        )
        return replace(base, **overrides)  # type: ignore[arg-type]

    def validate(self) -> None:
        if self.horizon < 1:
            raise ValueError(f"horizon must be >= 1, got {self.horizon}")
        if not (self.dt_s > 0 and self.length_m > 0 and self.width_m > 0):
            raise ValueError("dt_s, length_m and width_m must be positive")
        if not (0.0 <= self.min_sd_m <= self.max_sd_m):
            raise ValueError(f"need 0 <= min_sd_m <= max_sd_m, got {self.min_sd_m}, {self.max_sd_m}")
        if self.max_obstacles < 0 or self.max_edges < 4 or self.max_iterations < 1:
            # 4 edges at least: a disk's centre is a degenerate box with the 4 axis normals
            raise ValueError("max_obstacles >= 0, max_edges >= 4 and max_iterations >= 1 are required")


@dataclass(frozen=True, slots=True, kw_only=True)
class RDAObstacles:
    """Obstacles for :meth:`RDASolver.solve`, world frame.

    ``vertices`` (K, E, 2): convex polygons, counter-clockwise, padded by repeating the last
    vertex (``counts`` (K,) the real vertex counts); a disk is its centre (count 1) with
    ``radii`` (K,) its radius (0 for polygons). ``velocities`` (K, 2): constant-velocity
    motion over the horizon (m/s; zeros = static). ``paths`` (K, H, 2), optional: the
    obstacle's displacement at steps 1..H instead (any predicted motion, e.g. a turning person;
    NaN rows, and steps beyond H, move at ``velocities``). Build with :meth:`from_polygons`, :meth:`from_disks`
    and :meth:`concat`.
    """

    vertices: FloatArray
    counts: IntArray
    radii: FloatArray
    velocities: FloatArray
    paths: FloatArray | None = None

    def __len__(self) -> int:
        return int(self.vertices.shape[0])

    @staticmethod
    def empty(max_edges: int = 4) -> RDAObstacles:
        return RDAObstacles(
            vertices=np.zeros((0, max_edges, 2)),
            counts=np.zeros(0, np.int64),
            radii=np.zeros(0),
            velocities=np.zeros((0, 2)),
        )

    @staticmethod
    def from_polygons(
        polygons: FloatArray | list[FloatArray], velocities: FloatArray | None = None, max_edges: int = 4
    ) -> RDAObstacles:
        """Convex polygons (counter-clockwise), optionally moving at ``velocities`` (K, 2)."""
        if isinstance(polygons, np.ndarray) and polygons.ndim == 3 and polygons.shape[0] == 0:
            return RDAObstacles.empty(max_edges)
        if not isinstance(polygons, np.ndarray) and len(polygons) == 0:
            return RDAObstacles.empty(max_edges)
        verts, counts = pad_polygons(polygons, max_edges)
        k = int(verts.shape[0])
        vel = np.zeros((k, 2)) if velocities is None else np.asarray(velocities, float).reshape(k, 2)
        return RDAObstacles(vertices=verts, counts=counts, radii=np.zeros(k), velocities=vel)

    @staticmethod
    def from_disks(
        centres: FloatArray, radii: FloatArray | float, velocities: FloatArray | None = None, max_edges: int = 4
    ) -> RDAObstacles:
        """Disks (K, 2) centres with radii (K,) (m), optionally moving at ``velocities``."""
        c = np.asarray(centres, float).reshape(-1, 2)
        k = int(c.shape[0])
        r = np.broadcast_to(np.asarray(radii, float), (k,)).astype(float)
        vel = np.zeros((k, 2)) if velocities is None else np.asarray(velocities, float).reshape(k, 2)
        verts = np.repeat(c[:, None, :], max_edges, axis=1)
        return RDAObstacles(vertices=verts, counts=np.ones(k, np.int64), radii=r, velocities=vel)

    def with_path(self, index: int, path: FloatArray) -> RDAObstacles:
        """The same obstacles with obstacle ``index`` moving along ``path`` (H, 2): its
        displacement at steps 1..H."""
        path = np.asarray(path, float)
        H = int(path.shape[0])
        paths = np.full((len(self), H, 2), np.nan)
        if self.paths is not None:
            h = min(H, int(self.paths.shape[1]))
            paths[:, :h] = self.paths[:, :h]
        paths[index] = path
        return dataclasses.replace(self, paths=paths)

    def displacement(self, steps: npt.ArrayLike, dt_s: float) -> FloatArray:
        """Each obstacle's displacement at the given steps (S,) of ``dt_s``: (K, S, 2), along its
        path where it has one, at its velocity elsewhere."""
        st = np.asarray(steps, float)
        out = st[None, :, None] * dt_s * self.velocities[:, None, :]
        if self.paths is not None:
            k = np.rint(st).astype(np.int64)
            inside = (k >= 1) & (k <= int(self.paths.shape[1]))
            if inside.any():
                take = self.paths[:, k[inside] - 1]
                out[:, inside] = np.where(np.isnan(take), out[:, inside], take)
        return out

    @staticmethod
    def concat(*parts: RDAObstacles) -> RDAObstacles:
        parts = tuple(p for p in parts if len(p))
        if not parts:
            return RDAObstacles.empty()
        paths: FloatArray | None = None
        if any(p.paths is not None for p in parts):
            H = max(int(p.paths.shape[1]) for p in parts if p.paths is not None)
            paths = np.full((sum(len(p) for p in parts), H, 2), np.nan)  # NaN: at its velocity
            k = 0
            for p in parts:
                if p.paths is not None:
                    paths[k : k + len(p), : p.paths.shape[1]] = p.paths
                k += len(p)
        e = max(int(p.vertices.shape[1]) for p in parts)
        verts = []
        for p in parts:
            v = p.vertices
            if v.shape[1] < e:
                v = np.concatenate([v, np.repeat(v[:, -1:], e - v.shape[1], axis=1)], axis=1)
            verts.append(v)
        return RDAObstacles(
            vertices=np.concatenate(verts),
            counts=np.concatenate([p.counts for p in parts]),
            radii=np.concatenate([p.radii for p in parts]),
            velocities=np.concatenate([p.velocities for p in parts]),
            paths=paths,
        )

    def subset(self, index: IntArray) -> RDAObstacles:
        """The obstacles ``index`` (e.g. a result's ``obstacle_index``)."""
        i = np.asarray(index, np.int64)
        return RDAObstacles(
            vertices=self.vertices[i],
            counts=self.counts[i],
            radii=self.radii[i],
            velocities=self.velocities[i],
            paths=None if self.paths is None else self.paths[i],
        )

    def at(self, steps: npt.ArrayLike, dt_s: float) -> FloatArray:
        """Vertices at the given steps (S,): (K, S, E, 2)."""
        shift = self.displacement(steps, dt_s)  # (K, S, 2)
        return self.vertices[:, None, :, :] + shift[:, :, None, :]


@dataclass(frozen=True, slots=True, kw_only=True)
class RDAResult:
    """One :meth:`RDASolver.solve`.

    ``status``: ``solved`` (residuals below the tolerance), ``max_iterations`` (stopped at the
    cap; the last iterate is returned and usable), ``infeasible_start`` (the robot already
    overlaps an obstacle at its current pose: nothing is solved), ``solver_failure`` (the QP
    failed at the first iteration). ``ok`` is true for the first two.

    ``states`` (T+1, 3): the plan, the exact roll-out of ``controls`` (T, 2) from the current
    state; ``safety_distances`` (T,): the optimised d_t (m); ``distances`` (T,): the true
    signed distance of the planned rectangle to the nearest slot obstacle at each step
    (surface to surface, disks' radii included; ``inf`` without obstacles);
    ``iterations``: ADMM iterations; ``primal_residual`` / ``dual_residual``: those of the last
    iteration; ``solve_time_s``: wall time of the call; ``cost``: the tracking objective
    (ws, wu and slack terms) of the plan; ``qp_iterations``: OSQP iterations summed over the
    ADMM iterations; ``ipm_problems``: dual sub-problems that needed the interior-point method
    (the rest were closed-form); ``slots``: obstacles in the problem (after padding);
    ``obstacle_index`` (slots,): which input obstacle each slot holds; ``reference`` (T+1, 3):
    the reference as solved (one pose repeated, headings unwrapped against the nominal).
    """

    status: str
    states: FloatArray
    controls: FloatArray
    safety_distances: FloatArray
    distances: FloatArray
    iterations: int
    primal_residual: float
    dual_residual: float
    solve_time_s: float
    cost: float
    qp_iterations: int = 0
    ipm_problems: int = 0
    slots: int = 0
    obstacle_index: IntArray = field(default_factory=lambda: np.zeros(0, np.int64))
    reference: FloatArray | None = None

    @property
    def ok(self) -> bool:
        return self.status in ("solved", "max_iterations")

    @property
    def first_control(self) -> tuple[float, float]:
        return float(self.controls[0, 0]), float(self.controls[0, 1])


# ----------------------------------------------------------------------------- models


def _sinc(a: FloatArray, derivative: bool = True) -> tuple[FloatArray, FloatArray | None]:
    """sin(a) / a and its derivative (None unless ``derivative``). |a| = |w| dt / 2 is at most 0.16
    for the robot (pi rad/s, 0.1 s): up to 0.2 the Taylor series to a^8 is exact to 1e-15; beyond,
    the closed form."""
    if a.size and float(np.abs(a).max()) > 0.2:
        small = np.abs(a) < 1e-4
        a_safe = np.where(small, 1.0, a)
        s = np.where(small, 1.0 - a * a / 6.0, np.sin(a_safe) / a_safe)
        ds = np.where(small, -a / 3.0, (a_safe * np.cos(a_safe) - np.sin(a_safe)) / (a_safe * a_safe))
        return s, ds
    a2 = a * a
    s = 1.0 + a2 * (-1.0 / 6.0 + a2 * (1.0 / 120.0 + a2 * (-1.0 / 5040.0 + a2 * (1.0 / 362880.0))))
    if not derivative:
        return s, None
    ds = a * (-1.0 / 3.0 + a2 * (1.0 / 30.0 + a2 * (-1.0 / 840.0 + a2 * (1.0 / 45360.0))))
    return s, ds


class _Arcs(NamedTuple):
    """What a roll-out computed about its steps, for the linearisation at the same nominal:
    sinc(w dt / 2) (T,), the mid-step heading phi (T,) and its cosine and sine; the cosine and
    sine of the headings theta_1..theta_T (T,); ``raw``: the six as rows of one (6, T) array
    (the compiled roll-out's, which the compiled QP values read)."""

    s: FloatArray
    phi: FloatArray
    c: FloatArray
    sn: FloatArray
    ct: FloatArray
    st: FloatArray
    raw: FloatArray | None = None


def _rollout(state: FloatArray, u: FloatArray, dt_s: float, model: DynamicsModel) -> tuple[FloatArray, _Arcs]:
    """The roll-out and its arcs (:func:`_kernels.rollout`, the same numbers as :func:`_rollout_numpy`)."""
    T = int(u.shape[0])
    out = np.empty((T + 1, 3))
    raw = np.empty((6, T))
    _kernels.rollout(state, np.ascontiguousarray(u, dtype=float), dt_s, model == "exact", out, raw)
    return out, _Arcs(raw[0], raw[1], raw[2], raw[3], raw[4], raw[5], raw)


def _rollout_numpy(state: FloatArray, u: FloatArray, dt_s: float, model: DynamicsModel) -> tuple[FloatArray, _Arcs]:
    """The numpy definition of :func:`_rollout` (its kernel is tested against it)."""
    T = int(u.shape[0])
    out = np.empty((T + 1, 3))
    out[0] = state[:3]
    th = out[:, 2]
    th[0] = 0.0
    np.cumsum(u[:, 1] * dt_s, out=th[1:])
    th += state[2]
    if model == "exact":
        half = 0.5 * dt_s * u[:, 1]
        s = _sinc(half, derivative=False)[0]
        phi = th[:-1] + half
    else:
        s = np.ones(T)
        phi = th[:-1].copy()
    step = u[:, 0] * dt_s * s
    c, sn = np.cos(phi), np.sin(phi)
    np.cumsum(step * c, out=out[1:, 0])
    out[1:, 0] += state[0]
    np.cumsum(step * sn, out=out[1:, 1])
    out[1:, 1] += state[1]
    return out, _Arcs(s, phi, c, sn, np.cos(th[1:]), np.sin(th[1:]))


def rollout(state: FloatArray, controls: FloatArray, dt_s: float, model: DynamicsModel = "exact") -> FloatArray:
    """States (T+1, 3) of controls (T, 2) from ``state`` (x, y, theta): the exact unicycle
    arcs (``exact``, what the simulator integrates) or forward Euler (``euler``, the released
    MPC's model). Headings are not wrapped."""
    return _rollout(np.asarray(state, float), np.asarray(controls, float), dt_s, model)[0]


def _linearise(
    states: FloatArray, controls: FloatArray, dt_s: float, model: DynamicsModel, arcs: _Arcs | None = None
) -> tuple[FloatArray, FloatArray]:
    """Jacobians of x_{t+1}, y_{t+1} w.r.t. (theta_t, v_t, w_t) at the nominal (T, 2, 3), and
    the constant part of x_{t+1}, y_{t+1} minus x_t, y_t: f - J (theta, v, w) (T, 2). ``arcs``:
    those of the roll-out that made ``states`` from ``controls`` (the same numbers, not recomputed)."""
    th = states[:-1, 2]
    v = controls[:, 0]
    w = controls[:, 1]
    if model == "exact":
        if arcs is None:
            s, ds = _sinc(0.5 * dt_s * w)
            phi = th + 0.5 * dt_s * w
            c, sn = np.cos(phi), np.sin(phi)
        else:
            s, phi, c, sn = arcs.s, arcs.phi, arcs.c, arcs.sn
            ds = _sinc(0.5 * dt_s * w)[1]
        assert ds is not None
        ds = 0.5 * dt_s * ds
    else:
        s, ds = np.ones_like(w), np.zeros_like(w)
        c, sn = (np.cos(th), np.sin(th)) if arcs is None else (arcs.c, arcs.sn)
    T = int(th.shape[0])
    J = np.empty((T, 2, 3))
    vdt = v * dt_s
    vs = vdt * s
    J[:, 0, 0] = -vdt * s * sn
    J[:, 1, 0] = vs * c
    J[:, 0, 1] = dt_s * s * c
    J[:, 1, 1] = dt_s * s * sn
    if model == "exact":
        J[:, 0, 2] = vdt * (ds * c - s * sn * 0.5 * dt_s)
        J[:, 1, 2] = vdt * (ds * sn + s * c * 0.5 * dt_s)
    else:
        J[:, :, 2] = 0.0
    # f - J (theta, v, w), the contraction written out; summed in the order numpy's einsum sums three
    # terms (first + last, then the middle), so that the numbers are those of the einsum it replaces
    const = np.empty((T, 2))
    np.multiply(vs, c, out=const[:, 0])
    np.multiply(vs, sn, out=const[:, 1])
    jz = J[:, :, 0] * th[:, None]
    jz += J[:, :, 2] * w[:, None]
    jz += J[:, :, 1] * v[:, None]
    const -= jz
    return J, const


def plan_cost(
    config: RDAConfig,
    states: FloatArray,
    controls: FloatArray,
    safety: FloatArray,
    reference: FloatArray,
    ref_speed: float,
) -> float:
    """The tracking objective ws |s - s_ref|^2 (steps 1..T) + wu (v - v_ref)^2 - slack_gain sum d."""
    ds = states[1:] - reference[1:]
    return float(
        config.ws * (ds * ds).sum()
        + config.wu * ((controls[:, 0] - ref_speed) ** 2).sum()
        - config.slack_gain * float(np.sum(safety))
    )


def trajectory_distances(config: RDAConfig, states: FloatArray, obstacles: RDAObstacles) -> FloatArray:
    """Signed distance (T+1, K) of the robot rectangle at each state to each obstacle at the
    same step (constant-velocity motion), disks' radii subtracted."""
    T1 = int(states.shape[0])
    K = len(obstacles)
    if K == 0:
        return np.full((T1, 0), np.inf)
    verts = obstacles.at(np.arange(T1), config.dt_s)  # (K, T1, E, 2)
    poses = np.broadcast_to(states[None], (K, T1, 3)).reshape(-1, 3)
    body = to_body(verts.reshape(K * T1, -1, 2), poses)
    d = box_polygon_distance(body, 0.5 * config.length_m, 0.5 * config.width_m)[0]
    return (d.reshape(K, T1) - obstacles.radii[:, None]).T


# ----------------------------------------------------------------------------- the QP


class _StateControlQP:
    """The state/control problem (a) as an OSQP problem with a fixed sparsity pattern.

    Variables: s_1..s_T (3T), u_0..u_{T-1} (2T), d_1..d_T (T), w_{m,t} (M T).
    Rows: dynamics (3T, equalities), control bounds (2T), control rates (2(T-1)), distance
    bounds (T), w >= 0 (M T), coupling w + y^T p_t + c theta_t - d_t >= lo (2 M T: one row for
    each of the two robot corners that face the obstacle, sharing the slack w).
    """

    def __init__(self, cfg: RDAConfig) -> None:
        T, M = cfg.horizon, cfg.max_obstacles
        self.T, self.M = T, M
        self.nx = 3 * T
        self.nu = 2 * T
        self.n = 6 * T + M * T
        self.iX = 0
        self.iU = 3 * T
        self.iD = 5 * T
        self.iW = 6 * T
        rows: list[int] = []
        cols: list[int] = []
        self._dyn: dict[str, IntArray] = {}
        r = 0
        # dynamics rows: x_t, y_t, theta_t for t = 1..T
        ent_x1, ent_xp, ent_th, ent_v, ent_w = [], [], [], [], []
        for t in range(1, T + 1):
            for c in range(3):
                row = r + 3 * (t - 1) + c
                rows.append(row)
                cols.append(3 * (t - 1) + c)
                ent_x1.append(len(rows) - 1)
                if t >= 2:
                    rows.append(row)
                    cols.append(3 * (t - 2) + c)
                    ent_xp.append(len(rows) - 1)
                if c < 2:
                    if t >= 2:
                        rows.append(row)
                        cols.append(3 * (t - 2) + 2)
                        ent_th.append(len(rows) - 1)
                    rows.append(row)
                    cols.append(self.iU + 2 * (t - 1))
                    ent_v.append(len(rows) - 1)
                rows.append(row)
                cols.append(self.iU + 2 * (t - 1) + 1)
                ent_w.append(len(rows) - 1)
        r += 3 * T
        self.r_box_u = r
        for i in range(2 * T):
            rows.append(r + i)
            cols.append(self.iU + i)
        ent_box_u = list(range(len(rows) - 2 * T, len(rows)))
        r += 2 * T
        self.r_rate = r
        ent_rate = []
        for t in range(T - 1):
            for c in range(2):
                rows += [r + 2 * t + c, r + 2 * t + c]
                cols += [self.iU + 2 * (t + 1) + c, self.iU + 2 * t + c]
                ent_rate += [len(rows) - 2, len(rows) - 1]
        r += 2 * (T - 1)
        self.r_d = r
        for t in range(T):
            rows.append(r + t)
            cols.append(self.iD + t)
        ent_d = list(range(len(rows) - T, len(rows)))
        r += T
        self.r_w = r
        for i in range(M * T):
            rows.append(r + i)
            cols.append(self.iW + i)
        ent_w0 = list(range(len(rows) - M * T, len(rows)))
        r += M * T
        self.r_cpl = r
        ent_cw, ent_cx, ent_cy, ent_cth, ent_cd = [], [], [], [], []
        for c in range(_ROWS):  # one row per robot corner facing the obstacle (c-major blocks)
            for m in range(M):
                for t in range(1, T + 1):
                    row = r + c * M * T + m * T + (t - 1)
                    rows += [row, row, row, row, row]
                    cols += [self.iW + m * T + (t - 1), 3 * (t - 1), 3 * (t - 1) + 1, 3 * (t - 1) + 2, self.iD + t - 1]
                    k = len(rows)
                    ent_cw.append(k - 5)
                    ent_cx.append(k - 4)
                    ent_cy.append(k - 3)
                    ent_cth.append(k - 2)
                    ent_cd.append(k - 1)
        r += _ROWS * M * T
        self.m = r
        nnz = len(rows)
        ids = np.arange(1, nnz + 1, dtype=float)
        A = sp.csc_matrix((ids, (np.array(rows), np.array(cols))), shape=(self.m, self.n))
        A.sort_indices()
        perm = np.rint(A.data).astype(np.int64) - 1  # csc position -> entry id
        self._csc_of_entry = np.empty(nnz, np.int64)
        self._csc_of_entry[perm] = np.arange(nnz)
        self._vals = np.zeros(nnz)
        self._A_pattern = A
        e = self._csc_of_entry
        self.e_x1 = e[np.array(ent_x1)]
        self.e_xp = e[np.array(ent_xp, dtype=np.int64)]
        self.e_th = e[np.array(ent_th, dtype=np.int64)]
        self.e_v = e[np.array(ent_v)]
        self.e_w = e[np.array(ent_w)]
        self.e_box_u = e[np.array(ent_box_u)]
        self.e_rate = e[np.array(ent_rate, dtype=np.int64)]
        self.e_d = e[np.array(ent_d)]
        self.e_w0 = e[np.array(ent_w0, dtype=np.int64)]
        self.e_cw = e[np.array(ent_cw, dtype=np.int64)]
        self.e_cx = e[np.array(ent_cx, dtype=np.int64)]
        self.e_cy = e[np.array(ent_cy, dtype=np.int64)]
        self.e_cth = e[np.array(ent_cth, dtype=np.int64)]
        self.e_cd = e[np.array(ent_cd, dtype=np.int64)]
        # order of the dynamics entries: for t: x row (x1, [xp, th], v, w), y row (same), theta row (x1, [xp], w)
        self.data = np.zeros(nnz)
        self.data[self.e_x1] = 1.0
        self.data[self.e_xp] = -1.0
        self.data[self.e_box_u] = 1.0
        rate = np.tile([1.0, -1.0], 2 * (T - 1))
        self.data[self.e_rate] = rate
        self.data[self.e_d] = 1.0
        self.data[self.e_w0] = 1.0
        self.data[self.e_cw] = 1.0
        self.data[self.e_cd] = -1.0
        # the theta row's w entry is -dt; the x/y rows' w entries come from the Jacobian
        wrow = np.array([c for t in range(T) for c in range(3)])
        self._w_is_theta = wrow == 2
        self._th_t = np.repeat(np.arange(2, T + 1), 2)  # t of each theta-Jacobian entry (x, y rows, t >= 2)
        self.data[self.e_w[self._w_is_theta]] = -cfg.dt_s
        # P: diagonal
        self.P_diag = np.zeros(self.n)
        self.P = sp.csc_matrix((np.ones(self.n), (np.arange(self.n), np.arange(self.n))), shape=(self.n, self.n))
        self.solver: osqp.OSQP | None = None
        self._raw: Any = None
        self.x_last: FloatArray | None = None
        self.y_last: FloatArray | None = None
        self.cfg = cfg

    def matrix(self) -> sp.csc_matrix:
        A = self._A_pattern.copy()
        A.data = self.data.copy()
        return A

    def solve(self, P_diag: FloatArray, q: FloatArray, lo: FloatArray, hi: FloatArray) -> tuple[FloatArray | None, int]:
        """Solve with the current values (set up on the first call, updated in place after);
        the solution, or None if OSQP did not solve it, and its iteration count."""
        cfg = self.cfg
        if self.solver is None:
            self.solver = osqp.OSQP()
            P = self.P.copy()
            P.data = P_diag.copy()
            self.solver.setup(
                P,
                q,
                self.matrix(),
                lo,
                hi,
                verbose=False,
                eps_abs=cfg.osqp_eps,
                eps_rel=cfg.osqp_eps,
                max_iter=cfg.osqp_max_iter,
                polishing=True,
                warm_starting=True,
            )
            self._raw = getattr(self.solver, "_solver", None)
        elif self._raw is not None:
            # the extension object directly: what OSQP.update / OSQP.solve do, without their per-call
            # bookkeeping (bounds clamped to +-OSQP_INFTY as they are there; an info namespace of ~30
            # fields and the derivative cache per call are not built)
            np.maximum(lo, -_OSQP_INFTY, out=lo)
            np.minimum(hi, _OSQP_INFTY, out=hi)
            self._raw.update_data_vec(q=q, l=lo, u=hi)
            self._raw.update_data_mat(P_x=P_diag, P_i=None, A_x=self.data, A_i=None)
        else:
            self.solver.update(q=q, l=lo, u=hi, Px=P_diag, Ax=self.data)
        if self._raw is not None:
            self._raw.solve()
            info = self._raw.info
            sol = self._raw.solution
            status, x = info.status_val, sol.x
        else:
            res = self.solver.solve(raise_error=False)
            info, sol = res.info, res
            status, x = res.info.status_val, res.x
        it = int(info.iter)
        # solved, solved inaccurately, or stopped at the iteration cap (its last iterate: the controls are clipped
        # to their boxes by the caller; the cap is rarely reached, 0.2 % of the recorded set's QPs exceed 500)
        if status in (1, 2, 7) and x is not None and np.isfinite(x).all():
            self.x_last = np.asarray(x)
            self.y_last = np.asarray(sol.y)
            return self.x_last, it
        self.x_last = self.y_last = None
        return None, it

    def warm(self, src: IntArray, shift: bool) -> None:
        """Warm-start the next solve from the last solution moved to the new call: every
        per-step block shifted one step (the horizon moved on) when ``shift``, the slot blocks
        taken from the previous slots ``src`` (M,) (-1: zeros)."""
        if self.solver is None or self.x_last is None or self.y_last is None:
            return
        T, M = self.T, self.M
        o = np.concatenate([np.arange(1, T), [T - 1]]) if shift else np.arange(T)
        o1 = np.concatenate([np.arange(1, T - 1), [T - 2]]) if (shift and T > 2) else np.arange(max(T - 1, 0))
        x, y = self.x_last, self.y_last
        keep = src >= 0
        j = np.where(keep, src, 0)

        def slots(a: FloatArray) -> FloatArray:
            b = a.reshape(M, T)[j][:, o]
            b[~keep] = 0.0
            return b.reshape(-1)

        xw = np.concatenate(
            [
                x[: 3 * T].reshape(T, 3)[o].reshape(-1),
                x[self.iU : self.iD].reshape(T, 2)[o].reshape(-1),
                x[self.iD : self.iW][o],
                slots(x[self.iW :]),
            ]
        )
        r = self.r_box_u
        yw = np.concatenate(
            [
                y[: 3 * T].reshape(T, 3)[o].reshape(-1),
                y[r : r + 2 * T].reshape(T, 2)[o].reshape(-1),
                y[self.r_rate : self.r_rate + 2 * (T - 1)].reshape(T - 1, 2)[o1].reshape(-1),
                y[self.r_d : self.r_d + T][o],
                slots(y[self.r_w : self.r_w + M * T]),
                *(slots(y[self.r_cpl + c * M * T : self.r_cpl + (c + 1) * M * T]) for c in range(_ROWS)),
            ]
        )
        self.solver.warm_start(x=xw, y=yw)


# ----------------------------------------------------------------------------- the solver


class _Iterate(NamedTuple):
    """One ADMM iterate (kept to return the best one when the iterations stop at the cap)."""

    merit: float
    u: FloatArray
    d: FloatArray
    s: FloatArray
    lam: FloatArray
    mu: FloatArray
    z: FloatArray
    zeta: FloatArray
    xi: FloatArray
    bpt: FloatArray
    dist: FloatArray
    prim: float
    dual: float


@dataclass(slots=True)
class _Slots:
    """Per-slot state carried across calls (M slots, T steps)."""

    lam: FloatArray  # (M, T, E) world-frame obstacle multipliers
    mu: FloatArray  # (M, T, 4) robot multipliers
    z: FloatArray  # (M, T)
    zeta: FloatArray  # (M, T)
    xi: FloatArray  # (M, T, 2) body frame
    bpt: FloatArray  # (M, T, 2) the robot's closest point of each certificate (body frame)
    centre: FloatArray  # (M, 2) centre at the call, for matching
    velocity: FloatArray  # (M, 2)
    used: npt.NDArray[np.bool_]  # (M,): the slot held an obstacle


class RDASolver:
    """The RDA MPC solver (see the module docstring). Create once per configuration; call
    :meth:`solve` every control step (it keeps the warm start); :meth:`reset` between
    episodes."""

    def __init__(self, config: RDAConfig) -> None:
        config.validate()
        self.config = config
        self.hx = 0.5 * config.length_m
        self.hy = 0.5 * config.width_m
        self._h4 = np.array([self.hx, self.hy, self.hx, self.hy])
        self._cb = _CORNERS * np.array([self.hx, self.hy])
        self._four = 4 * np.arange(config.max_obstacles * config.horizon)
        self._qp = _StateControlQP(config)
        T = config.horizon
        qp = self._qp
        # the parts of the QP data that never change
        self._P0 = np.zeros(qp.n)
        self._P0[: 3 * T] = 2.0 * config.ws
        self._P0[qp.iU : qp.iD : 2] = 2.0 * config.wu
        self._P0[qp.iW :] = config.ro1
        self._lo0 = np.full(qp.m, -np.inf)
        self._hi0 = np.full(qp.m, np.inf)
        rate = np.tile([config.a_max_mps2 * config.dt_s, config.alpha_max_radps2 * config.dt_s], T - 1)
        self._lo0[qp.r_rate : qp.r_rate + 2 * (T - 1)] = -rate
        self._hi0[qp.r_rate : qp.r_rate + 2 * (T - 1)] = rate
        self._lo0[qp.r_d : qp.r_d + T] = config.min_sd_m
        self._hi0[qp.r_d : qp.r_d + T] = config.max_sd_m
        self._lo0[: 3 * T] = self._hi0[: 3 * T] = 0.0  # the dynamics rows: set every iteration
        self._q0 = np.zeros(qp.n)
        self._q0[qp.iD : qp.iW] = -config.slack_gain
        self._wv = np.full((T, 3), -config.dt_s)  # the w entries of the dynamics rows (x, y: from the Jacobian)
        self._qp_off = np.array([qp.iU, qp.iD, qp.iW, qp.r_box_u, qp.r_w, qp.r_cpl], np.int64)
        self._box_lo = np.tile([config.v_min_mps, -config.w_max_radps], T)
        self._box_hi = np.tile([config.v_max_mps, config.w_max_radps], T)
        #: one step along the horizon, the last entry repeated
        self._shift = np.concatenate([np.arange(1, T), [T - 1]])
        self._steps = np.arange(1, T + 1, dtype=float)
        #: an extra smooth cost of the planned positions, linearised each iteration: called with the
        #: nominal positions (T, 2) of steps 1..T, returns its gradient (T, 2) and a curvature (T,)
        #: >= 0 added to the positions' diagonal (e.g. MPC w/ Traj.'s target-obstruction term)
        self.extra_cost: Callable[[FloatArray], tuple[FloatArray, FloatArray]] | None = None
        #: set to a list to record (dual residual, primal residual, merit, controls, safety
        #: distances, the dual residual's lambda / mu / z parts) after every ADMM iteration
        self.trace: list[tuple[Any, ...]] | None = None
        #: the hot path in compiled kernels (:mod:`._kernels`); False runs their numpy definitions
        #: (the same numbers; for the tests that check the kernels against them)
        self.compiled = True
        self.reset()
        # compile the kernels (or load them from numba's cache) here, in the planner's construction /
        # reset(), which only the episode's time limit bounds: a first compilation takes ~14 s, far
        # past the per-call limit of plan() (5 s by default)
        _warm_up(config)

    def reset(self) -> None:
        """Forget the warm start (controls, safety distances, multipliers)."""
        cfg = self.config
        T, M, E = cfg.horizon, cfg.max_obstacles, cfg.max_edges
        self._u = np.zeros((T, 2))
        self._d = np.full(T, cfg.max_sd_m)
        self._slots = _Slots(
            lam=np.zeros((M, T, E)),
            mu=np.zeros((M, T, 4)),
            z=np.zeros((M, T)),
            zeta=np.zeros((M, T)),
            xi=np.zeros((M, T, 2)),
            bpt=np.zeros((M, T, 2)),
            centre=np.zeros((M, 2)),
            velocity=np.zeros((M, 2)),
            used=np.zeros(M, bool),
        )
        self._first = True

    # ------------------------------------------------------------------ helpers

    def _reference(self, reference: FloatArray, nominal: FloatArray) -> FloatArray:
        T = self.config.horizon
        ref = np.asarray(reference, float)
        if ref.ndim == 1:
            ref = np.broadcast_to(ref[:3], (T + 1, 3)).copy()
        elif ref.shape[0] == T:
            ref = np.concatenate([ref[:1], ref], axis=0)[:, :3].copy()
        elif ref.shape[0] == T + 1:
            ref = ref[:, :3].copy()
        else:
            raise ValueError(f"reference must be (3,), ({T}, 3) or ({T + 1}, 3); got {ref.shape}")
        # headings unwrapped against the nominal trajectory (released MPC.pre_process)
        ref[:, 2] = nominal[:, 2] + (ref[:, 2] - nominal[:, 2] + math.pi) % (2.0 * math.pi) - math.pi
        return ref

    def _select(self, state: FloatArray, obstacles: RDAObstacles) -> IntArray:
        """Indices of the obstacles in the slots: the ``max_obstacles`` nearest to the robot's
        centre (surface distance, disks' radii subtracted)."""
        K = len(obstacles)
        M = self.config.max_obstacles
        if K == 0 or M == 0:
            return np.zeros(0, np.int64)
        d = point_polygon_distance(state[:2], obstacles.vertices) - obstacles.radii
        if K <= M:
            return np.argsort(d, kind="stable")
        return np.argsort(d, kind="stable")[:M]

    def _match(self, idx: IntArray, centres: FloatArray) -> IntArray:
        """For each selected obstacle, the previous slot whose state it inherits (-1: fresh)."""
        cfg = self.config
        sl = self._slots
        n = int(idx.size)
        M = cfg.max_obstacles
        src = np.full(n, -1, np.int64)
        if self._first or n == 0:
            return src
        if cfg.warm_start == "released":
            return np.arange(n, dtype=np.int64)  # slot m keeps slot m's multipliers, whatever it holds now
        prev = sl.centre + cfg.dt_s * sl.velocity
        d = np.hypot(centres[:, None, 0] - prev[None, :, 0], centres[:, None, 1] - prev[None, :, 1])
        d[:, ~sl.used] = np.inf
        taken = np.zeros(M, bool)
        for flat in np.argsort(d, axis=None).tolist():
            i, j = divmod(flat, M)
            if d[i, j] > cfg.match_radius_m:
                break
            if src[i] >= 0 or taken[j]:
                continue
            src[i] = j
            taken[j] = True
        return src

    # ------------------------------------------------------------------ solve

    def solve(
        self,
        state: FloatArray,
        reference: FloatArray,
        obstacles: RDAObstacles | None = None,
        *,
        velocity: tuple[float, float] | None = None,
        ref_speed: float | None = None,
    ) -> RDAResult:
        """Plan from ``state`` (x, y, theta) with the executed ``velocity`` (v, w) (for the
        first-control tie; default (0, 0)), tracking ``reference``: one pose (3,) repeated over
        the horizon, or poses for steps 1..T (T, 3) or 0..T (T+1, 3). ``obstacles``: the
        convex polygons and disks to avoid (the ``max_obstacles`` nearest are used).
        ``ref_speed``: the speed reference (default ``config.ref_speed_mps``).

        Never raises for a numerical failure: returns a result with ``ok`` false."""
        t_start = time.perf_counter()
        cfg = self.config
        T, M, E = cfg.horizon, cfg.max_obstacles, cfg.max_edges
        dt = cfg.dt_s
        x0 = np.asarray(state, float)[:3].copy()
        v_now, w_now = (0.0, 0.0) if velocity is None else (float(velocity[0]), float(velocity[1]))
        vref = cfg.ref_speed_mps if ref_speed is None else float(ref_speed)
        if obstacles is None:
            obstacles = RDAObstacles.empty(E)
        elif len(obstacles) and obstacles.vertices.shape[1] != E:
            if obstacles.vertices.shape[1] > E:
                raise ValueError(f"obstacles have {obstacles.vertices.shape[1]} vertices; max_edges is {E}")
            obstacles = RDAObstacles.concat(RDAObstacles.empty(E), obstacles)
        matched = cfg.warm_start == "matched"
        certificate = cfg.dual_step == "certificate"

        # ---- nominal trajectory: the previous controls (shifted by one step) rolled out
        u_prev = self._u
        if matched and not self._first:
            u_prev = u_prev[self._shift]
        lo_u, hi_u = self._control_bounds(v_now, w_now)
        lo_u2, hi_u2 = lo_u.reshape(T, 2), hi_u.reshape(T, 2)
        roll = _rollout if self.compiled else _rollout_numpy
        u_bar = self._project(u_prev, lo_u2, hi_u2)
        s_bar, arcs = roll(x0, u_bar, dt, cfg.dynamics)
        ref = self._reference(reference, s_bar)
        d_bar = self._d
        if matched and not self._first:
            d_bar = d_bar[self._shift]

        # ---- obstacle slots
        idx = self._select(x0, obstacles)
        n_obs = int(idx.size)
        slot_obs = np.full(M, -1, np.int64)
        slot_obs[:n_obs] = idx
        src = np.full(M, -1, np.int64)
        centres = np.zeros((0, 2))
        if n_obs:
            centres = _centres(obstacles.vertices[idx], obstacles.counts[idx])
            src[:n_obs] = self._match(idx, centres)
        if cfg.slot_padding == "repeat" and 0 < n_obs < M:
            slot_obs[n_obs:] = idx[-1]
            if cfg.warm_start == "released" and not self._first:
                src[n_obs:] = np.arange(n_obs, M)
        active = slot_obs >= 0
        n_act = int(active.sum())
        ob = slot_obs[active]
        lam, mu, z, zeta, xi, bpt = self._inherit(src[active], n_act)
        if n_act:
            verts0 = obstacles.vertices[ob]  # (Ma, E, 2) at t = 0
            radii = obstacles.radii[ob]
            counts = obstacles.counts[ob]
            shift = obstacles.displacement(self._steps, dt)[ob]  # (Ma, T, 2)
            verts = verts0[:, None, :, :] + shift[:, :, None, :]  # (Ma, T, E, 2)
            A, b, real = halfspaces(verts0)
            point = counts == 1
            if point.any():
                # a point (a disk's centre) is the degenerate box {c}: axis normals, b = A c
                A[point] = 0.0
                A[point, :4] = _POINT_A
                real[point] = 0.0
                real[point, :4] = 1.0
                av = A[point] * verts0[point][:, :1, :]
                b[point] = av[..., 0] + av[..., 1]
            rect = _is_rectangle(A, real)
            # b at each step: b + A shift
            bt = A[:, None, :, 0] * shift[:, :, None, 0]
            bt += A[:, None, :, 1] * shift[:, :, None, 1]
            bt += b[:, None, :]
            # the current pose (t = 0) and, for fresh slots, the nominal (t = 1..T): one distance call
            if certificate:  # every certificate recomputed at the new nominal before the first QP
                fresh = np.arange(n_act)
            else:
                fresh = np.flatnonzero(src[active] < 0) if matched else np.zeros(0, np.int64)
            nf = int(fresh.size)
            pts = np.empty((n_act + nf * T, E, 2))
            pts[:n_act] = verts0
            pts[n_act:] = verts[fresh].reshape(nf * T, E, 2)
            poses = np.empty((n_act + nf * T, 3))
            poses[:n_act] = x0
            poses[n_act:].reshape(nf, T, 3)[:] = s_bar[1:]
            bpd = box_polygon_distance if self.compiled else _box_polygon_distance_numpy
            dist0, nrm0, bp0 = bpd(to_body(pts, poses), self.hx, self.hy)
            if bool((dist0[:n_act] - radii <= 0.0).any()):
                return self._fail("infeasible_start", x0, t_start, ob, n_act)
            if nf:
                yb = nrm0[n_act:]
                yw = _rotate(yb.reshape(nf, T, 2), arcs.ct, arcs.st).reshape(nf * T, 2)
                lam[fresh] = lambda_from_direction(
                    yw, np.repeat(A[fresh], T, axis=0), np.repeat(real[fresh], T, axis=0), np.repeat(rect[fresh], T)
                ).reshape(nf, T, E)
                mu[fresh] = _split_signs(-yb).reshape(nf, T, 4)
                bpt[fresh] = bp0[n_act:].reshape(nf, T, 2)
                # the slack of the distance constraint of the certificate (not 0: a fresh slot would
                # otherwise report its whole clearance as a change of z)
                z[fresh] = np.maximum(0.0, dist0[n_act:].reshape(nf, T) - radii[fresh][:, None] - d_bar[None, :])
        else:
            verts = np.zeros((0, T, E, 2))
            radii = np.zeros(0)
            A = np.zeros((0, E, 2))
            bt = np.zeros((0, T, E))
            real = np.zeros((0, E))
            rect = np.zeros(0, bool)

        # ---- ADMM
        prim = dual = 0.0
        qp_it = 0
        n_ipm = 0
        iters = 0
        status = "max_iterations"
        dist = np.full(T, np.inf)
        rho_dual = cfg.ro1 if cfg.dual_penalty == "ro1" else 1.0
        beta = 1.0
        dual_prev = math.inf
        # the certificate step of rectangle / point slots runs compiled (other polygons: the numpy code)
        fast_certificate = self.compiled and certificate and bool(rect.all())
        if n_act and not fast_certificate:
            A_rep = np.repeat(A, T, axis=0)
            real_rep = np.repeat(real, T, axis=0)
            rect_rep = np.repeat(rect, T)
        if not self._first:
            qsrc = np.full(M, -1, np.int64)
            qsrc[:n_act] = src[active]
            self._qp.warm(qsrc, matched)
        prox = 0.0
        merit_prev = math.inf
        best: _Iterate | None = None
        for k in range(cfg.max_iterations):
            P_diag, q, lo, hi = self._qp_values(
                x0, s_bar, u_bar, ref, vref, lo_u, hi_u, lam, mu, z, zeta, xi, bpt, A, bt, radii, arcs
            )
            if prox > 0.0:  # proximal (Levenberg-Marquardt) term on the controls: prox/2 |u - u_bar|^2
                P_diag[self._qp.iU : self._qp.iD] += prox
                q[self._qp.iU : self._qp.iD] -= prox * u_bar.reshape(-1)
            x_qp, it_k = self._qp.solve(P_diag, q, lo, hi)
            qp_it += it_k
            if x_qp is None:
                if k == 0:
                    return self._fail("solver_failure", x0, t_start, ob, n_act)
                break
            iters = k + 1
            u_bar = self._project(x_qp[self._qp.iU : self._qp.iD].reshape(T, 2), lo_u2, hi_u2)
            d_bar = np.maximum(x_qp[self._qp.iD : self._qp.iW], cfg.min_sd_m)
            np.minimum(d_bar, cfg.max_sd_m, out=d_bar)
            s_bar, arcs = roll(x0, u_bar, dt, cfg.dynamics)
            if n_act == 0:
                prim = dual = 0.0
                status = "solved"
                break
            # ---- (b): the dual sub-problems at the new nominal, then the multiplier updates
            if fast_certificate:
                # the certificate step compiled (_kernels.certificate_step: the numbers of the numpy code below)
                assert arcs.raw is not None
                lam_new = np.empty((n_act, T, E))
                mu_new = np.empty((n_act, T, 4))
                z_new = np.empty((n_act, T))
                zeta_new = np.empty((n_act, T))
                bpt_new = np.empty((n_act, T, 2))
                dist = np.empty(T)
                parts_k = np.empty(3)
                dual = _kernels.certificate_step(
                    verts,
                    s_bar,
                    arcs.raw,
                    self.hx,
                    self.hy,
                    radii,
                    d_bar,
                    lam,
                    mu,
                    z,
                    zeta,
                    bpt,
                    A,
                    bt,
                    self._h4,
                    beta,
                    cfg.penetration_certificate,
                    lam_new,
                    mu_new,
                    z_new,
                    zeta_new,
                    bpt_new,
                    dist,
                    parts_k,
                )
                prim = 0.0  # the alignment is imposed exactly: H = 0, xi unchanged
                zeta = zeta_new
                lam, mu, z, bpt = lam_new, mu_new, z_new, bpt_new
                merit = self._merit(s_bar, u_bar, d_bar, dist, ref, vref)
                if best is None or merit < best[0]:
                    best = _Iterate(merit, u_bar, d_bar, s_bar, lam, mu, z, zeta, xi, bpt, dist, prim, dual)
                if self.trace is not None:
                    self.trace.append((dual, prim, merit, u_bar.copy(), d_bar.copy(), tuple(parts_k.tolist())))
                if dual < cfg.tolerance and prim < cfg.tolerance:
                    status = "solved"
                    break
                if k >= 1 and dual > _CONTRACTION * dual_prev:
                    beta = max(0.5 * beta, _BETA_MIN)
                dual_prev = dual
                if merit > merit_prev + 1e-9 * (1.0 + abs(merit_prev)):
                    prox = max(4.0 * prox, _PROX0)
                merit_prev = merit
                continue
            c, s = arcs.ct, arcs.st
            kappa = (zeta - d_bar[None, :] - radii[:, None]).reshape(-1)
            sol = solve_dual(
                _to_body_steps(verts, s_bar[1:], c, s).reshape(n_act * T, E, 2),
                self.hx,
                self.hy,
                kappa,
                xi.reshape(-1, 2),
                rho_dual,
                cfg.ro2,
                certificate=certificate,
                penetration=cfg.penetration_certificate,
            )
            n_ipm += int(sol.closed_form.size - np.count_nonzero(sol.closed_form))
            dist = (sol.distance.reshape(n_act, T) - radii[:, None]).min(axis=0)
            y_world = _rotate(sol.y_body.reshape(n_act, T, 2), c, s).reshape(n_act * T, 2)
            lam_new = lambda_from_direction(y_world, A_rep, real_rep, rect_rep).reshape(n_act, T, E)
            mu_new = _split_signs(sol.q).reshape(n_act, T, 4)
            value = sol.value.reshape(n_act, T)
            bpt_new = sol.box_point.reshape(n_act, T, 2)
            # the dual residual of the undamped update (so that damping cannot fake convergence)
            g = value - radii[:, None] - d_bar[None, :]
            z_new = np.maximum(0.0, zeta + g)
            dl, dm, dz = lam_new - lam, mu_new - mu, z_new - z
            dual = float(((dl * dl).sum() + (dm * dm).sum() + (dz * dz).sum()) / n_act)
            if certificate and beta < 1.0:
                # damped: a convex combination of two certificates is a certificate (a valid, less tight
                # bound); used once the iterates stop contracting (a two-cycle of the nearest feature)
                lam_new = lam + beta * dl
                mu_new = mu + beta * dm
                bpt_new = bpt + beta * (bpt_new - bpt)
                gap = np.einsum("mek,tk->mte", A, s_bar[1:, 0:2]) - bt
                value = (lam_new * gap).sum(-1) - (mu_new * self._h4).sum(-1)
                g = value - radii[:, None] - d_bar[None, :]
                z_new = np.maximum(0.0, zeta + g)
            H = sol.alignment.reshape(n_act, T, 2)
            prim = float(np.sqrt((H * H).sum()))
            zeta = zeta + g - z_new
            xi = xi + H
            lam, mu, z, bpt = lam_new, mu_new, z_new, bpt_new
            # merit: the problem's own measure of the plan (see _merit)
            merit = self._merit(s_bar, u_bar, d_bar, dist, ref, vref)
            if best is None or merit < best[0]:
                best = _Iterate(merit, u_bar, d_bar, s_bar, lam, mu, z, zeta, xi, bpt, dist, prim, dual)
            if self.trace is not None:
                parts = ((dl * dl).sum() / n_act, (dm * dm).sum() / n_act, (dz * dz).sum() / n_act)
                self.trace.append((dual, prim, merit, u_bar.copy(), d_bar.copy(), parts))
            if dual < cfg.tolerance and prim < cfg.tolerance:
                status = "solved"
                break
            if certificate and k >= 1 and dual > _CONTRACTION * dual_prev:
                beta = max(0.5 * beta, _BETA_MIN)
            dual_prev = dual
            # the step made things worse (linearisation too far off): shorten the next one
            if merit > merit_prev + 1e-9 * (1.0 + abs(merit_prev)):
                prox = max(4.0 * prox, _PROX0)  # kept for the rest of the call: the iterations oscillate
            merit_prev = merit
        if status != "solved" and best is not None and best.u is not u_bar:
            # stopped at the cap after a worse step: return (and warm-start from) the best iterate
            u_bar, d_bar, s_bar, dist = best.u, best.d, best.s, best.dist
            lam, mu, z, zeta, xi, bpt = best.lam, best.mu, best.z, best.zeta, best.xi, best.bpt
            prim, dual = best.prim, best.dual

        # ---- keep the warm start
        self._u = u_bar
        self._d = d_bar
        if n_act:
            # the slots' centres (those of the selected obstacles unless slots were padded) and their
            # velocity over the first step (shift's first column is displacement at step 1)
            c_act = centres if n_act == n_obs else _centres(obstacles.vertices[ob], obstacles.counts[ob])
            self._store(n_act, c_act, shift[:, 0] / dt, lam, mu, z, zeta, xi, bpt)
        else:
            self._store(0, centres, centres, lam, mu, z, zeta, xi, bpt)
        self._first = False
        return RDAResult(
            status=status,
            states=s_bar,
            controls=u_bar,
            safety_distances=d_bar,
            distances=dist,
            iterations=iters,
            primal_residual=prim,
            dual_residual=dual,
            solve_time_s=time.perf_counter() - t_start,
            cost=plan_cost(cfg, s_bar, u_bar, d_bar, ref, vref),
            qp_iterations=qp_it,
            ipm_problems=n_ipm,
            slots=n_act,
            obstacle_index=ob.copy(),
            reference=ref,
        )

    # ------------------------------------------------------------------ pieces

    def _control_bounds(self, v_now: float, w_now: float) -> tuple[FloatArray, FloatArray]:
        """Box bounds of u_0..u_{T-1} (2T,), the first control tied to the executed velocity."""
        cfg = self.config
        lo = self._box_lo.copy()
        hi = self._box_hi.copy()
        if cfg.tie_first_control:
            vlo, vhi = _reachable(v_now, cfg.a_max_mps2, cfg.decel_max_mps2, cfg.dt_s)
            wlo, whi = _reachable(w_now, cfg.alpha_max_radps2, cfg.alpha_max_radps2, cfg.dt_s)
            for i, (a, b, now) in enumerate(((vlo, vhi, v_now), (wlo, whi, w_now))):
                a2, b2 = max(a, lo[i]), min(b, hi[i])
                if a2 > b2:  # the executed velocity is outside the box: its nearest admissible value
                    a2 = b2 = min(max(now, lo[i]), hi[i])
                lo[i], hi[i] = a2, b2
        return lo, hi

    def _merit(
        self, s: FloatArray, u: FloatArray, d: FloatArray, clear: FloatArray, ref: FloatArray, vref: float
    ) -> float:
        """The objective with d_t lowered to the true clearance, plus the exact penalty of the
        clearance below min_sd: the problem's own measure of a plan."""
        cfg = self.config
        viol = float(np.maximum(cfg.min_sd_m - clear, 0.0).sum())
        return plan_cost(cfg, s, u, np.minimum(d, clear), ref, vref) + cfg.exact_penalty * viol

    def _project(self, u: FloatArray, lo: FloatArray, hi: FloatArray) -> FloatArray:
        """The QP's controls made exactly feasible (OSQP meets its constraints to its tolerance):
        a forward pass clipping each control to its box and to the rate limits from the previous one
        (:func:`_kernels.project`, the same numbers as :meth:`_project_numpy`)."""
        cfg = self.config
        if not self.compiled:
            return self._project_numpy(u, lo, hi)
        out = np.empty((int(u.shape[0]), 2))
        _kernels.project(
            np.ascontiguousarray(u, dtype=float),
            lo,
            hi,
            cfg.a_max_mps2 * cfg.dt_s,
            cfg.alpha_max_radps2 * cfg.dt_s,
            out,
        )
        return out

    def _project_numpy(self, u: FloatArray, lo: FloatArray, hi: FloatArray) -> FloatArray:
        """The numpy definition of :meth:`_project`."""
        cfg = self.config
        rv, rw = cfg.a_max_mps2 * cfg.dt_s, cfg.alpha_max_radps2 * cfg.dt_s
        out = u.tolist()
        lo_l, hi_l = lo.tolist(), hi.tolist()
        pv = pw = 0.0
        for t, (v, w) in enumerate(out):
            (lv, lw), (hv, hw) = lo_l[t], hi_l[t]
            if t:
                lv, hv = max(lv, pv - rv), min(hv, pv + rv)
                lw, hw = max(lw, pw - rw), min(hw, pw + rw)
            pv = lv if v < lv else (hv if v > hv else v)
            pw = lw if w < lw else (hw if w > hw else w)
            out[t] = [pv, pw]
        return np.array(out)

    def _inherit(self, src: IntArray, n_act: int) -> tuple[FloatArray, ...]:
        """Multipliers of the active slots: inherited (shifted by one step with
        ``warm_start="matched"``) where ``src >= 0``, zeros elsewhere (fresh slots get their
        certificate afterwards)."""
        cfg = self.config
        T, E = cfg.horizon, cfg.max_edges
        sl = self._slots
        lam = np.zeros((n_act, T, E))
        mu = np.zeros((n_act, T, 4))
        z = np.zeros((n_act, T))
        zeta = np.zeros((n_act, T))
        xi = np.zeros((n_act, T, 2))
        bpt = np.zeros((n_act, T, 2))
        keep = src >= 0
        if keep.any():
            j = src[keep]
            order = np.concatenate([np.arange(1, T), [T - 1]]) if cfg.warm_start == "matched" else np.arange(T)
            lam[keep] = sl.lam[j][:, order]
            mu[keep] = sl.mu[j][:, order]
            z[keep] = sl.z[j][:, order]
            zeta[keep] = sl.zeta[j][:, order]
            xi[keep] = sl.xi[j][:, order]
            bpt[keep] = sl.bpt[j][:, order]
        return lam, mu, z, zeta, xi, bpt

    def _store(
        self,
        n_act: int,
        centres: FloatArray,
        velocities: FloatArray,
        lam: FloatArray,
        mu: FloatArray,
        z: FloatArray,
        zeta: FloatArray,
        xi: FloatArray,
        bpt: FloatArray,
    ) -> None:
        """Keep the multipliers of the active slots (the first ``n_act``: slots are filled in order)
        with their obstacles' centres and velocities (n_act, 2) for the next call's matching."""
        sl = self._slots
        for arr, new in ((sl.lam, lam), (sl.mu, mu), (sl.z, z), (sl.zeta, zeta), (sl.xi, xi), (sl.bpt, bpt)):
            arr[:n_act] = new
            arr[n_act:] = 0.0
        sl.used[:n_act] = True
        sl.used[n_act:] = False
        if n_act:
            sl.centre[:n_act] = centres
            sl.velocity[:n_act] = velocities

    def _qp_values(
        self,
        x0: FloatArray,
        s_bar: FloatArray,
        u_bar: FloatArray,
        ref: FloatArray,
        vref: float,
        lo_u: FloatArray,
        hi_u: FloatArray,
        lam: FloatArray,
        mu: FloatArray,
        z: FloatArray,
        zeta: FloatArray,
        xi: FloatArray,
        bpt: FloatArray,
        A: FloatArray,
        bt: FloatArray,
        radii: FloatArray,
        arcs: _Arcs | None = None,
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """P (diagonal), q, l, u of the state/control QP at the nominal (s_bar, u_bar) (``arcs``:
        those of the roll-out that made s_bar); the constraint matrix values are written into the
        QP's data array. The certificate dual step of the accelerated variant (the default) is
        computed by :func:`_kernels.qp_values`, the same numbers as :meth:`_qp_values_numpy`."""
        cfg = self.config
        raw = None if arcs is None else arcs.raw
        if self.compiled and cfg.dual_step == "certificate" and cfg.accelerated and raw is not None:
            qp = self._qp
            P = self._P0.copy()
            q = self._q0.copy()
            lo = self._lo0.copy()
            hi = self._hi0.copy()
            done = _kernels.qp_values(
                x0,
                s_bar,
                u_bar,
                raw,
                ref,
                vref,
                lo_u,
                hi_u,
                lam,
                zeta,
                bpt,
                A,
                bt,
                radii,
                self._cb,
                cfg.dt_s,
                cfg.dynamics == "exact",
                cfg.ws,
                cfg.wu,
                cfg.exact_penalty,
                cfg.max_obstacles,
                _TIE_M,
                _ARGSORT4,
                self._qp_off,
                qp.e_th,
                qp.e_v,
                qp.e_w,
                qp.e_cx,
                qp.e_cy,
                qp.e_cth,
                qp.e_cd,
                q,
                lo,
                hi,
                qp.data,
                self._wv,
            )
            if done:
                if self.extra_cost is not None:
                    T = cfg.horizon
                    grad, curv = self.extra_cost(s_bar[1:, 0:2])
                    curv = np.maximum(np.asarray(curv, float), 0.0)
                    P[0 : 3 * T : 3] += curv
                    P[1 : 3 * T : 3] += curv
                    q[0 : 3 * T : 3] += grad[:, 0] - curv * s_bar[1:, 0]
                    q[1 : 3 * T : 3] += grad[:, 1] - curv * s_bar[1:, 1]
                return P, q, lo, hi
        return self._qp_values_numpy(
            x0, s_bar, u_bar, ref, vref, lo_u, hi_u, lam, mu, z, zeta, xi, bpt, A, bt, radii, arcs
        )

    def _qp_values_numpy(
        self,
        x0: FloatArray,
        s_bar: FloatArray,
        u_bar: FloatArray,
        ref: FloatArray,
        vref: float,
        lo_u: FloatArray,
        hi_u: FloatArray,
        lam: FloatArray,
        mu: FloatArray,
        z: FloatArray,
        zeta: FloatArray,
        xi: FloatArray,
        bpt: FloatArray,
        A: FloatArray,
        bt: FloatArray,
        radii: FloatArray,
        arcs: _Arcs | None = None,
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """The numpy definition of :meth:`_qp_values` (every variant)."""
        cfg = self.config
        qp = self._qp
        T, M = cfg.horizon, cfg.max_obstacles
        dt = cfg.dt_s
        n_act = int(lam.shape[0])
        P = self._P0.copy()
        q = self._q0.copy()
        np.multiply(-2.0 * cfg.ws, ref[1:].reshape(-1), out=q[: 3 * T])
        q[qp.iU : qp.iD : 2] = -2.0 * cfg.wu * vref
        if self.extra_cost is not None:
            grad, curv = self.extra_cost(s_bar[1:, 0:2])
            curv = np.maximum(np.asarray(curv, float), 0.0)
            P[0 : 3 * T : 3] += curv
            P[1 : 3 * T : 3] += curv
            q[0 : 3 * T : 3] += grad[:, 0] - curv * s_bar[1:, 0]
            q[1 : 3 * T : 3] += grad[:, 1] - curv * s_bar[1:, 1]
        # dynamics, linearised at the nominal
        J, const = _linearise(s_bar, u_bar, dt, cfg.dynamics, arcs)
        data = qp.data
        data[qp.e_th] = -J[1:, :, 0].reshape(-1)
        data[qp.e_v] = -J[:, :, 1].reshape(-1)
        wv = self._wv
        np.negative(J[:, :, 2], out=wv[:, 0:2])
        data[qp.e_w] = wv.reshape(-1)
        lo = self._lo0.copy()
        hi = self._hi0.copy()
        rhs = lo[: 3 * T].reshape(T, 3)  # the dynamics rows' right-hand side (zeros where nothing is added)
        rhs[:, 0:2] = const
        rhs[0, 0:2] += x0[0:2] + J[0, :, 0] * x0[2]
        rhs[0, 2] = x0[2]
        hi[: 3 * T] = lo[: 3 * T]
        lo[qp.r_box_u : qp.r_box_u + 2 * T] = lo_u
        hi[qp.r_box_u : qp.r_box_u + 2 * T] = hi_u
        # the slack rows (w >= 0) and the coupling rows (w >= -(I - r - d + zeta))
        na = n_act * T
        nr = _ROWS * M * T
        cx = np.zeros((_ROWS, M * T))
        cy = np.zeros((_ROWS, M * T))
        cth = np.zeros((_ROWS, M * T))
        cd = np.zeros((_ROWS, M * T))
        r0 = qp.r_cpl
        if n_act:
            y = np.einsum("mte,mek->mtk", lam, A)  # (Ma, T, 2) world: the separating direction
            lb = (lam * bt).sum(-1)  # lambda^T b_t: the obstacle's support along it
            th = s_bar[1:, 2]
            c, s = (np.cos(th), np.sin(th)) if arcs is None else (arcs.ct, arcs.st)
            yx, yy = y[..., 0], y[..., 1]
            lo_c = np.full((_ROWS, M * T), -np.inf)
            if cfg.dual_step == "certificate" and cfg.accelerated:
                # row 0: the certificate's bound, its rotation term from the robot's closest point b (body
                # frame), which moves by R'(theta) b: the exact first-order distance. Row 1: where a second
                # corner is nearly as close along y (a face parallel to the obstacle's: the closest point can
                # jump between the two corners as the robot turns), that corner's bound too, so that turning
                # either way is seen
                base = lb + radii[:, None] - zeta  # (Ma, T)
                bx, by = bpt[..., 0], bpt[..., 1]
                pb = yx * (c * bx - s * by) + yy * (s * bx + c * by)  # y . R(theta) b
                db = yx * (-s * bx - c * by) + yy * (c * bx - s * by)  # y . R'(theta) b
                cx[0, :na] = yx.reshape(-1)
                cy[0, :na] = yy.reshape(-1)
                cd[0, :na] = -1.0
                cth[0, :na] = db.reshape(-1)
                lo_c[0, :na] = (base - pb + db * th[None, :]).reshape(-1)
                cb = self._cb  # (4, 2) the robot's corners
                ox = c[:, None] * cb[None, :, 0] - s[:, None] * cb[None, :, 1]  # (T, 4) world offsets R c
                oy = s[:, None] * cb[None, :, 0] + c[:, None] * cb[None, :, 1]
                proj = yx[..., None] * ox[None] + yy[..., None] * oy[None]  # (Ma, T, 4)
                der = -yx[..., None] * oy[None] + yy[..., None] * ox[None]  # y . R'(theta) c
                # the two nearest corners (argsort's order, ties included), read by flat index
                order = np.argsort(proj, axis=-1)[..., :2].reshape(na, 2) + self._four[:na, None]
                pflat = proj.reshape(-1)
                p0, p1 = pflat[order[:, 0]], pflat[order[:, 1]]
                d1 = der.reshape(-1)[order[:, 1]]
                tie = p1 - p0 < _TIE_M  # two corners of one face
                cx[1, :na] = np.where(tie, yx.reshape(-1), 0.0)
                cy[1, :na] = np.where(tie, yy.reshape(-1), 0.0)
                cd[1, :na] = np.where(tie, -1.0, 0.0)
                cth[1, :na] = np.where(tie, d1, 0.0)
                lo_c[1, :na] = np.where(tie, base.reshape(-1) - p1 + d1 * np.tile(th, n_act), -np.inf)
                q[qp.iW : qp.iW + na] = cfg.exact_penalty
                lo[qp.r_w : qp.r_w + na] = 0.0
            else:
                # RDA's single row with the robot multipliers mu fixed (the rotation enters through H)
                off = lb + (mu * self._h4).sum(-1) + radii[:, None] - zeta  # (Ma, T)
                cx[0, :na] = yx.reshape(-1)
                cy[0, :na] = yy.reshape(-1)
                cd[0, :na] = -1.0
                if cfg.accelerated:
                    q[qp.iW : qp.iW + na] = cfg.exact_penalty
                    lo[qp.r_w : qp.r_w + na] = 0.0
                    lo_c[0, :na] = off.reshape(-1)
                else:  # w = -(I - r - d - z + zeta): the full square
                    lo_c[0, :na] = (off + z).reshape(-1)
                    hi[r0 : r0 + na] = lo_c[0, :na]
            lo[r0 : r0 + nr] = lo_c.reshape(-1)
            if cfg.dual_step == "admm":
                # alignment: H = G^T mu + R(theta)^T y + xi, linearised in theta_t
                h1x = -s * yx + c * yy
                h1y = -c * yx - s * yy
                h0x = mu[..., 0] - mu[..., 2] + c * yx + s * yy + xi[..., 0] - h1x * th
                h0y = mu[..., 1] - mu[..., 3] - s * yx + c * yy + xi[..., 1] - h1y * th
                P[2 : 3 * T : 3] += cfg.ro2 * (h1x * h1x + h1y * h1y).sum(0)
                q[2 : 3 * T : 3] += cfg.ro2 * (h0x * h1x + h0y * h1y).sum(0)
        data[qp.e_cx] = cx.reshape(-1)
        data[qp.e_cy] = cy.reshape(-1)
        data[qp.e_cth] = cth.reshape(-1)
        data[qp.e_cd] = cd.reshape(-1)
        return P, q, lo, hi

    def _fail(self, status: str, x0: FloatArray, t_start: float, idx: IntArray, n_slots: int) -> RDAResult:
        cfg = self.config
        T = cfg.horizon
        u = np.zeros((T, 2))
        self._u = u
        return RDAResult(
            status=status,
            states=rollout(x0, u, cfg.dt_s, cfg.dynamics),
            controls=u,
            safety_distances=np.full(T, cfg.min_sd_m),
            distances=np.full(T, np.nan),
            iterations=0,
            primal_residual=math.inf,
            dual_residual=math.inf,
            solve_time_s=time.perf_counter() - t_start,
            cost=math.nan,
            slots=n_slots,
            obstacle_index=np.asarray(idx, np.int64).copy(),
        )


_WARMED = False


def _warm_up(config: RDAConfig) -> None:
    """Once per process: compile every kernel (or load it from numba's cache) by solving a fixed
    scene (rotated boxes and moving disks) with a solver of ``config``, so that no ``plan()`` pays
    for a compilation."""
    global _WARMED
    if _WARMED:
        return
    _WARMED = True
    _kernels.warm_up()
    # the given configuration, and the kernel paths of the defaults (certificate dual step,
    # accelerated, rectangles), which a released configuration does not take
    compiled = replace(config, dual_step="certificate", accelerated=True, max_edges=4)
    for cfg in (config, compiled):
        _warm_up_solve(RDASolver(cfg))


def _warm_up_solve(solver: RDASolver) -> None:
    config = solver.config
    c, s = math.cos(0.4), math.sin(0.4)
    box = np.array([[-0.3, -0.2], [0.3, -0.2], [0.3, 0.2], [-0.3, 0.2]])
    boxes = [np.array([1.5, 0.4]) + box @ np.array([[c, s], [-s, c]]), np.array([2.5, -0.8]) + box]
    obstacles = RDAObstacles.concat(
        RDAObstacles.from_polygons(boxes, max_edges=config.max_edges),
        RDAObstacles.from_disks(
            np.array([[1.2, -0.6], [2.0, 1.0]]), 0.3, np.array([[0.0, 0.5], [-0.4, 0.0]]), max_edges=config.max_edges
        ),
    )
    state, goal = np.zeros(3), np.array([4.0, 0.0, 0.0])
    for _ in range(3):
        res = solver.solve(state, goal, obstacles, velocity=(0.5, 0.0))
        if not res.ok:
            break
        state = res.states[1]


def _is_rectangle(A: FloatArray, real: FloatArray) -> FloatArray:
    """Rows whose four normals are (n, n', -n, -n') with n' = left normal of n (K,)."""
    if A.shape[1] < 4:
        return np.zeros(A.shape[0], bool)
    n0, n1, n2, n3 = A[:, 0], A[:, 1], A[:, 2], A[:, 3]
    ok = (real[:, :4] > 0).all(axis=1) & ((real[:, 4:] == 0).all(axis=1) if A.shape[1] > 4 else True)
    ok &= np.abs(n0 + n2).max(axis=1) < 1e-9
    ok &= np.abs(n1 + n3).max(axis=1) < 1e-9
    ok &= np.abs(n1[:, 0] + n0[:, 1]) < 1e-9
    ok &= np.abs(n1[:, 1] - n0[:, 0]) < 1e-9
    return ok


def _reachable(prev: float, accel: float, decel: float, dt: float) -> tuple[float, float]:
    """Velocities reachable in ``dt`` from ``prev`` (the simulator's rule: speeding up at
    ``accel``, braking at ``decel``, crossing zero brakes first)."""
    if prev >= 0.0:
        hi = prev + accel * dt
        t_stop = prev / decel
        lo = prev - decel * dt if t_stop >= dt else -accel * (dt - t_stop)
    else:
        lo = prev - accel * dt
        t_stop = -prev / decel
        hi = prev + decel * dt if t_stop >= dt else accel * (dt - t_stop)
    return lo, hi


def _rotate(y: FloatArray, c: FloatArray, s: FloatArray) -> FloatArray:
    """Body-frame vectors y (..., 2) rotated into the world by the headings of cosine ``c`` and sine
    ``s`` (broadcast against y's leading shape)."""
    out = np.empty(y.shape)
    y0, y1 = y[..., 0], y[..., 1]
    np.multiply(c, y0, out=out[..., 0])
    out[..., 0] -= s * y1
    np.multiply(s, y0, out=out[..., 1])
    out[..., 1] += c * y1
    return out


def _to_body_steps(verts: FloatArray, poses: FloatArray, c: FloatArray, s: FloatArray) -> FloatArray:
    """:func:`~followbench_planners.mpc.geometry.to_body` of every slot's vertices at each step
    (M, T, E, 2) in the frame of that step's pose (T, 3) with the pose's heading cosine and sine
    ``c``, ``s`` (T,): the same numbers, the trigonometry done once per step instead of per slot."""
    dx = verts[..., 0] - poses[None, :, None, 0]
    dy = verts[..., 1] - poses[None, :, None, 1]
    cc, ss = c[None, :, None], s[None, :, None]
    out = np.empty(verts.shape)
    np.multiply(cc, dx, out=out[..., 0])
    out[..., 0] += ss * dy
    np.multiply(-ss, dx, out=out[..., 1])
    out[..., 1] += cc * dy
    return out


def _split_signs(q: FloatArray) -> FloatArray:
    """(max(q, 0), max(-q, 0)) side by side (N, 4) of q (N, 2): the robot multipliers of G^T mu = q."""
    out = np.empty((q.shape[0], 4))
    np.maximum(q, 0.0, out=out[:, 0:2])
    np.maximum(-q, 0.0, out=out[:, 2:4])
    return out


def _centres(verts: FloatArray, counts: IntArray) -> FloatArray:
    """Mean of the real vertices (K, 2)."""
    e = int(verts.shape[1])
    mask = np.arange(e)[None, :] < np.asarray(counts)[:, None]
    return (verts * mask[..., None]).sum(1) / np.maximum(mask.sum(1), 1)[:, None]
