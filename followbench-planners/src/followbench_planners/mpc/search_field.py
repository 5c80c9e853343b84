"""RPF-Search's dynamic search field (Ye et al. 2025), as the released MPC w/ DS uses it:
where to go when the target has been lost behind an occluder.

Released: MedlarTea/follow-bench ``socialRPF/example/robot_person_following/rda_dyna_search_planner_diff.py``
(``select_overtake_pose``, ``select_fluidfollowing_pose``) and ``global_params.py``
(``generateSamplePoints_korobov_lattice``, gamma 0.1, sigma 1.0). All candidates are evaluated
at once (numpy; the viewing triangles' overlaps by :func:`triangle_overlap`).

* **Lattice** (:func:`half_disk_lattice`): ``n`` Korobov-lattice points (generator (1, 7):
  ``u_k = (k a mod n) / n``, k = 1..n) mapped to a half-disk of radii [r_in, r_out] centred at
  ``centre``, facing along ``centre - origin`` (area-uniform radius, angle over pi). Deterministic.
* **Overtaking field** (:func:`overtake`): the occluder is the tracked visible person nearest to
  the segment robot -> fake target (its projection inside the segment); 20 candidates in the
  half-disk [0.5, 3.0] m beyond the occluder. A candidate is rejected when occupied, when the
  overlap (IoU) of its viewing triangles toward the fake target and toward the occluder (the
  tangents to a disk of the target's radius) exceeds 0.3, or when its cost exceeds delta_c = 3.5;
  cost = repulsion from the occluder's predicted positions, (1/d - 1/d_max)/d^2 for d < d_max =
  2 m, + |candidate - robot| / (1 - IoU). The cheapest wins, facing the fake target.
* **Fluid-following field** (:func:`fluid`), when no candidate survives: 30 candidates in the
  half-disk [0, 2.5] m around robot + 0.5 m along the search direction; density rho(x) = sum
  exp(-|x - p_h|^2 / 2 sigma^2) / (2 pi sigma^2) of the visible people (sigma 1.0), velocity field
  v(x) = the exp(-gamma |x - p_h|^2)-weighted mean of their velocities (gamma 0.1);
  cost = max(rho, 0.1) gamma max(|v_robot - v(x)|, 0.1) max(1.5, |x - p_robot|); the cheapest
  wins, facing along robot -> it.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from followbench.types import FloatArray

BoolArray = npt.NDArray[np.bool_]

__all__ = [
    "FieldChoice",
    "find_occluder",
    "fluid",
    "half_disk_lattice",
    "occupied",
    "overtake",
    "triangle_overlap",
    "viewing_triangles",
]


@dataclass(frozen=True, slots=True, kw_only=True)
class FieldChoice:
    """A search-field decision: ``point`` (2,) and ``yaw`` (rad) of the chosen pose (``None``
    when no candidate survived), its ``cost``, the ``candidates`` (n, 2), their ``costs`` (n,)
    (``inf`` where rejected) and ``occluder`` (the index in the people arrays, or -1)."""

    point: FloatArray | None
    yaw: float
    cost: float
    candidates: FloatArray
    costs: FloatArray
    occluder: int = -1


def half_disk_lattice(
    origin: FloatArray, centre: FloatArray, r_in: float, r_out: float, n: int, a: tuple[int, int] = (1, 7)
) -> FloatArray:
    """``n`` Korobov-lattice points (n, 2) in the half-disk of radii [r_in, r_out] around
    ``centre``, on the side facing away from ``origin`` (released
    ``generateSamplePoints_korobov_lattice(origin, centre, r_in, r_out, n)``)."""
    k = np.arange(1, n + 1)
    u = (np.outer(k, np.asarray(a)) % n) / n  # (n, 2) in [0, 1)
    radii = np.sqrt(r_in * r_in + (r_out * r_out - r_in * r_in) * u[:, 0])
    d = np.asarray(centre, float) - np.asarray(origin, float)
    ang = math.pi * u[:, 1] + (math.atan2(d[1], d[0]) - 0.5 * math.pi)
    return np.column_stack((centre[0] + radii * np.cos(ang), centre[1] + radii * np.sin(ang)))


def occupied(samples: FloatArray, points: FloatArray, rects: FloatArray, clearance: float) -> BoolArray:
    """Whether each sample (n, 2) is within ``clearance`` of a scan point (M, 2) or inside /
    within ``clearance`` of an obstacle rectangle (K, 4, 2): the local occupancy test (the
    released one read the sample's 0.1 m cell of the LiDAR's local map)."""
    s = np.asarray(samples, float)
    occ = np.zeros(s.shape[0], bool)
    if points.shape[0]:
        d2 = ((s[:, None, :] - points[None, :, :]) ** 2).sum(-1)
        occ |= d2.min(axis=1) < clearance * clearance
    if rects.shape[0]:
        o, u, v = rects[:, 0], rects[:, 1] - rects[:, 0], rects[:, 3] - rects[:, 0]
        rel = s[:, None, :] - o[None]  # (n, K, 2)
        su = np.clip((rel * u[None]).sum(-1) / np.maximum((u * u).sum(-1), 1e-300), 0.0, 1.0)
        sv = np.clip((rel * v[None]).sum(-1) / np.maximum((v * v).sum(-1), 1e-300), 0.0, 1.0)
        q = o[None] + su[..., None] * u[None] + sv[..., None] * v[None]
        occ |= (((s[:, None, :] - q) ** 2).sum(-1) < clearance * clearance).any(axis=1)
    return occ


def find_occluder(robot: FloatArray, fake_target: FloatArray, positions: FloatArray, tracked: BoolArray) -> int:
    """Index of the tracked person (``tracked`` (N,) bool) nearest to the segment robot ->
    fake target among those whose projection falls inside it (released ``find_occluder``), -1
    if none."""
    line = np.asarray(fake_target, float) - robot
    L = float(np.hypot(*line))
    if L == 0.0 or positions.shape[0] == 0:
        return -1
    u = line / L
    rel = positions - robot
    along = rel @ u
    perp = np.abs(rel[:, 0] * u[1] - rel[:, 1] * u[0])
    ok = tracked & (along >= 0.0) & (along <= L)
    if not ok.any():
        return -1
    perp = np.where(ok, perp, np.inf)
    return int(perp.argmin())


def viewing_triangles(samples: FloatArray, centre: FloatArray, radius: float) -> tuple[FloatArray, BoolArray]:
    """The triangles (sample, tangent point 1, tangent point 2) (n, 3, 2) from each sample
    (n, 2) to the disk (``centre``, ``radius``), and the mask of valid ones (False where the
    sample is inside the disk; its triangle is then degenerate) (released ``get_triangle``)."""
    d = np.asarray(centre, float)[None, :] - samples
    D = np.hypot(d[:, 0], d[:, 1])
    valid = radius < D
    Ds = np.where(valid, D, 1.0)
    dh = d / Ds[:, None]
    nh = np.column_stack((-dh[:, 1], dh[:, 0]))
    th = np.arcsin(np.minimum(radius / Ds, 1.0))
    c, s = np.cos(th)[:, None], np.sin(th)[:, None]
    v1 = c * dh + s * nh
    v2 = c * dh - s * nh
    t1 = centre - radius * np.column_stack((-v1[:, 1], v1[:, 0]))
    t2 = centre + radius * np.column_stack((-v2[:, 1], v2[:, 0]))
    tri = np.stack([samples, t1, t2], axis=1)
    tri[~valid] = samples[~valid, None, :]
    return tri, valid


def _cross(ax: FloatArray, ay: FloatArray, bx: FloatArray, by: FloatArray) -> FloatArray:
    return ax * by - ay * bx


def triangle_overlap(a: FloatArray, b: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Intersection and union areas (n,) of the triangle pairs ``a``, ``b`` (n, 3, 2) (either
    orientation). The intersection of two convex polygons is the convex polygon whose vertices
    are among: each one's vertices inside the other and the 9 edge crossings; those (at most
    15) candidates are ordered by angle about their mean and summed by the shoelace formula,
    all pairs at once. Exact up to rounding (checked against shapely in the tests)."""
    n = a.shape[0]

    def signed_area(t: FloatArray) -> FloatArray:
        e1, e2 = t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]
        return 0.5 * _cross(e1[:, 0], e1[:, 1], e2[:, 0], e2[:, 1])

    def inside(p: FloatArray, t: FloatArray, orient: FloatArray) -> BoolArray:
        """Points p (n, k, 2) in the triangles t (n, 3, 2) (boundary included)."""
        ok = np.ones(p.shape[:2], bool)
        for i in range(3):
            o, e = t[:, i], t[:, (i + 1) % 3] - t[:, i]
            c = _cross(e[:, None, 0], e[:, None, 1], p[..., 0] - o[:, None, 0], p[..., 1] - o[:, None, 1])
            ok &= c * orient[:, None] >= -1e-12
        return ok

    sa, sb = signed_area(a), signed_area(b)
    oa, ob = np.sign(sa), np.sign(sb)
    # edge crossings: edge i of a (p + t r) with edge j of b (q + u s)
    p = a[:, :, None, :]
    r = (np.roll(a, -1, axis=1) - a)[:, :, None, :]
    q = b[:, None, :, :]
    s_ = (np.roll(b, -1, axis=1) - b)[:, None, :, :]
    den = _cross(r[..., 0], r[..., 1], s_[..., 0], s_[..., 1])  # (n, 3, 3)
    qp = q - p
    safe = np.where(np.abs(den) > 1e-15, den, 1.0)
    t = _cross(qp[..., 0], qp[..., 1], s_[..., 0], s_[..., 1]) / safe
    u = _cross(qp[..., 0], qp[..., 1], r[..., 0], r[..., 1]) / safe
    hit = (np.abs(den) > 1e-15) & (t >= 0.0) & (t <= 1.0) & (u >= 0.0) & (u <= 1.0)
    x = (p + t[..., None] * r).reshape(n, 9, 2)
    pts = np.concatenate([a, b, x], axis=1)  # (n, 15, 2)
    keep = np.concatenate(
        [inside(a, b, ob) & (ob != 0)[:, None], inside(b, a, oa) & (oa != 0)[:, None], hit.reshape(n, 9)], axis=1
    )
    k = keep.sum(1)
    cnt = np.maximum(k, 1)[:, None]
    mid = (pts * keep[..., None]).sum(1) / cnt
    ang = np.where(keep, np.arctan2(pts[..., 1] - mid[:, None, 1], pts[..., 0] - mid[:, None, 0]), np.inf)
    order = np.argsort(ang, axis=1, kind="stable")
    srt = np.take_along_axis(pts, order[..., None], axis=1)
    first = srt[:, :1, :]
    srt = np.where(np.take_along_axis(keep, order, axis=1)[..., None], srt, first)  # unused: the first point
    nxt = np.roll(srt, -1, axis=1)
    inter = 0.5 * np.abs(_cross(srt[..., 0], srt[..., 1], nxt[..., 0], nxt[..., 1]).sum(1))
    inter = np.where(k >= 3, inter, 0.0)
    union = np.abs(sa) + np.abs(sb) - inter
    return inter, union


