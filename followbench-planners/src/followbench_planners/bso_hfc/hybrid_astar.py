"""Hybrid A* front end of BSO-HFC on the local occupancy grid (robot frame).

As released (MedlarTea/follow-bench ``socialRPF/BSO_HFC_planner/hybrid_astar.py``):

* states (x, y, heading) are continuous; the closed set is keyed by the grid cell and a
  ``heading_resolution`` (15 deg) bin;
* each expansion applies the steering set (heading increments -0.45, -0.2, 0, 0.2, 0.45 rad)
  and moves ``step`` (0.2 m) along the new heading; cost = path length, heuristic =
  straight-line distance to the goal;
* a state is valid when the bilinear distance transform at it is at least the robot's
  clearance radius; a motion is checked at the grid resolution along its segment;
* the straight segment start -> goal is tried first; every expanded state tries the straight
  segment to the goal (an analytic expansion) and the search also stops within
  ``goal_tolerance`` (0.2 m) of the goal;
* at most ``max_expansions`` (900) states are expanded.

``escape=True`` (ours; the release: no path when the robot's own clearance is below the
radius): a robot already closer than the radius to an obstacle may move as long as it comes no
closer (a motion must keep ``min(radius, the clearance where it starts)``), so it can back out;
the release reported no path and its fallback (which starts with the same test) a path of one
point, and the robot stood still for good.

``heuristic="obstacle"`` (ours; the release: ``"euclidean"``): the cost-to-go estimate is the
larger of the straight-line distance and the 8-connected grid distance to the goal through the
cells whose centres keep the clearance (one Dijkstra from the goal, scipy's csgraph, computed
only when the straight segment is blocked): the "holonomic with obstacles" heuristic of Hybrid
A* (Dolgov et al. 2008). With the straight-line distance alone the search fills the bowl in
front of an obstacle: 900 expansions do not get round a 2 m wall 1.5 m ahead.

The result always says what happened (:class:`AStarResult.status`): ``direct``, ``found``,
or no path: ``start_blocked``, ``goal_blocked``, ``exhausted`` (the reachable space is
searched out: boxed in), ``budget`` (900 expansions spent). :func:`fallback_path` is the
released fallback for those cases: the longest collision-free straight prefix toward the goal,
optionally after one steering step.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from followbench.types import FloatArray
from followbench_planners.common.occupancy import OccupancyGrid

__all__ = ["AStarResult", "HybridAStarParams", "fallback_path", "hybrid_astar"]

_TWO_PI = 2.0 * math.pi


@dataclass(frozen=True, slots=True, kw_only=True)
class HybridAStarParams:
    """Search parameters (SI units; paper Tab. appendixHyperparams, released
    ``bso_hfc_params.yaml``)."""

    step_m: float = 0.2
    heading_resolution_rad: float = math.radians(15.0)
    steering_rad: tuple[float, ...] = (-0.45, -0.2, 0.0, 0.2, 0.45)
    goal_tolerance_m: float = 0.2
    max_expansions: int = 900
    clearance_m: float = 0.445
    heuristic: str = "obstacle"
    escape: bool = True


@dataclass(frozen=True, slots=True)
class AStarResult:
    """``path``: poses (K, 3) in the grid frame from the start to the goal, or ``None``;
    ``expansions``: states expanded; ``status``: see the module docstring."""

    path: FloatArray | None
    expansions: int
    status: str

    @property
    def found(self) -> bool:
        return self.path is not None


class _Field:
    """Pure-Python bilinear distance lookups on one grid (the search's inner loop)."""

    __slots__ = ("e", "h", "inv", "n", "res")

    def __init__(self, grid: OccupancyGrid) -> None:
        self.e: list[float] = grid.distance_m.ravel().tolist()
        self.n = grid.size
        self.h = float(grid.half_cells)
        self.res = grid.resolution_m
        self.inv = 1.0 / grid.resolution_m

    def at(self, x: float, y: float) -> float:
        n = self.n
        cf = x * self.inv + self.h
        rf = y * self.inv + self.h
        if rf < 0.0 or cf < 0.0 or rf > n - 1 or cf > n - 1:
            return 0.0
        r0 = min(int(rf), n - 2)
        c0 = min(int(cf), n - 2)
        wy = rf - r0
        wx = cf - c0
        i = r0 * n + c0
        e = self.e
        v00 = e[i]
        v10 = e[i + n]
        top = v00 + wx * (e[i + 1] - v00)
        bottom = v10 + wx * (e[i + n + 1] - v10)
        return top + wy * (bottom - top)

    def segment_ok(self, x0: float, y0: float, x1: float, y1: float, clearance: float) -> bool:
        """End point and ``max(2, ceil(length / res))`` evenly spaced samples (released)."""
        if self.at(x1, y1) < clearance:
            return False
        length = math.hypot(x1 - x0, y1 - y0)
        m = max(2, math.ceil(length / self.res))
        dx = (x1 - x0) / m
        dy = (y1 - y0) / m
        return all(self.at(x0 + k * dx, y0 + k * dy) >= clearance for k in range(1, m))

    def key(self, x: float, y: float) -> tuple[int, int]:
        return round(y * self.inv + self.h), round(x * self.inv + self.h)


def hybrid_astar(
    grid: OccupancyGrid,
    start: tuple[float, float, float],
    goal: tuple[float, float],
    params: HybridAStarParams,
) -> AStarResult:
    """Search a path from ``start`` (x, y, heading) to ``goal`` (x, y), grid frame."""
    R = params.clearance_m
    sx, sy, sth = (float(v) for v in start)
    gx, gy = float(goal[0]), float(goal[1])
    ends = grid.clearance(np.array([[sx, sy], [gx, gy]]))
    if ends[0] < R and not params.escape:
        return AStarResult(None, 0, "start_blocked")
    if ends[1] < R:
        return AStarResult(None, 0, "goal_blocked")
    # a motion may not end or pass closer than min(R, the clearance where it starts)
    thr0 = min(R, float(ends[0]))
    if _segment_ok_np(grid, sx, sy, gx, gy, thr0):
        return AStarResult(np.array([[sx, sy, sth], [gx, gy, math.atan2(gy - sy, gx - sx)]]), 0, "direct")

    f = _Field(grid)
    n = f.n
    h2d = _grid_distance(grid, (gx, gy), R) if params.heuristic == "obstacle" else None
    if h2d is not None:
        h2 = h2d.tolist()
        inv_res = 1.0 / grid.resolution_m
        hc = float(grid.half_cells)

        def heuristic(x: float, y: float) -> float:
            e = math.hypot(gx - x, gy - y)
            r = round(y * inv_res + hc)
            c = round(x * inv_res + hc)
            if 0 <= r < n and 0 <= c < n:
                d = h2[r * n + c]
                if d > e and d != math.inf:
                    return d
            return e

    else:

        def heuristic(x: float, y: float) -> float:
            return math.hypot(gx - x, gy - y)

    nth = max(8, math.ceil(_TWO_PI / params.heading_resolution_rad - 1e-9))
    res_th = params.heading_resolution_rad
    step = params.step_m
    tol = params.goal_tolerance_m
    steer = tuple(float(s) for s in params.steering_rad)

    def node(x: float, y: float, th: float) -> int:
        r, c = f.key(x, y)
        if r < 0 or c < 0 or r >= n or c >= n:
            return -1
        return (r * n + c) * nth + int(((th + _TWO_PI) % _TWO_PI) / res_th) % nth

    closed = bytearray(n * n * nth)
    best: dict[int, float] = {}
    came: dict[int, tuple[int, float, float, float]] = {}
    k0 = node(sx, sy, sth)
    best[k0] = 0.0
    heap: list[tuple[float, float, int, float, float, float, int, float]] = [
        (heuristic(sx, sy), 0.0, k0, sx, sy, sth, -1, thr0)
    ]
    expansions = 0
    while heap and expansions < params.max_expansions:
        _, g, key, x, y, th, parent, thr = heapq.heappop(heap)
        if key < 0 or closed[key]:
            continue
        expansions += 1
        closed[key] = 1
        came[key] = (parent, x, y, th)
        if math.hypot(gx - x, gy - y) <= tol:
            return AStarResult(_reconstruct(came, key), expansions, "found")
        if f.segment_ok(x, y, gx, gy, thr):
            path = _reconstruct(came, key)
            end = np.array([[gx, gy, math.atan2(gy - y, gx - x)]])
            return AStarResult(np.vstack((path, end)), expansions, "found")
        g2 = g + step
        for d in steer:
            th2 = th + d
            th2 = (th2 + math.pi) % _TWO_PI - math.pi
            x2 = x + step * math.cos(th2)
            y2 = y + step * math.sin(th2)
            if not f.segment_ok(x, y, x2, y2, thr):
                continue
            k2 = node(x2, y2, th2)
            if k2 < 0 or closed[k2]:
                continue
            old = best.get(k2)
            if old is None or g2 < old:
                best[k2] = g2
                thr2 = R if thr >= R else min(R, f.at(x2, y2))
                heapq.heappush(heap, (g2 + heuristic(x2, y2), g2, k2, x2, y2, th2, key, thr2))
    return AStarResult(None, expansions, "exhausted" if not heap else "budget")


_GRAPHS: dict[int, tuple[npt.NDArray[np.intp], npt.NDArray[np.intp], FloatArray]] = {}


def _grid_graph(n: int) -> tuple[npt.NDArray[np.intp], npt.NDArray[np.intp], FloatArray]:
    """The 8-connected n x n grid's directed edges (from, to, length in cells), sorted by
    ``from`` (cached per size)."""
    hit = _GRAPHS.get(n)
    if hit is None:
        idx = np.arange(n * n).reshape(n, n)
        a_l, b_l, w_l = [], [], []
        for dr in (-1, 0, 1):
            for dc in (-1, 0, 1):
                if dr == 0 and dc == 0:
                    continue
                a = idx[max(0, -dr) : n - max(0, dr), max(0, -dc) : n - max(0, dc)]
                b = idx[max(0, dr) : n + min(0, dr), max(0, dc) : n + min(0, dc)]
                a_l.append(a.ravel())
                b_l.append(b.ravel())
                w_l.append(np.full(a.size, math.hypot(dr, dc)))
        a_all, b_all, w_all = np.concatenate(a_l), np.concatenate(b_l), np.concatenate(w_l)
        order = np.lexsort((b_all, a_all))
        hit = (a_all[order], b_all[order], w_all[order])
        _GRAPHS[n] = hit
    return hit


def _grid_distance(grid: OccupancyGrid, goal: tuple[float, float], clearance: float) -> FloatArray:
    """Shortest 8-connected distance (m) from every cell to the goal's cell through the cells
    whose centre keeps ``clearance`` (the goal's cell always counts); inf where unreachable."""
    n = grid.size
    frm, to, w = _grid_graph(n)
    valid = grid.distance_m.ravel() >= clearance
    rows, cols, _ = grid.cells(np.array([goal]))
    g = int(rows[0]) * n + int(cols[0])
    valid[g] = True
    keep = valid[frm] & valid[to]
    indptr = np.zeros(n * n + 1, np.intp)
    np.cumsum(np.bincount(frm[keep], minlength=n * n), out=indptr[1:])
    graph = csr_matrix((w[keep] * grid.resolution_m, to[keep], indptr), shape=(n * n, n * n))
    return np.asarray(dijkstra(graph, directed=True, indices=g), float)


def _segment_ok_np(grid: OccupancyGrid, x0: float, y0: float, x1: float, y1: float, clearance: float) -> bool:
    """:meth:`_Field.segment_ok` in one vectorised query (the same samples)."""
    m = max(2, math.ceil(math.hypot(x1 - x0, y1 - y0) / grid.resolution_m))
    a = np.arange(1, m + 1) / m
    pts = np.column_stack((x0 + a * (x1 - x0), y0 + a * (y1 - y0)))
    return bool((grid.clearance(pts) >= clearance).all())


def _reconstruct(came: dict[int, tuple[int, float, float, float]], key: int) -> FloatArray:
    out: list[tuple[float, float, float]] = []
    while key >= 0:
        parent, x, y, th = came[key]
        out.append((x, y, th))
        key = parent
    out.reverse()
    return np.array(out, float)


def fallback_path(grid: OccupancyGrid, goal: tuple[float, float], params: HybridAStarParams) -> FloatArray:
    """The released fallback when the search finds nothing (``_build_fallback_path_to_goal``):
    the longest collision-free straight prefix from the origin toward ``goal`` at
    ``min(step, resolution)`` spacing, or, if that ends farther from the goal, one first step
    of ``max(step, resolution)`` along a steering heading followed by such a prefix. Poses
    (K, 3); a single pose (the origin) when nothing is free."""
    f = _Field(grid)
    R = params.clearance_m
    if params.escape:
        R = min(R, f.at(0.0, 0.0))
    g = (float(goal[0]), float(goal[1]))
    best = _line_prefix(f, (0.0, 0.0), g, min(params.step_m, f.res), R)
    best_err = math.hypot(best[-1][0] - g[0], best[-1][1] - g[1])
    first = max(params.step_m, f.res)
    for d in params.steering_rad:
        c = (first * math.cos(d), first * math.sin(d))
        if not f.segment_ok(0.0, 0.0, c[0], c[1], R):
            continue
        cand = [(0.0, 0.0), *_line_prefix(f, c, g, min(params.step_m, f.res), R)]
        err = math.hypot(cand[-1][0] - g[0], cand[-1][1] - g[1])
        if err < best_err - 1e-6 or (abs(err - best_err) <= 1e-6 and len(cand) > len(best)):
            best, best_err = cand, err
    pts = np.array(best, float)
    th = np.zeros(len(pts))
    if len(pts) > 1:
        dd = np.diff(pts, axis=0)
        th[:-1] = np.arctan2(dd[:, 1], dd[:, 0])
        th[-1] = th[-2]
    return np.column_stack((pts, th))


def _line_prefix(
    f: _Field, start: tuple[float, float], goal: tuple[float, float], spacing: float, clearance: float
) -> list[tuple[float, float]]:
    out = [start]
    if f.at(*start) < clearance:
        return out
    dist = math.hypot(goal[0] - start[0], goal[1] - start[1])
    if dist <= 1e-9:
        return out
    m = max(1, math.ceil(dist / spacing))
    prev = start
    for k in range(1, m + 1):
        a = k / m
        p = (start[0] + a * (goal[0] - start[0]), start[1] + a * (goal[1] - start[1]))
        if not f.segment_ok(prev[0], prev[1], p[0], p[1], clearance):
            break
        out.append(p)
        prev = p
    return out
