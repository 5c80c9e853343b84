"""Replays of episode logs: one frame as PNG, or the whole episode as GIF or MP4.

Each frame shows the static world (obstacles, bounds), the robot footprint and heading,
the target (orange) and the humans (blue) with velocity arrows, the LiDAR scan (not in
the log: recomputed exactly from the logged poses with :class:`followbench.sim.lidar.Lidar`
when the world is known; LiDAR noise and dropout are not reproduced), the planner's
planned path at that step, the line of sight to the target (green when visible, red
dashed when not), the robot's and the target's trails, collisions (the footprint outlined
in red, the object that was hit ringed, earlier contacts marked with a red x), and a
caption with time, step, planner mode, and on the last frame the termination reason.

The drawing of one state is :func:`followbench.sim.render.draw_world`; frames are drawn
with matplotlib's Agg canvas and written with Pillow (GIF, always available with
matplotlib) or imageio + imageio-ffmpeg (MP4, ``pip install 'followbench-core[render]'``).
"""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path
from typing import Any

import numpy as np

from followbench.episode import COLLISION_NAMES, EpisodeLog
from followbench.errors import FollowbenchError, ParamError

__all__ = ["render_log"]

_WIDTH_PX = 960
_TOP_PX = 40
_BOTTOM_PX = 100
_DPI = 100
_COLLISION = "#d62728"


def _world(log: EpisodeLog) -> Any:
    """The log's WorldSpec, or a bare one spanning the data (real-robot logs have none)."""
    from followbench.serialize import world_from_dict
    from followbench.types import AgentSpec, RobotState, WorldSpec

    data = log.header.get("world")
    if isinstance(data, dict):
        try:
            return world_from_dict(data), True
        except Exception:  # noqa: BLE001 - an older or foreign header: draw without the map
            pass
    pts = [log.robot_pose[:, :2], log.target_pos]
    if log.humans_pos is not None and log.humans_pos.size:
        pts.append(log.humans_pos.reshape(-1, 2))
    allp = np.concatenate(pts)
    lo, hi = np.nanmin(allp, axis=0) - 1.0, np.nanmax(allp, axis=0) + 1.0
    x, y, th = (float(v) for v in log.robot_pose[0])
    tx, ty = (float(v) for v in log.target_pos[0])
    world = WorldSpec(
        bounds=(float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])),
        obstacles=(),
        robot_start=RobotState(x=x, y=y, theta=th),
        target=AgentSpec(id=0, start=(tx, ty), waypoints=()),
        humans=(),
    )
    return world, False


