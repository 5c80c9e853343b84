"""Pictures of a world state (matplotlib, Agg): obstacles, bounds, robot footprint and
heading, target (orange) and humans (blue) with velocity arrows, LiDAR rays, line of
sight to the target (green if visible, red dashed if not), routes and the robot start."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from followbench.sim.geometry import rect_corners
from followbench.types import CircleObstacle, LidarScan, PolygonObstacle, WorldSpec, WorldState

__all__ = ["draw_world", "render_png"]

TARGET_COLOR = "#E87B1C"
HUMAN_COLOR = "#1f77b4"
ROBOT_COLOR = "#287c1d"
OBSTACLE_FACE = "#9e9e9e"
LIDAR_COLOR = "#F44336"


def draw_world(
    ax: Any,
    world: WorldSpec,
    *,
    state: WorldState | None = None,
    scan: LidarScan | None = None,
    routes: list[Any] | None = None,
    planned_path: Any = None,
    title: str | None = None,
) -> Any:
    """Draw ``world`` (and optionally a state, a scan, people's routes and a planned robot
    path, all in the world frame, metres) onto a matplotlib ``ax``. Returns ``ax``."""
    from matplotlib.patches import Circle, Polygon, Rectangle

    x0, y0, x1, y1 = world.bounds
    ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, ec="0.3", lw=1.0, ls="-", zorder=0))
    for ob in world.obstacles:
        if isinstance(ob, PolygonObstacle):
            ax.add_patch(Polygon(np.asarray(ob.vertices), closed=True, fc=OBSTACLE_FACE, ec="0.25", lw=0.8, zorder=1))
        elif isinstance(ob, CircleObstacle):
            ax.add_patch(Circle(ob.center, ob.radius, fc=OBSTACLE_FACE, ec="0.25", lw=0.8, zorder=1))
    if routes:
        for k, path in enumerate(routes):
            p = np.asarray(path, dtype=float).reshape(-1, 2)
            if len(p) > 1:
                ax.plot(
                    p[:, 0],
                    p[:, 1],
                    ls="--",
                    lw=0.6,
                    color=TARGET_COLOR if k == 0 else HUMAN_COLOR,
                    alpha=0.6,
                    zorder=2,
                    label="routes" if k == 0 else None,
                )
    rs = world.robot_start
    ax.plot([rs.x], [rs.y], marker="x", color=ROBOT_COLOR, ms=7, mew=1.5, ls="none", zorder=3, label="robot start")

    if state is not None:
        rb = state.robot
        if scan is not None:
            hit = scan.ranges < scan.range_max_m
            ang = scan.angles + rb.theta
            ends = np.column_stack((rb.x + scan.ranges * np.cos(ang), rb.y + scan.ranges * np.sin(ang)))
            segs = np.stack((np.broadcast_to([rb.x, rb.y], ends.shape), ends), axis=1)
            from matplotlib.collections import LineCollection

            ax.add_collection(LineCollection(list(segs), colors=LIDAR_COLOR, lw=0.3, alpha=0.35, zorder=2))
            ax.plot(ends[hit, 0], ends[hit, 1], ".", ms=2.5, color=LIDAR_COLOR, zorder=9, label="LiDAR hits")
        tgt = state.target
        people: list[tuple[Any, Any, float, str, str | None]] = [
            (tgt.position, tgt.velocity, tgt.radius, TARGET_COLOR, "target")
        ]
        for i in range(len(state.humans)):
            people.append(
                (
                    state.humans.positions[i],
                    state.humans.velocities[i],
                    float(state.humans.radii[i]),
                    HUMAN_COLOR,
                    "humans" if i == 0 else None,
                )
            )
        for pos, vel, r, color, label in people:
            xy = (float(pos[0]), float(pos[1]))
            ax.add_patch(Circle(xy, r, fc=color, ec="k", lw=0.5, alpha=0.9, zorder=5, label=label))
            if np.hypot(*vel) > 1e-6:
                ax.arrow(
                    pos[0],
                    pos[1],
                    vel[0],
                    vel[1],
                    width=0.02,
                    head_width=0.15,
                    length_includes_head=True,
                    color=color,
                    zorder=6,
                )
        # line of sight to the target
        t = state.target
        if state.target_visible:
            ax.plot(
                [rb.x, t.x],
                [rb.y, t.y],
                color="#2ca02c",
                lw=1.2,
                zorder=4,
                label=f"line of sight ({state.target_visible_fraction:.0%} visible)",
            )
        else:
            ax.plot(
                [rb.x, t.x],
                [rb.y, t.y],
                color="#d62728",
                lw=1.2,
                ls="--",
                zorder=4,
                label=f"target hidden ({state.target_visible_fraction:.0%} visible)",
            )
        corners = rect_corners(rb.x, rb.y, rb.theta, world.robot.length_m, world.robot.width_m)
        hit_any = bool(state.collisions)
        ax.add_patch(
            Polygon(
                corners,
                closed=True,
                fc=ROBOT_COLOR,
                ec="red" if hit_any else "k",
                lw=1.5 if hit_any else 0.8,
                alpha=0.85,
                zorder=7,
                label="robot",
            )
        )
        hl = 0.5 * world.robot.length_m
        ax.arrow(
            rb.x,
            rb.y,
            1.2 * hl * math.cos(rb.theta),
            1.2 * hl * math.sin(rb.theta),
            width=0.03,
            head_width=0.15,
            length_includes_head=True,
            color="w",
            zorder=8,
        )
    if planned_path is not None:
        p = np.asarray(planned_path, dtype=float).reshape(-1, 2)
        ax.plot(p[:, 0], p[:, 1], color="#d62728", lw=1.5, zorder=6, label="planned path")

    pad = 0.5
    ax.set_xlim(x0 - pad, x1 + pad)
    ax.set_ylim(y0 - pad, y1 + pad)
    ax.set_aspect("equal")
    ax.grid(True, color="0.9", lw=0.6, zorder=-1)
    ax.set_axisbelow(True)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    if title:
        ax.set_title(title)
    handles, labels = ax.get_legend_handles_labels()
    if handles:
        ax.legend(handles, labels, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7, framealpha=0.9)
    return ax


def render_png(path: str | Path, world: WorldSpec, *, dpi: int = 130, size_in: float = 7.0, **kw: Any) -> Path:
    """Render :func:`draw_world` to a PNG file at ``path``; keyword arguments go to
    ``draw_world``. Returns the path."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.figure import Figure

    x0, y0, x1, y1 = world.bounds
    aspect = (y1 - y0 + 1.0) / (x1 - x0 + 1.0)
    fig = Figure(figsize=(size_in * 1.3, max(2.5, size_in * aspect)))
    ax = fig.add_subplot(1, 1, 1)
    draw_world(ax, world, **kw)
    fig.tight_layout()
    out = Path(path)
    fig.savefig(out, dpi=dpi)
    return out
