"""Pictures of a world state (matplotlib, Agg): obstacles, bounds, robot footprint and
heading, target (orange) and humans (blue; pale when the robot cannot see them) with
velocity arrows, LiDAR rays, line of sight to the target (green if visible, red dashed if
not), routes and the robot start.

A picture is a static layer (:func:`draw_static`: bounds, obstacles, robot start, routes,
axes) and the moving parts (:class:`StateArtists`: people, robot, scan, line of sight,
planned path). :class:`StateArtists` creates its artists once and moves them for each new
state, so a replay (:mod:`followbench.replay`) redraws only what changed instead of the
whole figure. :func:`draw_world` is both layers for one state.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from followbench.sim.geometry import rect_corners
from followbench.types import CircleObstacle, LidarScan, PolygonObstacle, WorldSpec, WorldState

__all__ = ["StateArtists", "draw_static", "draw_world", "legend_handles", "render_png"]

TARGET_COLOR = "#E87B1C"
HUMAN_COLOR = "#1f77b4"
HUMAN_UNSEEN_COLOR = "#b9d3ea"  # a human the robot cannot see (not in its observation)
ROBOT_COLOR = "#287c1d"
OBSTACLE_FACE = "#9e9e9e"
LIDAR_COLOR = "#F44336"
SIGHT_COLOR = "#2ca02c"
HIDDEN_COLOR = "#d62728"
PATH_COLOR = "#d62728"


def draw_static(ax: Any, world: WorldSpec, *, routes: list[Any] | None = None, title: str | None = None) -> Any:
    """Draw what does not move: bounds, obstacles, people's ``routes`` (world frame, m),
    the robot start; set the limits, aspect, grid, axis labels and ``title``. Returns ``ax``."""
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
    return ax


class StateArtists:
    """The moving parts of a picture of ``world`` on ``ax``, created once.

    :meth:`update` moves them to a new state (world frame, metres). With ``animated``
    the artists are left out of a normal figure draw, so that a caller can draw the static
    layer once, keep it as a background and draw :attr:`artists` over it for each frame
    (matplotlib's blitting).
    """

    def __init__(self, ax: Any, world: WorldSpec, *, animated: bool = False) -> None:
        from matplotlib.collections import EllipseCollection
        from matplotlib.patches import Circle, FancyArrow, PathPatch, Polygon
        from matplotlib.path import Path

        self.ax, self.world = ax, world
        # the beams as one path (beam ends separated by NaN): moved by set_data, no Path per beam
        (self.rays,) = ax.plot([], [], color=LIDAR_COLOR, lw=0.3, alpha=0.35, zorder=2)
        (self.hits,) = ax.plot([], [], ".", ms=2.5, color=LIDAR_COLOR, zorder=9, label="LiDAR hits")
        (self.sight,) = ax.plot([], [], color=SIGHT_COLOR, lw=1.2, zorder=4)
        self.target = Circle((0.0, 0.0), 0.3, fc=TARGET_COLOR, ec="k", lw=0.5, alpha=0.9, zorder=5, label="target")
        ax.add_patch(self.target)
        self.humans = EllipseCollection(
            [],
            [],
            [],
            units="xy",
            offsets=np.zeros((0, 2)),
            offset_transform=ax.transData,
            edgecolors="k",
            linewidths=0.5,
            alpha=0.9,
            zorder=5,
        )
        ax.add_collection(self.humans, autolim=False)
        # velocity arrows: one compound path per colour (target, seen humans, unseen humans)
        self.arrows = {
            c: PathPatch(Path(np.zeros((1, 2))), color=c, zorder=6)
            for c in (TARGET_COLOR, HUMAN_COLOR, HUMAN_UNSEEN_COLOR)
        }
        for patch in self.arrows.values():
            ax.add_patch(patch)
        self.robot = Polygon(np.zeros((4, 2)), closed=True, fc=ROBOT_COLOR, alpha=0.85, zorder=7, label="robot")
        ax.add_patch(self.robot)
        self.heading = FancyArrow(0.0, 0.0, 1.0, 0.0, width=0.03, head_width=0.15, length_includes_head=True)
        self.heading.set(color="w", zorder=8)
        ax.add_patch(self.heading)
        (self.path,) = ax.plot([], [], color=PATH_COLOR, lw=1.5, zorder=6, label="planned path")
        self._all = sorted(
            [
                self.rays,
                self.hits,
                self.sight,
                self.target,
                self.humans,
                *self.arrows.values(),
                self.robot,
                self.heading,
                self.path,
            ],
            key=lambda a: a.get_zorder(),
        )
        for a in self._all:
            a.set_animated(animated)
            a.set_visible(False)

    @property
    def artists(self) -> list[Any]:
        """Every artist, in drawing order (zorder)."""
        return list(self._all)

    def update(self, state: WorldState | None, scan: LidarScan | None = None, planned_path: Any = None) -> None:
        """Move the artists to ``state`` (``None``: hide the people and the robot), the LiDAR
        ``scan`` taken at it (robot frame) and the planner's ``planned_path`` ((K, 2), world)."""
        if planned_path is not None:
            p = np.asarray(planned_path, dtype=float).reshape(-1, 2)
            self.path.set_data(p[:, 0], p[:, 1])
        self.path.set_visible(planned_path is not None)
        if state is None:
            for a in self._all:
                if a is not self.path:
                    a.set_visible(False)
            return
        rb = state.robot
        if scan is not None:
            ang = scan.angles + rb.theta
            ends = np.column_stack((rb.x + scan.ranges * np.cos(ang), rb.y + scan.ranges * np.sin(ang)))
            fan = np.full((len(ends), 3, 2), np.nan)
            fan[:, 0] = (rb.x, rb.y)
            fan[:, 1] = ends
            self.rays.set_data(fan[:, :, 0].ravel(), fan[:, :, 1].ravel())
            hit = scan.ranges < scan.range_max_m
            self.hits.set_data(ends[hit, 0], ends[hit, 1])
        self.rays.set_visible(scan is not None)
        self.hits.set_visible(scan is not None)

        t = state.target
        self.target.set_center((t.x, t.y))
        self.target.set_radius(t.radius)
        self.target.set_visible(True)
        H = len(state.humans)
        pos = np.asarray(state.humans.positions, dtype=float).reshape(H, 2)
        diam = 2.0 * np.asarray(state.humans.radii, dtype=float).reshape(H)
        seen = np.asarray(state.humans_visible, bool).reshape(-1)
        seen = seen if seen.shape == (H,) else np.ones(H, bool)
        self.humans.set_offsets(pos)
        _set_diameters(self.humans, diam)
        self.humans.set_facecolor([HUMAN_COLOR if s else HUMAN_UNSEEN_COLOR for s in seen])
        self.humans.set_visible(H > 0)

        vel = np.vstack(([t.vx, t.vy], np.asarray(state.humans.velocities, dtype=float).reshape(H, 2)))
        at = np.vstack(([t.x, t.y], pos))
        who = np.concatenate(([0], np.where(seen, 1, 2)))  # 0 target, 1 seen human, 2 unseen human
        for i, patch in enumerate(self.arrows.values()):
            mine = who == i
            path = arrow_path(at[mine], vel[mine], width=0.02, head_width=0.15)
            patch.set_path(path)
            patch.set_visible(len(path.vertices) > 0)

        self.sight.set_data([rb.x, t.x], [rb.y, t.y])
        self.sight.set_color(SIGHT_COLOR if state.target_visible else HIDDEN_COLOR)
        self.sight.set_linestyle("-" if state.target_visible else "--")
        frac = f"{state.target_visible_fraction:.0%} visible"
        self.sight.set_label(f"line of sight ({frac})" if state.target_visible else f"target hidden ({frac})")
        self.sight.set_visible(True)

        spec = self.world.robot
        hit_any = bool(state.collisions)
        self.robot.set_xy(rect_corners(rb.x, rb.y, rb.theta, spec.length_m, spec.width_m))
        self.robot.set_edgecolor("red" if hit_any else "k")
        self.robot.set_linewidth(1.5 if hit_any else 0.8)
        self.robot.set_visible(True)
        hl = 0.6 * spec.length_m
        self.heading.set_data(x=rb.x, y=rb.y, dx=hl * math.cos(rb.theta), dy=hl * math.sin(rb.theta))
        self.heading.set_visible(True)


def arrow_path(xy: Any, d: Any, *, width: float, head_width: float) -> Any:
    """Arrows from ``xy`` (N, 2) along ``d`` (N, 2), head included in the length, as one
    compound ``matplotlib.path.Path`` (the outline of matplotlib's ``FancyArrow`` with
    ``length_includes_head=True``, head length 1.5 head widths, for all N at once);
    zero-length arrows are left out."""
    from matplotlib.path import Path

    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    d = np.asarray(d, dtype=float).reshape(-1, 2)
    length = np.hypot(d[:, 0], d[:, 1])
    keep = length > 1e-6
    xy, d, length = xy[keep], d[keep], length[keep]
    n = len(length)
    if n == 0:
        return Path(np.zeros((0, 2)))
    hw, hl, w = head_width, 1.5 * head_width, width
    # tip at the origin, the arrow along -x: FancyArrow's "full" outline (8 points, tip twice)
    xs = np.broadcast_to(np.array([0.0, -hl, -hl, 0.0, 0.0, -hl, -hl, 0.0]), (n, 8)).copy()
    xs[:, 3:5] = -length[:, None]
    ys = np.broadcast_to(np.array([0.0, -hw / 2, -w / 2, -w / 2, w / 2, w / 2, hw / 2, 0.0]), (n, 8))
    c, s = (d / length[:, None]).T
    tip = xy + d
    px = xs * c[:, None] - ys * s[:, None] + tip[:, 0:1]
    py = xs * s[:, None] + ys * c[:, None] + tip[:, 1:2]
    verts = np.stack((px, py), axis=-1)  # (n, 8, 2)
    verts = np.concatenate((verts, verts[:, :1]), axis=1).reshape(-1, 2)  # + the closing point
    codes = np.full((n, 9), Path.LINETO, dtype=Path.code_type)
    codes[:, 0] = Path.MOVETO
    codes[:, -1] = Path.CLOSEPOLY
    return Path(verts, codes.ravel())


def _set_diameters(coll: Any, diam: np.ndarray) -> None:
    """Sizes of an EllipseCollection of circles (data units)."""
    if hasattr(coll, "set_widths"):  # matplotlib >= 3.9
        coll.set_widths(diam)
        coll.set_heights(diam)
        coll.set_angles(np.zeros(len(diam)))
    else:  # 3.8 keeps the half-axes in private fields
        coll._widths = coll._heights = 0.5 * np.asarray(diam, dtype=float).ravel()
        coll._angles = np.zeros(len(diam))
        coll.stale = True


def legend_handles(
    *,
    scan: bool = True,
    humans: bool = True,
    unseen: bool = True,
    sight: bool = True,
    path: bool = True,
    routes: bool = False,
    robot_trail: bool = False,
    contacts: bool = False,
) -> list[Any]:
    """Proxy artists for a fixed legend of a replay (the same legend on every frame)."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    out: list[Any] = []
    if robot_trail:
        out.append(Line2D([], [], color=ROBOT_COLOR, lw=1.0, alpha=0.7, label="robot trail"))
        out.append(Line2D([], [], color=TARGET_COLOR, lw=0.8, alpha=0.5, label="target trail"))
    if routes:
        out.append(Line2D([], [], color=TARGET_COLOR, ls="--", lw=0.6, alpha=0.6, label="routes"))
    out.append(Line2D([], [], marker="x", color=ROBOT_COLOR, ms=7, mew=1.5, ls="none", label="robot start"))
    if scan:
        out.append(Line2D([], [], marker=".", ms=2.5, color=LIDAR_COLOR, ls="none", label="LiDAR hits"))
    out.append(Patch(fc=TARGET_COLOR, ec="k", lw=0.5, label="target"))
    if humans:
        out.append(Patch(fc=HUMAN_COLOR, ec="k", lw=0.5, label="humans"))
    if humans and unseen:
        out.append(Patch(fc=HUMAN_UNSEEN_COLOR, ec="k", lw=0.5, label="humans not seen"))
    if sight:
        out.append(Line2D([], [], color=SIGHT_COLOR, lw=1.2, label="line of sight"))
        out.append(Line2D([], [], color=HIDDEN_COLOR, lw=1.2, ls="--", label="target hidden"))
    out.append(Patch(fc=ROBOT_COLOR, ec="k", lw=0.8, label="robot"))
    if path:
        out.append(Line2D([], [], color=PATH_COLOR, lw=1.5, label="planned path"))
    if contacts:
        out.append(Line2D([], [], marker="x", color=HIDDEN_COLOR, ms=8, mew=2, ls="none", label="contacts"))
    return out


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
    draw_static(ax, world, routes=routes, title=title)
    StateArtists(ax, world).update(state, scan, planned_path)
    handles = [h for h in ax.get_legend_handles_labels()[0] if h.get_visible()]
    handles.sort(key=lambda h: _LEGEND_ORDER.get(h.get_label(), 50))
    if state is not None:
        H = len(state.humans)
        if H:
            from matplotlib.patches import Patch

            seen = np.asarray(state.humans_visible, bool).reshape(-1)
            handles.append(Patch(fc=HUMAN_COLOR, ec="k", lw=0.5, label="humans"))
            if seen.shape == (H,) and not seen.all():
                handles.append(Patch(fc=HUMAN_UNSEEN_COLOR, ec="k", lw=0.5, label="humans not seen"))
            handles.sort(key=lambda h: _LEGEND_ORDER.get(h.get_label(), 50))
    if handles:
        ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7, framealpha=0.9)
    return ax


_LEGEND_ORDER = {"routes": 0, "robot start": 1, "LiDAR hits": 2, "target": 3, "humans": 4, "humans not seen": 5}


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
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=dpi)
    return out