def overtake(
    robot: FloatArray,
    fake_target: FloatArray,
    occluder_now: FloatArray,
    occluder_future: FloatArray,
    target_radius: float,
    is_occupied: Callable[[FloatArray], BoolArray] | None = None,
    *,
    n: int = 20,
    r_in: float = 0.5,
    r_out: float = 3.0,
    iou_threshold: float = 0.3,
    cost_threshold: float = 3.5,
    repulse_range_m: float = 2.0,
) -> FieldChoice:
    """The overtaking field (see the module docstring). ``occluder_now`` (2,): its last
    position; ``occluder_future`` (H, 2): its predicted positions; ``is_occupied``: the
    occupancy test of candidates (n, 2) -> (n,) bool (``None``: none)."""
    samples = half_disk_lattice(robot, occluder_now, r_in, r_out, n)
    costs = np.full(n, np.inf)
    ok = np.ones(n, bool) if is_occupied is None else ~np.asarray(is_occupied(samples), bool)
    # repulsion from the occluder's predicted positions
    fut = np.asarray(occluder_future, float).reshape(-1, 2)
    dmin = np.sqrt(((samples[:, None, :] - fut[None]) ** 2).sum(-1).min(axis=1))
    dsafe = np.maximum(dmin, 1e-9)
    repulse = np.where(dmin > repulse_range_m, 0.0, (1.0 / dsafe - 1.0 / repulse_range_m) / dsafe**2)
    # the viewing triangles toward the fake target and toward the occluder (its first prediction)
    tri_t, ok_t = viewing_triangles(samples, np.asarray(fake_target, float), target_radius)
    tri_o, ok_o = viewing_triangles(samples, fut[0], target_radius)
    ok &= ok_t & ok_o
    iou = np.zeros(n)
    if ok.any():
        inter, union = triangle_overlap(tri_t[ok], tri_o[ok])
        iou[ok] = np.where(union > 0, inter / np.where(union > 0, union, 1.0), 0.0)
    ok &= iou <= iou_threshold
    attract = np.hypot(*(samples - robot).T) / np.maximum(1.0 - iou, 1e-9)
    total = repulse + attract
    ok &= total <= cost_threshold
    costs[ok] = total[ok]
    if not ok.any():
        return FieldChoice(point=None, yaw=0.0, cost=math.inf, candidates=samples, costs=costs)
    i = int(costs.argmin())
    p = samples[i]
    yaw = math.atan2(float(fake_target[1] - p[1]), float(fake_target[0] - p[0]))
    return FieldChoice(point=p.copy(), yaw=yaw, cost=float(costs[i]), candidates=samples, costs=costs)


