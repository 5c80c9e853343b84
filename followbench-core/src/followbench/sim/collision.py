"""Exact collision test of the robot's rectangular footprint.

The footprint is the closed oriented rectangle ``length_m x width_m`` of the
:class:`~followbench.types.RobotSpec`, centred at the robot pose. It *collides* with an
object when the two closed sets intersect (touching counts, as ``shapely.intersects``):

* polygons: separating-axis test of every edge against the solid rectangle, plus the
  rectangle lying inside the polygon (even-odd test of its centre);
* circle obstacles, the target and the humans: the disk centre clamped to the rectangle
  in the body frame is within the radius.
"""

from __future__ import annotations

import math

import numpy as np

from followbench.sim import geometry as geo
from followbench.sim.world import StaticWorld, count_nonzero
from followbench.types import Collision, FloatArray, IntArray, RobotSpec

__all__ = ["robot_collisions"]

_Edge = tuple[float, float, float, float]

#: Side (m) of the cells of the obstacle broad phase (see :func:`_cell_candidates`).
_CELL_M = 1.0


def _cell_candidates(sw: StaticWorld, x: float, y: float, reach: float) -> tuple[int, ...]:
    """The obstacles whose bounding box can meet the robot's bounding square (half-side
    ``reach``) when the robot centre lies in the ``_CELL_M`` cell of (x, y): a superset of
    the exact broad phase, built once per visited cell and kept in the world's cache
    (the cell is grown by 1e-6 m, far above the rounding of ``x / _CELL_M``)."""
    if not (math.isfinite(x) and math.isfinite(y)):
        return ()  # the exact test finds nothing near a non-finite centre either
    cells = sw.cache.get(("collision-cells", reach))
    if cells is None:
        cells = sw.cache[("collision-cells", reach)] = {}
    key = (math.floor(x / _CELL_M), math.floor(y / _CELL_M))
    got = cells.get(key)
    if got is None:
        m = reach + 1e-6
        x0, y0 = key[0] * _CELL_M - m, key[1] * _CELL_M - m
        x1, y1 = (key[0] + 1) * _CELL_M + m, (key[1] + 1) * _CELL_M + m
        bb = sw.obstacle_bboxes
        near = (bb[:, 0] <= x1) & (bb[:, 2] >= x0) & (bb[:, 1] <= y1) & (bb[:, 3] >= y0)
        got = cells[key] = tuple(np.flatnonzero(near).tolist())
    return got  # type: ignore[no-any-return]


def _polygon_edges(
    sw: StaticWorld,
) -> tuple[dict[int, list[tuple[float, float, float, float]]], list[tuple[float, ...]]]:
    """Per obstacle, its edges as ``(ax, ay, bx, by)`` floats, and each obstacle's bounding
    box as floats (cached per compiled world)."""
    got = sw.cache.get("collision-edges")
    if got is None:
        edges: dict[int, list[_Edge]] = {}
        for seg, k in zip(sw.segments.tolist(), sw.segment_owner.tolist(), strict=True):
            (ax, ay), (bx, by) = seg
            edges.setdefault(k, []).append((ax, ay, bx, by))
        got = sw.cache["collision-edges"] = (edges, [tuple(b) for b in sw.obstacle_bboxes.tolist()])
    return got  # type: ignore[no-any-return]


