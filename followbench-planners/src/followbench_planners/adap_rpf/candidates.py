"""Adap-RPF's adaptive following point: quasi-random candidates round the target, scored
for reachability, visibility and social cost (numpy, vectorised over the candidates).

Released (MedlarTea/follow-bench, ``socialRPF/Adap_RPF/adaptive_goal_generation.py``,
``select_takeover_pose``):

* 50 Sobol points (``sobol_seq.i4_sobol_generate``, unscrambled: the same 50 points every
  time) mapped to the half annulus 0.8..3.0 m behind the target, uniform in area
  (``r = sqrt(r_in^2 + (r_out^2 - r_in^2) u)``, angle ``heading + pi/2 + pi v``): the target's
  personal (up to 1.2 m) and social zones;
* a candidate on an occupied local-map cell is dropped; the others cost
  ``10 (|c - target| - 1.5)^2 + 1.0 social + 10 occlusion + 0.5 |c - robot| + 1.0 |c - goal|``,
  where the target and the humans are taken at their predicted positions when the robot
  would arrive (``|c - robot| / 1.0 m/s``); social = ``((2.5 - d) / (2.5 d))^2`` for the nearest
  predicted human within 2.5 m; occlusion = the mean, over *all* humans, of the IoU between
  the target's and each human's bounding box in a 360-degree image taken from the candidate;
* the cheapest candidate below 1000 is the new following point.

Here (defaults = ours, the released variant selectable):

* the Sobol sequence is scrambled (``scipy.stats.qmc.Sobol``, seeded from the planner's
  generator): a fresh, still low-discrepancy, set every time (``scramble=false``: the
  released fixed points, which are scipy's unscrambled sequence from its second point on);
* the half annulus is centred on the configured following bearing (back, left, right),
  not always behind;
* feasibility: clearance from every obstacle point at least ``clearance_m``, and inside the
  free space the LiDAR saw from the robot (:func:`free_ranges`): a candidate behind or inside
  an obstacle, as far as the scan can tell, is unreachable;
* visibility (:func:`visible_fraction`): the fraction of rays from the candidate across the
  target's disk that no human disk and no obstacle edge blocks; its cost is ``1 - fraction``.
  The released IoU (:func:`released_occlusion`) ignores depth (a person behind the target
  "occludes" it), ignores walls, and is diluted by the crowd size.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.stats import qmc

from followbench.types import BoolArray, FloatArray, LidarScan, People, Person, RobotState

__all__ = [
    "CandidateScores",
    "SobolStream",
    "free_ranges",
    "linked_segments",
    "obstacle_ranges",
    "released_occlusion",
    "score_candidates",
    "segments_cross",
    "sobol_unit",
    "visible_fraction",
    "zone_points",
]

#: Cost at and above which a candidate is never chosen (released ``min_cost = 1000``).
REJECT_COST = 1000.0


def sobol_unit(n: int, rng: np.random.Generator | None, scramble: bool = True) -> FloatArray:
    """``n`` 2D Sobol points in [0, 1)^2.

    ``scramble``: Owen-scrambled with a fresh seed from ``rng`` (the first ``n`` points of a
    2^m set, m = ceil(log2 n), so scipy's balance warning never fires). Unscrambled: the
    released ``sobol_seq.i4_sobol_generate(2, n)``, i.e. the plain sequence without its first
    point (0, 0)."""
    if n < 1:
        return np.zeros((0, 2))
    if scramble:
        m = max(0, math.ceil(math.log2(n)))
        return qmc.Sobol(2, scramble=True, seed=rng).random_base2(m)[:n]
    m = math.ceil(math.log2(n + 1))
    return qmc.Sobol(2, scramble=False).random_base2(m)[1 : n + 1]


class SobolStream:
    """Successive 2D Sobol point sets for the candidates.

    Scrambled (``scramble``): one Owen-scrambled sequence seeded from ``rng``, consumed in
    blocks of 2^m >= n points (each block a net of its own, so every draw is a fresh,
    balanced set; the first ``n`` of the block are used). Unscrambled: the released fixed
    points (:func:`sobol_unit`), the same every draw."""

    def __init__(self, n: int, rng: np.random.Generator | None, scramble: bool = True) -> None:
        self.n = int(n)
        self.scramble = bool(scramble)
        self._m = max(0, math.ceil(math.log2(max(self.n, 1))))
        self._engine = qmc.Sobol(2, scramble=True, seed=rng) if self.scramble else None
        self._fixed = None if self.scramble else sobol_unit(self.n, None, scramble=False)
        self._draws = 0

    def draw(self) -> FloatArray:
        if self._engine is None:
            assert self._fixed is not None
            return self._fixed
        self._draws += 1
        if self._draws * (1 << self._m) > (1 << 30):  # scipy's Sobol holds 2^30 points: scramble afresh
            self._engine = qmc.Sobol(2, scramble=True, seed=int(self._engine.rng.integers(2**62)))
            self._draws = 1
        return self._engine.random(1 << self._m)[: self.n]


def zone_points(unit: FloatArray, centre: FloatArray, bearing: float, r_in: float, r_out: float) -> FloatArray:
    """Map unit points (n, 2) to the half annulus ``r_in..r_out`` round ``centre`` whose
    middle bearing is ``bearing`` (rad), uniform in area (released ``generateSamplePoints_sobol``
    with ``bearing = heading + pi``)."""
    r = np.sqrt(r_in * r_in + (r_out * r_out - r_in * r_in) * unit[:, 0])
    a = bearing - 0.5 * math.pi + math.pi * unit[:, 1]
    return np.column_stack((centre[0] + r * np.cos(a), centre[1] + r * np.sin(a)))


def linked_segments(points: FloatArray, link_m: float) -> FloatArray:
    """Obstacle edges (S, 2, 2): consecutive scan points (beam order, wrapping round) no more
    than ``link_m`` apart. A wall seen by the LiDAR becomes a polyline; gaps wider than
    ``link_m`` (doorways, removed people) stay open."""
    p = np.asarray(points, float).reshape(-1, 2)
    if p.shape[0] < 2:
        return np.zeros((0, 2, 2))
    q = np.roll(p, -1, axis=0)
    d = np.hypot(q[:, 0] - p[:, 0], q[:, 1] - p[:, 1])
    keep = d <= link_m
    if p.shape[0] == 2:
        keep[1] = False
    return np.stack((p[keep], q[keep]), axis=1)


def obstacle_ranges(
    scan: LidarScan, robot: RobotState, target: Person | None, humans: People, margin_m: float
) -> FloatArray:
    """Each beam's range to an obstacle (m), ``inf`` where it has no return or its return lies
    within ``radius + margin_m`` of the target or a visible human (the shared perception's
    people-removal rule): the free space the LiDAR saw, people left out."""
    r = np.asarray(scan.ranges, float).copy()
    hit = (r < scan.range_max_m) & (r > scan.range_min_m)
    a = np.asarray(scan.angles, float) + robot.theta
    x, y = robot.x + r * np.cos(a), robot.y + r * np.sin(a)
    cx = [target.x] if target is not None else []
    cy = [target.y] if target is not None else []
    rr = [target.radius + margin_m] if target is not None else []
    if len(humans):
        cx += np.asarray(humans.positions)[:, 0].tolist()
        cy += np.asarray(humans.positions)[:, 1].tolist()
        rr += (np.asarray(humans.radii) + margin_m).tolist()
    if rr:
        c = np.array([cx, cy])
        on_person = ((x[:, None] - c[0]) ** 2 + (y[:, None] - c[1]) ** 2 <= np.square(rr)).any(axis=1)
        hit &= ~on_person
    return np.where(hit, r, np.inf)


def free_ranges(points: FloatArray, robot: RobotState, angles: FloatArray, ranges: FloatArray) -> FloatArray:
    """How far the LiDAR saw free space toward each point (C, 2): the smaller obstacle range of
    the two beams that bracket the point's bearing (``inf`` outside the field of view). A point
    farther than this is behind (or inside) an obstacle as far as the scan can tell; taking
    the smaller of the two beams also closes the gap beside an obstacle face seen edge-on."""
    p = np.asarray(points, float).reshape(-1, 2)
    ang = np.asarray(angles, float)
    n = ang.shape[0]
    if n == 0:
        return np.full(p.shape[0], np.inf)
    b = np.arctan2(p[:, 1] - robot.y, p[:, 0] - robot.x) - robot.theta
    step = float(ang[1] - ang[0]) if n > 1 else 2.0 * math.pi
    if n * step >= 2.0 * math.pi - 1e-9:  # 360 degrees: the beams wrap round
        lo = float(ang[0])
        b = (b - lo) % (2.0 * math.pi) + lo
        i1 = np.searchsorted(ang, b)
        return np.minimum(ranges[(i1 - 1) % n], ranges[i1 % n])
    b = (b + math.pi) % (2.0 * math.pi) - math.pi
    inside = (b >= ang[0]) & (b <= ang[-1])
    i1 = np.clip(np.searchsorted(ang, b), 1, n - 1)
    return np.where(inside, np.minimum(ranges[i1 - 1], ranges[i1]), np.inf)


def segments_cross(o: FloatArray, e: FloatArray, segs: FloatArray) -> BoolArray:
    """Whether each segment ``o -> e`` (..., 2) properly crosses or touches any of ``segs``
    (S, 2, 2); shape ``o.shape[:-1]``."""
    o = np.asarray(o, float)
    if segs.shape[0] == 0:
        return np.zeros(o.shape[:-1], bool)
    d = (np.asarray(e, float) - o)[..., None, :]  # (..., 1, 2)
    a = segs[:, 0]
    f = segs[:, 1] - a  # (S, 2)
    w = a - o[..., None, :]  # (..., S, 2)
    den = d[..., 0] * f[:, 1] - d[..., 1] * f[:, 0]  # cross(d, f)
    t_num = w[..., 0] * f[:, 1] - w[..., 1] * f[:, 0]  # cross(w, f): o + t d on the edge
    s_num = w[..., 0] * d[..., 1] - w[..., 1] * d[..., 0]  # cross(w, d): a + s f on the ray
    ok = np.abs(den) > 1e-12
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(ok, t_num / den, -1.0)
        s = np.where(ok, s_num / den, -1.0)
    return np.asarray(((t >= 0.0) & (t <= 1.0) & (s >= 0.0) & (s <= 1.0)).any(axis=-1), bool)


def visible_fraction(
    views: FloatArray,
    targets: FloatArray,
    target_radius: float,
    discs: FloatArray,
    disc_radii: FloatArray,
    segments: FloatArray,
    rays: int = 9,
) -> FloatArray:
    """Fraction of the target's disk seen from each viewpoint, (C,).

    ``views`` (C, 2) viewpoints; ``targets`` (C, 2) the target's centre seen from each;
    ``discs`` (C, N, 2) or (N, 2) occluding people with radii (N,); ``segments`` (S, 2, 2)
    obstacle edges. ``rays`` rays go from the viewpoint to points spread across the
    target's diameter perpendicular to the line of sight; a ray is blocked when it passes
    through a person's disk before it reaches the target, or crosses an obstacle edge."""
    v = np.asarray(views, float).reshape(-1, 2)
    tg = np.asarray(targets, float).reshape(-1, 2)
    C = v.shape[0]
    u = tg - v
    L = np.maximum(np.hypot(u[:, 0], u[:, 1]), 1e-9)
    n = np.column_stack((-u[:, 1], u[:, 0])) / L[:, None]
    s = np.linspace(-1.0, 1.0, rays) * (0.95 * target_radius) if rays > 1 else np.zeros(1)
    ends = tg[:, None, :] + s[None, :, None] * n[:, None, :]  # (C, R, 2)
    blocked = np.zeros(ends.shape[:2], bool)
    dd = np.asarray(discs, float)
    if dd.size:
        c = dd if dd.ndim == 3 else np.broadcast_to(dd, (C, *dd.shape))  # (C, N, 2)
        r = np.asarray(disc_radii, float)
        # only a disk near the line of sight can block a ray (every ray lies within target_radius of it)
        ci, hi = np.nonzero(_point_segment_distance(c, v, tg) < r[None, :] + target_radius)
        if ci.size:
            o = v[ci]  # (P, 2)
            d = ends[ci] - o[:, None, :]  # (P, R, 2) ray vectors
            w = c[ci, hi] - o  # (P, 2)
            t = ((w[:, None, :] * d).sum(-1) / np.maximum((d * d).sum(-1), 1e-12)).clip(0.0, 1.0)
            ex = o[:, None, 0] + t * d[..., 0] - c[ci, hi, None, 0]
            ey = o[:, None, 1] + t * d[..., 1] - c[ci, hi, None, 1]
            hit = (ex * ex + ey * ey < (r[hi] ** 2)[:, None]) & (t < 1.0)  # (P, R)
            _or_rows(blocked, ci, hit)
    if segments.shape[0]:
        # only an edge whose box meets the box of the sight line (widened by target_radius) can cross a ray
        lo = np.minimum(v, tg) - target_radius
        hi_ = np.maximum(v, tg) + target_radius
        smin, smax = segments.min(axis=1), segments.max(axis=1)  # (S, 2)
        ok = (
            (smax[None, :, 0] >= lo[:, None, 0])
            & (smin[None, :, 0] <= hi_[:, None, 0])
            & (smax[None, :, 1] >= lo[:, None, 1])
            & (smin[None, :, 1] <= hi_[:, None, 1])
        )
        ci, si = np.nonzero(ok)
        if ci.size:
            hit = _rays_cross(v[ci], ends[ci], segments[si])  # (P, R)
            _or_rows(blocked, ci, hit)
    return 1.0 - blocked.mean(axis=1)


def _point_segment_distance(p: FloatArray, a: FloatArray, b: FloatArray) -> FloatArray:
    """Distance (C, N) from points ``p`` (C, N, 2) to segments ``a[i] -> b[i]`` (C, 2)."""
    d = (b - a)[:, None, :]
    w = p - a[:, None, :]
    t = ((w * d).sum(-1) / np.maximum((d * d).sum(-1), 1e-12)).clip(0.0, 1.0)
    e = w - t[..., None] * d
    return np.hypot(e[..., 0], e[..., 1])


def _rays_cross(o: FloatArray, ends: FloatArray, segs: FloatArray) -> BoolArray:
    """Whether the rays ``o[p] -> ends[p, r]`` ((P, 2), (P, R, 2)) cross segment ``segs[p]`` (P, 2, 2)."""
    d = ends - o[:, None, :]  # (P, R, 2)
    a = segs[:, 0]
    f = segs[:, 1] - a  # (P, 2)
    w = (a - o)[:, None, :]  # (P, 1, 2)
    den = d[..., 0] * f[:, None, 1] - d[..., 1] * f[:, None, 0]
    t_num = w[..., 0] * f[:, None, 1] - w[..., 1] * f[:, None, 0]
    s_num = w[..., 0] * d[..., 1] - w[..., 1] * d[..., 0]
    ok = np.abs(den) > 1e-12
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(ok, t_num / den, -1.0)
        s = np.where(ok, s_num / den, -1.0)
    return (t >= 0.0) & (t <= 1.0) & (s >= 0.0) & (s <= 1.0)


def _or_rows(out: BoolArray, rows: NDArray[Any], hit: BoolArray) -> None:
    """``out[rows[p]] |= hit[p]`` for sorted ``rows`` with repeats (an or-reduction per row)."""
    uniq, start = np.unique(rows, return_index=True)
    out[uniq] |= np.logical_or.reduceat(hit, start, axis=0)


# --------------------------------------------------------------------------- released occlusion

_RING = np.linspace(0.0, 2.0 * math.pi, 72)


def _cylinder_offsets(radius: float, height: float) -> FloatArray:
    """The released cylinder model's 146 points (dx, dy, z): two 72-point rings and the two
    centres (``calculate_bbox_from_cylinder_equirectangular``)."""
    ring = np.column_stack((radius * np.cos(_RING), radius * np.sin(_RING)))
    top = np.column_stack((ring, np.full(72, height)))
    bottom = np.column_stack((ring, np.zeros(72)))
    return np.vstack((top, bottom, [[0.0, 0.0, height], [0.0, 0.0, 0.0]]))


def released_occlusion(
    views: FloatArray,
    targets: FloatArray,
    humans: FloatArray,
    radius: float = 0.4,
    height: float = 1.7,
    camera_height: float = 0.5,
    image_wh: tuple[int, int] = (1920, 960),
) -> FloatArray:
    """The released occlusion cost of each viewpoint (C,): the mean over the N humans of
    the IoU between the target's and the human's bounding boxes in the released
    equirectangular projection. ``humans`` (C, N, 2) or (N, 2).

    As released: the camera at the candidate is yawed toward the target and raised
    ``camera_height`` without an optical-frame rotation, so the projection's axis is the
    vertical (``theta = atan2(x_forward, z)``, ``phi = asin(-y / r)``); every point is "in front"
    (z > 0), nothing wraps round, and a person's box overlaps the target's whatever their
    depth. Pixel coordinates are truncated to integers as released."""
    v = np.asarray(views, float).reshape(-1, 2)
    tg = np.asarray(targets, float).reshape(-1, 2)
    h = np.asarray(humans, float)
    C = v.shape[0]
    if h.size == 0:
        return np.zeros(C)
    h = h if h.ndim == 3 else np.broadcast_to(h, (C, *h.shape))
    n = h.shape[1]
    yaw = np.arctan2(tg[:, 1] - v[:, 1], tg[:, 0] - v[:, 0])
    ca, sa = np.cos(yaw)[:, None, None], np.sin(yaw)[:, None, None]
    off = _cylinder_offsets(radius, height)
    centres = np.concatenate([tg[:, None, :], h], axis=1)  # (C, 1 + N, 2): target first
    rx = centres[:, :, None, 0] + off[None, None, :, 0] - v[:, None, None, 0]
    ry = centres[:, :, None, 1] + off[None, None, :, 1] - v[:, None, None, 1]
    xb = ca * rx + sa * ry
    yb = -sa * rx + ca * ry
    zc = np.broadcast_to(off[:, 2] + camera_height, xb.shape)
    rad = np.sqrt(xb * xb + yb * yb + zc * zc)
    theta = np.arctan2(xb, zc)
    phi = np.arcsin(np.clip(-yb / np.maximum(rad, 1e-12), -1.0, 1.0))
    W, H = image_wh
    px = (W * (theta + math.pi) / (2.0 * math.pi)).astype(np.int64)
    py = (H * (0.5 * math.pi - phi) / math.pi).astype(np.int64)
    x0 = np.maximum(px.min(-1), 0)
    y0 = np.maximum(py.min(-1), 0)
    x1 = np.minimum(px.max(-1), W - 1)
    y1 = np.minimum(py.max(-1), H - 1)  # (C, 1 + N) boxes
    ix = np.maximum(0, np.minimum(x1[:, :1], x1[:, 1:]) - np.maximum(x0[:, :1], x0[:, 1:]))
    iy = np.maximum(0, np.minimum(y1[:, :1], y1[:, 1:]) - np.maximum(y0[:, :1], y0[:, 1:]))
    inter = (ix * iy).astype(float)
    area = ((x1 - x0) * (y1 - y0)).astype(float)
    union = area[:, :1] + area[:, 1:] - inter
    ok = (area[:, :1] >= 1e-6) & (inter > 0) & (union >= 1e-6)
    iou = np.where(ok, inter / np.where(ok, union, 1.0), 0.0)
    return iou.sum(axis=1) / n


# --------------------------------------------------------------------------- scoring


@dataclass(frozen=True, slots=True, kw_only=True)
class CandidateScores:
    """Per-candidate terms (C,) of one selection, unweighted except ``total``.

    ``feasible``: passed the clearance and reachability tests; ``clearance`` (m) to the
    nearest obstacle point; ``target_distance``: (|c - target| - d)^2; ``social``;
    ``visibility``: the visible fraction of the target (1 with the released model, which
    scores ``occlusion`` instead); ``occlusion``: the occlusion cost (1 - visibility, or the
    released IoU); ``travel``: |c - robot|; ``stickiness``: |c - current goal|; ``total``:
    the weighted sum, ``REJECT_COST`` for infeasible candidates; ``best``: index of the
    chosen candidate or -1."""

    points: FloatArray
    feasible: FloatArray
    clearance: FloatArray
    target_distance: FloatArray
    social: FloatArray
    visibility: FloatArray
    occlusion: FloatArray
    travel: FloatArray
    stickiness: FloatArray
    total: FloatArray
    arrival_index: FloatArray
    best: int


def _segment_point_distance(a: FloatArray, b: FloatArray, p: FloatArray) -> FloatArray:
    """Distance from point ``p`` (2,) to each segment ``a -> b[i]`` (a (2,), b (C, 2))."""
    d = b - a
    t = np.clip(((p - a) * d).sum(axis=1) / np.maximum((d * d).sum(axis=1), 1e-12), 0.0, 1.0)
    q = a + t[:, None] * d
    return np.hypot(q[:, 0] - p[0], q[:, 1] - p[1])


def social_cost(d: FloatArray, max_dist: float) -> FloatArray:
    """Released ``cal_cost_distanceToPerson``: ((max - d) / (max d))^2 within ``max_dist``,
    1000 at d < 1e-6, 0 beyond (or with nobody)."""
    d = np.asarray(d, float)
    with np.errstate(divide="ignore", invalid="ignore"):
        c = ((max_dist - d) / (max_dist * d)) ** 2
    return np.where(d > max_dist, 0.0, np.where(d < 1e-6, 1000.0, c))


def score_candidates(
    cands: FloatArray,
    *,
    robot: FloatArray,
    target_now: FloatArray,
    target_pred: FloatArray,
    humans_pred: FloatArray,
    human_radii: FloatArray,
    target_radius: float,
    points: FloatArray,
    segments: FloatArray,
    current_goal: FloatArray | None,
    follow_distance: float,
    dt_s: float,
    avg_speed: float = 1.0,
    clearance_m: float = 0.545,
    free_range: FloatArray | None = None,
    avoid_radius: float = 0.0,
    visibility: str = "rays",
    rays: int = 9,
    social_max_dist: float = 2.5,
    w_target_distance: float = 10.0,
    w_social: float = 1.0,
    w_visibility: float = 10.0,
    w_travel: float = 0.5,
    w_stickiness: float = 1.0,
) -> CandidateScores:
    """Score candidates (C, 2) and pick the cheapest (released weights as defaults).

    ``target_pred`` (H, 2) and ``humans_pred`` (N, H, 2): predicted positions at steps 1..H;
    a candidate reached after ``|c - robot| / avg_speed`` s is scored against the
    predictions of that step (released ``future_index``, capped at H - 1). ``points`` (M, 2)
    obstacle points for the clearance test; ``segments`` (S, 2, 2) obstacle edges that occlude;
    ``free_range`` (C,): the free space seen toward each candidate (:func:`free_ranges`), a
    candidate beyond it is unreachable (``None``: no such test, as released). ``avoid_radius``
    (m, 0 = off): a candidate whose straight way from the robot passes closer than this to the
    target is unreachable too (the target does not yield)."""
    c = np.asarray(cands, float).reshape(-1, 2)
    C = c.shape[0]
    tp = np.asarray(target_pred, float).reshape(-1, 2)
    H = tp.shape[0]
    travel = np.hypot(c[:, 0] - robot[0], c[:, 1] - robot[1])
    k = np.minimum((travel / avg_speed / dt_s).astype(np.int64), H - 1)
    tfut = tp[k]  # (C, 2)
    hp = np.asarray(humans_pred, float).reshape(-1, H, 2) if np.size(humans_pred) else np.zeros((0, H, 2))
    hfut = hp[:, k].transpose(1, 0, 2)  # (C, N, 2)
    # feasibility: clearance from the obstacle points, and reachable along a straight line
    pts = np.asarray(points, float).reshape(-1, 2)
    if pts.shape[0]:
        dx = c[:, None, 0] - pts[None, :, 0]
        dy = c[:, None, 1] - pts[None, :, 1]
        clearance = np.sqrt((dx * dx + dy * dy).min(axis=1))
    else:
        clearance = np.full(C, np.inf)
    feasible = clearance >= clearance_m
    if free_range is not None:
        feasible &= travel < np.asarray(free_range, float)
    if avoid_radius > 0.0:  # the straight way there must not lead through the target
        feasible &= _segment_point_distance(np.asarray(robot, float), c, np.asarray(target_now, float)) >= avoid_radius
    # terms
    td = np.hypot(c[:, 0] - target_now[0], c[:, 1] - target_now[1])
    target_distance = (td - follow_distance) ** 2
    if hfut.shape[1]:
        dh = np.hypot(c[:, None, 0] - hfut[..., 0], c[:, None, 1] - hfut[..., 1]).min(axis=1)
    else:
        dh = np.full(C, np.inf)
    social = social_cost(dh, social_max_dist)
    if visibility == "iou":
        occlusion = released_occlusion(c, tfut, hfut)
        vis = np.ones(C)
    else:
        vis = visible_fraction(c, tfut, target_radius, hfut, np.asarray(human_radii, float), segments, rays)
        occlusion = 1.0 - vis
    stick = np.zeros(C) if current_goal is None else np.hypot(c[:, 0] - current_goal[0], c[:, 1] - current_goal[1])
    total = (
        w_target_distance * target_distance
        + w_social * social
        + w_visibility * occlusion
        + w_travel * travel
        + w_stickiness * stick
    )
    total = np.where(feasible, total, REJECT_COST)
    best = int(np.argmin(total)) if C else -1
    if best >= 0 and not total[best] < REJECT_COST:
        best = -1
    return CandidateScores(
        points=c,
        feasible=feasible.astype(float),
        clearance=clearance,
        target_distance=target_distance,
        social=social,
        visibility=vis,
        occlusion=occlusion,
        travel=travel,
        stickiness=stick,
        total=total,
        arrival_index=k.astype(float),
        best=best,
    )