def fluid(
    robot: FloatArray,
    robot_velocity: FloatArray,
    direction: FloatArray,
    positions: FloatArray,
    velocities: FloatArray,
    *,
    n: int = 30,
    r_out: float = 2.5,
    sigma: float = 1.0,
    gamma: float = 0.1,
) -> FieldChoice:
    """The fluid-following field (see the module docstring): ``direction`` the search
    direction, ``positions``/``velocities`` (N, 2) the visible people."""
    dvec = np.asarray(direction, float)
    dn = float(np.hypot(*dvec))
    u = dvec / dn if dn > 0 else np.array([1.0, 0.0])
    samples = half_disk_lattice(robot, robot + 0.5 * u, 0.0, r_out, n)
    pos = np.asarray(positions, float).reshape(-1, 2)
    vel = np.asarray(velocities, float).reshape(-1, 2)
    if pos.shape[0]:
        d2 = ((samples[:, None, :] - pos[None]) ** 2).sum(-1)  # (n, N)
        rho = np.exp(-d2 / (2.0 * sigma * sigma)).sum(1) / (2.0 * math.pi * sigma * sigma)
        w = np.exp(-gamma * d2)
        ws = w.sum(1)
        vfield = np.where(ws[:, None] > 0, (w @ vel) / np.where(ws > 0, ws, 1.0)[:, None], 0.0)
    else:
        rho = np.zeros(n)
        vfield = np.zeros((n, 2))
    vdiff = np.hypot(*(np.asarray(robot_velocity, float)[None, :] - vfield).T)
    dist = np.hypot(*(samples - robot).T)
    costs = np.maximum(rho, 0.1) * gamma * np.maximum(vdiff, 0.1) * np.maximum(1.5, dist)
    i = int(costs.argmin())
    p = samples[i]
    yaw = math.atan2(float(p[1] - robot[1]), float(p[0] - robot[0]))
    return FieldChoice(point=p.copy(), yaw=yaw, cost=float(costs[i]), candidates=samples, costs=costs)