class _Scene:
    """Everything needed to draw frame ``k`` of ``log``."""

    def __init__(self, log: EpisodeLog) -> None:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        self.log = log
        self.world, self.has_world = _world(log)
        self.lidar = self._lidar()
        x0, y0, x1, y1 = self.world.bounds
        aspect = (y1 - y0 + 1.0) / max(x1 - x0 + 1.0, 1e-6)
        # the map takes 68% of the width (legend on the right), keeps its aspect; fixed pixel margins for
        # the title (top) and the axis label and two caption lines (bottom); sizes a multiple of 16 px (MP4)
        map_w = 0.68 * _WIDTH_PX
        map_h = float(np.clip(map_w * aspect, 220.0, 1000.0))
        h_px = int(map_h + _TOP_PX + _BOTTOM_PX)
        h_px += (-h_px) % 16
        self.h_px = h_px
        self.fig = Figure(figsize=(_WIDTH_PX / _DPI, h_px / _DPI), dpi=_DPI)
        self.canvas = FigureCanvasAgg(self.fig)
        self.ax = self.fig.add_axes((0.07, _BOTTOM_PX / h_px, 0.68, map_h / h_px))
        h = log.header
        planner = (h.get("planner") or {}).get("name", "planner")
        scenario = (h.get("scenario") or {}).get("name", h.get("source", "episode"))
        follow = h.get("follow") or {}
        fol = f", {follow.get('mode', '')} {follow.get('distance_m', '')} m" if follow else ""
        self.title = f"{planner} on {scenario}, seed {h.get('seed', '?')}{fol}"

    def _lidar(self) -> Any:
        if not self.has_world:
            return None
        try:
            from followbench.sim.lidar import Lidar
            from followbench.sim.world import compile_world

            static = compile_world(self.world)
            return Lidar(self.world.lidar), static
        except Exception:  # noqa: BLE001 - no simulator installed: no scan
            return None

    def _state(self, k: int) -> Any:
        from followbench.types import Collision, People, Person, RobotState, WorldState

        log = self.log
        x, y, th = (float(v) for v in log.robot_pose[k])
        v, w = (float(u) for u in log.robot_vel[k])
        tv = log.target_vel[k] if log.target_vel is not None else (0.0, 0.0)
        t_r = float(getattr(self.world.target, "radius", 0.3))
        target = Person(
            id=0,
            x=float(log.target_pos[k, 0]),
            y=float(log.target_pos[k, 1]),
            vx=float(tv[0]),
            vy=float(tv[1]),
            radius=t_r,
        )
        H = int(log.humans_ids.shape[0])
        if log.humans_pos is not None and H:
            vel = log.humans_vel[k] if log.humans_vel is not None else np.zeros((H, 2))
            humans = People(ids=log.humans_ids, positions=log.humans_pos[k], velocities=vel, radii=log.humans_radii)
            hvis = log.humans_visible[k] if log.humans_visible is not None else np.ones(H, bool)
        else:
            humans, hvis = People.empty(), np.zeros(0, bool)
        visible = bool(log.target_visible[k]) if log.target_visible is not None else True
        frac = float(log.target_visible_frac[k]) if log.target_visible_frac is not None else float(visible)
        collisions: tuple[Any, ...] = ()
        if log.collision is not None and bool(log.collision[k]):
            kind = COLLISION_NAMES.get(int(log.collision_kind[k]) if log.collision_kind is not None else 0, "none")
            idx = int(log.collision_index[k]) if log.collision_index is not None else -1
            if kind != "none":
                collisions = (Collision(kind=kind, index=idx),)  # type: ignore[arg-type]
        return WorldState(
            step=k,
            t_s=float(log.t_s[k]),
            robot=RobotState(x=x, y=y, theta=th, v=v, w=w),
            target=target,
            humans=humans,
            target_visible=visible,
            target_visible_fraction=frac,
            humans_visible=np.asarray(hvis, bool),
            collisions=collisions,
        )

    def _scan(self, state: Any) -> Any:
        if self.lidar is None:
            return None
        from followbench.types import LidarScan

        lidar, static = self.lidar
        people = [(state.target.x, state.target.y, state.target.radius)]
        people += [(float(p[0]), float(p[1]), float(r)) for p, r in zip(state.humans.positions, state.humans.radii)]
        circles = np.concatenate([np.asarray(static.circles, float).reshape(-1, 3), np.asarray(people, float)])
        r = state.robot
        try:
            ranges = lidar.ranges(r.x, r.y, r.theta, static.segments, circles)
        except Exception:  # noqa: BLE001 - never fail a replay for the scan
            return None
        spec = self.world.lidar
        ranges = np.clip(np.where(np.isfinite(ranges), ranges, spec.range_max_m), spec.range_min_m, spec.range_max_m)
        return LidarScan(
            angles=spec.angles(), ranges=ranges, range_max_m=spec.range_max_m, range_min_m=spec.range_min_m
        )

    def draw(self, k: int) -> None:
        from matplotlib.patches import Circle

        from followbench.sim.render import draw_world

        log, ax = self.log, self.ax
        ax.clear()
        for t in list(self.fig.texts):
            t.remove()
        state = self._state(k)
        path = log.planned_path(k) if k < log.n_steps else None
        ax.plot(log.target_pos[: k + 1, 0], log.target_pos[: k + 1, 1], color="#E87B1C", lw=0.8, alpha=0.5, zorder=3)
        ax.plot(
            log.robot_pose[: k + 1, 0],
            log.robot_pose[: k + 1, 1],
            color="#287c1d",
            lw=1.0,
            alpha=0.7,
            zorder=3,
            label="robot trail",
        )
        draw_world(ax, self.world, state=state, scan=self._scan(state), planned_path=path, title=self.title)
        if log.collision is not None:
            past = np.flatnonzero(log.collision[: k + 1])
            if past.size:
                ax.plot(
                    log.robot_pose[past, 0],
                    log.robot_pose[past, 1],
                    "x",
                    color=_COLLISION,
                    ms=8,
                    mew=2,
                    zorder=10,
                    label="contacts",
                )
        for c in state.collisions:
            if c.kind == "human" and 0 <= c.index < len(state.humans):
                xy, rad = state.humans.positions[c.index], float(state.humans.radii[c.index])
            elif c.kind == "target":
                xy, rad = (state.target.x, state.target.y), state.target.radius
            else:
                xy, rad = None, 0.0
            if xy is not None:
                ax.add_patch(
                    Circle((float(xy[0]), float(xy[1])), rad + 0.2, fill=False, ec=_COLLISION, lw=2.5, zorder=11)
                )
            elif c.kind == "obstacle" and 0 <= c.index < len(self.world.obstacles):
                self._outline_obstacle(c.index)
        mode = ""
        if log.planner_mode is not None and log.n_steps:
            mode = str(log.planner_mode[min(k, log.n_steps - 1)])
        caption = f"t = {float(log.t_s[k]):.1f} s   step {k}/{log.n_steps}"
        if mode:
            caption += f"   planner: {mode}"
        if state.collisions:
            caption += f"   COLLISION ({state.collisions[0].kind})"
        self.fig.text(
            0.07,
            34 / self.h_px,
            caption,
            fontsize=10,
            family="monospace",
            color=_COLLISION if state.collisions else "0.1",
        )
        if k == log.n_samples - 1:
            err = log.header.get("error")
            end = f"termination: {log.termination}" + (f" ({_short(str(err), 90)})" if err else "")
            self.fig.text(
                0.07,
                10 / self.h_px,
                end,
                fontsize=10,
                weight="bold",
                color="0.1" if log.termination == "completed" else _COLLISION,
            )

    def _outline_obstacle(self, i: int) -> None:
        from matplotlib.patches import Circle, Polygon

        from followbench.types import CircleObstacle

        ob = self.world.obstacles[i]
        if isinstance(ob, CircleObstacle):
            patch: Any = Circle(ob.center, ob.radius, fill=False, ec=_COLLISION, lw=2.5, zorder=11)
        else:
            patch = Polygon(np.asarray(ob.vertices), closed=True, fill=False, ec=_COLLISION, lw=2.5, zorder=11)
        self.ax.add_patch(patch)

    def rgb(self) -> np.ndarray:
        self.canvas.draw()
        return np.asarray(self.canvas.buffer_rgba())[..., :3].copy()