def _rect_polygon_hit(x: float, y: float, c: float, s: float, hl: float, hw: float, edges: list[_Edge]) -> bool:
    """:func:`geometry.rect_polygons_intersect` for one polygon (its edges), in scalars:
    the same expressions on the same float64 values (finite inputs), so the same result.
    For the one to three polygons near the robot this is 3-5x faster than the vectorised
    version (about 10 us against 30-50 us), whose numpy calls dominate on a few edges."""
    for sax, say, sbx, sby in edges:
        ax = sax - x
        ay = say - y
        bx = sbx - x
        by = sby - y
        au, av = c * ax + s * ay, -s * ax + c * ay
        bu, bv = c * bx + s * by, -s * bx + c * by
        if min(au, bu) > hl or max(au, bu) < -hl or min(av, bv) > hw or max(av, bv) < -hw:
            continue
        nu, nv = -(bv - av), bu - au  # segment normal in the box frame
        if abs(nu * au + nv * av) > abs(nu) * hl + abs(nv) * hw:
            continue
        return True  # an edge meets the solid box
    # no edge meets it: the box is inside the polygon iff its centre is (even-odd test)
    inside = False
    for ax, ay, bx, by in edges:
        if (ay > y) != (by > y) and x < ax + (y - ay) * (bx - ax) / (by - ay):
            inside = not inside
    return inside


def robot_collisions(
    x: float,
    y: float,
    theta: float,
    robot: RobotSpec,
    static_world: StaticWorld,
    people_xy: FloatArray,
    people_r: FloatArray,
    people_ids: IntArray,
    *,
    people_d2: FloatArray | None = None,
    reach_sq: FloatArray | None = None,
) -> tuple[Collision, ...]:
    """Everything the footprint at pose (x, y, theta) touches, as :class:`Collision`
    records: obstacles first (by obstacle index), then the target (agent 0, index -1),
    then the humans (agent i -> index i - 1), with the person's id.

    ``people_d2`` (the squared centre distances from (x, y), ``dx * dx + dy * dy``) and
    ``reach_sq`` (``(circumradius + people_r) ** 2``) may be passed by a caller that has
    them (the simulator); they are computed here otherwise.

    Obstacles: the broad phase (bounding box against the robot's bounding square) runs on
    the candidates of the robot's cell (:func:`_cell_candidates`; usually none), in
    scalars; polygons that pass it get the exact test in scalars
    (:func:`_rect_polygon_hit`), circle obstacles the vectorised disk test."""
    L, W = robot.length_m, robot.width_m
    reach = robot.circumradius_m
    out: list[Collision] = []
    sw = static_world
    if sw.n_obstacles:
        cand = _cell_candidates(sw, x, y, reach)
        if cand:
            edges, bbs = _polygon_edges(sw)
            xl, xh, yl, yh = x - reach, x + reach, y - reach, y + reach
            near = [k for k in cand if bbs[k][0] <= xh and bbs[k][2] >= xl and bbs[k][1] <= yh and bbs[k][3] >= yl]
            if near:
                hit: set[int] = set()
                c, s = math.cos(theta), math.sin(theta)
                hl, hw = 0.5 * L, 0.5 * W
                for k in near:
                    e = edges.get(k)
                    if e is not None and _rect_polygon_hit(x, y, c, s, hl, hw, e):
                        hit.add(k)
                if sw.circles.shape[0]:
                    near_mask = np.zeros(sw.n_obstacles, dtype=bool)
                    near_mask[near] = True
                    ch = geo.rect_disks_intersect(x, y, theta, L, W, sw.circles) & near_mask[sw.circle_owner]
                    hit.update(sw.circle_owner[ch].tolist())
                out.extend(Collision(kind="obstacle", index=k) for k in sorted(hit))
    if people_r.shape[0]:
        if people_d2 is None:
            dx = people_xy[:, 0] - x
            dy = people_xy[:, 1] - y
            people_d2 = dx * dx + dy * dy
        near_p = people_d2 <= ((reach + people_r) ** 2 if reach_sq is None else reach_sq)  # broad phase
        if count_nonzero(near_p):
            idx = np.flatnonzero(near_p)
            disks = np.column_stack((people_xy[idx], people_r[idx]))
            for i in idx[geo.rect_disks_intersect(x, y, theta, L, W, disks)]:
                i = int(i)
                if i == 0:
                    out.append(Collision(kind="target", index=-1, id=int(people_ids[0])))
                else:
                    out.append(Collision(kind="human", index=i - 1, id=int(people_ids[i])))
    return tuple(out)
