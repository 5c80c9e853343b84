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

import numpy as np

from followbench.sim import geometry as geo
from followbench.sim.world import StaticWorld
from followbench.types import Collision, FloatArray, IntArray, RobotSpec

__all__ = ["robot_collisions"]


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
    them (the simulator); they are computed here otherwise."""
    L, W = robot.length_m, robot.width_m
    reach = robot.circumradius_m
    out: list[Collision] = []
    sw = static_world
    if sw.n_obstacles:
        bb = sw.obstacle_bboxes  # broad phase: obstacles whose box meets the robot's bounding square
        near = (bb[:, 0] <= x + reach) & (bb[:, 2] >= x - reach) & (bb[:, 1] <= y + reach) & (bb[:, 3] >= y - reach)
        if np.count_nonzero(near):
            hit = np.zeros(sw.n_obstacles, dtype=bool)
            if sw.segments.shape[0]:
                seg_near = near[sw.segment_owner]
                if seg_near.any():
                    segs, owner = sw.segments[seg_near], sw.segment_owner[seg_near]
                    hit |= geo.rect_polygons_intersect(x, y, theta, L, W, segs, owner, sw.n_obstacles)
            if sw.circles.shape[0]:
                ch = geo.rect_disks_intersect(x, y, theta, L, W, sw.circles) & near[sw.circle_owner]
                hit[sw.circle_owner[ch]] = True
            out.extend(Collision(kind="obstacle", index=int(k)) for k in np.flatnonzero(hit))
    if people_r.shape[0]:
        if people_d2 is None:
            dx = people_xy[:, 0] - x
            dy = people_xy[:, 1] - y
            people_d2 = dx * dx + dy * dy
        near = people_d2 <= ((reach + people_r) ** 2 if reach_sq is None else reach_sq)  # broad phase
        if np.count_nonzero(near):
            idx = np.flatnonzero(near)
            disks = np.column_stack((people_xy[idx], people_r[idx]))
            for i in idx[geo.rect_disks_intersect(x, y, theta, L, W, disks)]:
                i = int(i)
                if i == 0:
                    out.append(Collision(kind="target", index=-1, id=int(people_ids[0])))
                else:
                    out.append(Collision(kind="human", index=i - 1, id=int(people_ids[i])))
    return tuple(out)