def _short(text: str, n: int) -> str:
    text = " ".join(text.split())
    return text if len(text) <= n else text[: n - 3] + "..."


def _frames(n_samples: int, stride: int) -> list[int]:
    ks = list(range(0, n_samples, stride))
    if ks[-1] != n_samples - 1:
        ks.append(n_samples - 1)  # always end on the final state
    return ks


def render_log(log: EpisodeLog, out_path: str | Path, step: int | None = None, fps: int = 10, stride: int = 1) -> Path:
    """Render ``log`` to ``out_path``: ``.png`` (the state at ``step``, default the last
    one), ``.gif`` or ``.mp4`` (every ``stride``-th state at ``fps`` frames per second, the
    final state always included). Returns the path written."""
    out = Path(out_path)
    suffix = out.suffix.lower()
    if suffix not in (".png", ".gif", ".mp4"):
        raise ParamError(f"replay output must end in .png, .gif or .mp4, got {str(out)!r}")
    if not (isinstance(fps, int) and 1 <= fps <= 60):
        raise ParamError(f"fps must be an integer in [1, 60], got {fps!r}")
    if not (isinstance(stride, int) and stride >= 1):
        raise ParamError(f"stride must be an integer >= 1, got {stride!r}")
    T = log.n_samples
    if T == 0:
        raise ParamError("the log has no samples")
    if step is not None and not (0 <= step < T):
        raise ParamError(f"step must be in [0, {T - 1}] for this log ({log.n_steps} steps), got {step}")
    if suffix == ".mp4" and (
        importlib.util.find_spec("imageio") is None or importlib.util.find_spec("imageio_ffmpeg") is None
    ):
        raise FollowbenchError(
            "MP4 replays need imageio and imageio-ffmpeg: pip install 'followbench-core[render]' (or write a .gif)"
        )
    out.parent.mkdir(parents=True, exist_ok=True)
    scene = _Scene(log)
    if suffix == ".png":
        scene.draw(T - 1 if step is None else step)
        scene.fig.savefig(out, dpi=_DPI)
        return out
    ks = _frames(T, stride)
    if suffix == ".gif":
        _write_gif(out, scene, ks, fps)
    else:
        _write_mp4(out, scene, ks, fps)
    return out


def _write_gif(out: Path, scene: _Scene, ks: list[int], fps: int) -> None:
    from PIL import Image

    frames = []
    for k in ks:
        scene.draw(k)
        # an adaptive palette per frame keeps the thin lines and small markers legible
        frames.append(Image.fromarray(scene.rgb()).quantize(colors=128, method=Image.Quantize.FASTOCTREE))
    durations = [round(1000 / fps)] * len(frames)
    durations[-1] = max(durations[-1], 2000)  # hold the final state
    tmp = out.with_name(out.name + ".tmp")
    frames[0].save(
        tmp,
        format="GIF",
        save_all=True,
        append_images=frames[1:],
        duration=durations,
        loop=0,
        optimize=False,
        disposal=1,
    )
    tmp.replace(out)


def _write_mp4(out: Path, scene: _Scene, ks: list[int], fps: int) -> None:
    import imageio.v2 as iio

    tmp = out.with_name(out.stem + ".tmp.mp4")
    writer = iio.get_writer(str(tmp), fps=fps, codec="libx264", macro_block_size=16, quality=7, pixelformat="yuv420p")
    try:
        for k in ks:
            scene.draw(k)
            writer.append_data(scene.rgb())
        for _ in range(max(1, math.ceil(fps * 1.5))):  # hold the final state
            writer.append_data(scene.rgb())
    finally:
        writer.close()
    tmp.replace(out)
