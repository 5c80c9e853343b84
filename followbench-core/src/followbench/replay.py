"""Replays of episode logs: one frame as PNG, or the whole episode as GIF or MP4.

Each frame shows the static world (obstacles, bounds), the robot footprint and heading,
the target (orange) and the humans (blue; pale when the robot cannot see them) with
velocity arrows, the LiDAR scan (not in the log: recomputed exactly from the logged poses
with :class:`followbench.sim.lidar.Lidar` when the world is known; LiDAR noise and dropout
are not reproduced), the planner's planned path at that step, the line of sight to the
target (green when visible, red dashed when not), the robot's and the target's trails,
collisions (the footprint outlined in red, the object that was hit ringed, earlier
contacts marked with a red x), and a caption with time, step, the target's visible
fraction, the planner mode, and on the last frame the termination reason.

Speed: the static layer (world, axes, legend, title) is drawn once and kept as a
background; each frame restores it and draws only the moving artists
(:class:`followbench.sim.render.StateArtists`), which are created once and moved (matplotlib
blitting on the Agg canvas). By default a replay draws every second step
(:func:`default_stride`) at 10 frames per second, so it plays at twice real time. GIFs are
written with Pillow (always available with matplotlib), MP4 with imageio + imageio-ffmpeg
(``pip install 'followbench-core[render]'``).
"""

from __future__ import annotations

import importlib.util
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from followbench.episode import COLLISION_NAMES, EpisodeLog
from followbench.errors import FollowbenchError, ParamError

__all__ = ["MAX_DEFAULT_FRAMES", "default_stride", "frame_steps", "mp4_available", "render_log"]

_WIDTH_PX = 960
_TOP_PX = 40
_BOTTOM_PX = 100
_DPI = 100
_COLLISION = "#d62728"
#: Default frames of a replay at most: longer episodes get a larger default stride.
MAX_DEFAULT_FRAMES = 400

#: ``progress(done, total)``: called after each frame is drawn.
Progress = Callable[[int, int], None]


def mp4_available() -> bool:
    """Whether MP4 replays can be written (imageio and imageio-ffmpeg are installed)."""
    return importlib.util.find_spec("imageio") is not None and importlib.util.find_spec("imageio_ffmpeg") is not None


def default_stride(n_samples: int) -> int:
    """Every second step (twice real time at 10 frames per second), or more for episodes
    that would give over :data:`MAX_DEFAULT_FRAMES` frames."""
    return max(2, math.ceil(n_samples / MAX_DEFAULT_FRAMES))


def frame_steps(n_samples: int, stride: int) -> list[int]:
    """The samples a replay draws: every ``stride``-th one, always ending on the final state."""
    ks = list(range(0, n_samples, stride))
    if ks[-1] != n_samples - 1:
        ks.append(n_samples - 1)
    return ks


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
    """The figure of ``log``: a static background drawn once and the moving artists, so
    that :meth:`frame` draws only what changes."""

    def __init__(self, log: EpisodeLog) -> None:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
        from matplotlib.patches import Circle

        from followbench.sim.render import StateArtists, draw_static, legend_handles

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
        self.ax = ax = self.fig.add_axes((0.07, _BOTTOM_PX / h_px, 0.68, map_h / h_px))
        h = log.header
        planner = (h.get("planner") or {}).get("name", "planner")
        scenario = (h.get("scenario") or {}).get("name", h.get("source", "episode"))
        follow = h.get("follow") or {}
        fol = f", {follow.get('mode', '')} {follow.get('distance_m', '')} m" if follow else ""
        self.title = f"{planner} on {scenario}, seed {h.get('seed', '?')}{fol}"

        draw_static(ax, self.world, title=self.title)
        (self.target_trail,) = ax.plot([], [], color="#E87B1C", lw=0.8, alpha=0.5, zorder=3)
        (self.robot_trail,) = ax.plot([], [], color="#287c1d", lw=1.0, alpha=0.7, zorder=3)
        self.people = StateArtists(ax, self.world, animated=True)
        (self.contacts,) = ax.plot([], [], "x", color=_COLLISION, ms=8, mew=2, zorder=10)
        self.ring = Circle((0.0, 0.0), 1.0, fill=False, ec=_COLLISION, lw=2.5, zorder=11)
        ax.add_patch(self.ring)
        hit = log.collision if log.collision is not None else np.zeros(log.n_samples, bool)
        kinds = log.collision_kind if log.collision_kind is not None else np.zeros(log.n_samples, np.int8)
        idx = log.collision_index if log.collision_index is not None else np.full(log.n_samples, -1)
        self.outlines = {
            int(i): self._outline_obstacle(int(i))
            for i in np.unique(idx[np.asarray(hit, bool) & (kinds == 1)])
            if 0 <= int(i) < len(self.world.obstacles)
        }
        # the two caption lines change every frame: drawn with Pillow onto the finished frame
        # (matplotlib lays out and rasterises text glyph by glyph: 4x the cost of the rest of a frame)
        self.caption: tuple[str, str] = ("", "")
        self.ending: tuple[str, str] = ("", "")
        self._fonts = _caption_fonts()
        self._moving = [self.target_trail, self.robot_trail, self.contacts, self.ring, *self.outlines.values()]
        for a in self._moving:
            a.set_animated(True)
            a.set_visible(False)

        has_path = log.path_offsets is not None and log.path_points is not None and len(log.path_points) > 0
        unseen = log.humans_visible is not None and bool(np.size(log.humans_visible)) and not log.humans_visible.all()
        ax.legend(
            handles=legend_handles(
                scan=self.lidar is not None,
                humans=int(log.humans_ids.shape[0]) > 0,
                unseen=unseen,
                path=has_path,
                robot_trail=True,
                contacts=bool(np.any(hit[:-1])),  # a contact is marked x from the next sample on
            ),
            loc="upper left",
            bbox_to_anchor=(1.01, 1.0),
            fontsize=7,
            framealpha=0.9,
        )
        self.canvas.draw()  # the static layer; the animated artists are left out
        self.background = self.canvas.copy_from_bbox(self.fig.bbox)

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

    def _outline_obstacle(self, i: int) -> Any:
        from matplotlib.patches import Circle, Polygon

        from followbench.types import CircleObstacle

        ob = self.world.obstacles[i]
        if isinstance(ob, CircleObstacle):
            patch: Any = Circle(ob.center, ob.radius, fill=False, ec=_COLLISION, lw=2.5, zorder=11)
        else:
            patch = Polygon(np.asarray(ob.vertices), closed=True, fill=False, ec=_COLLISION, lw=2.5, zorder=11)
        self.ax.add_patch(patch)
        return patch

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

    def update(self, k: int) -> None:
        """Move every artist to sample ``k``."""
        log = self.log
        state = self._state(k)
        path = log.planned_path(k) if k < log.n_steps else None
        self.target_trail.set_data(log.target_pos[: k + 1, 0], log.target_pos[: k + 1, 1])
        self.robot_trail.set_data(log.robot_pose[: k + 1, 0], log.robot_pose[: k + 1, 1])
        self.target_trail.set_visible(True)
        self.robot_trail.set_visible(True)
        self.people.update(state, self._scan(state), path)
        # earlier contacts only: the current one is the red footprint and the ringed object
        past = np.flatnonzero(log.collision[:k]) if log.collision is not None else np.zeros(0, int)
        self.contacts.set_data(log.robot_pose[past, 0], log.robot_pose[past, 1])
        self.contacts.set_visible(past.size > 0)
        self.ring.set_visible(False)
        for patch in self.outlines.values():
            patch.set_visible(False)
        for c in state.collisions:
            if c.kind == "human" and 0 <= c.index < len(state.humans):
                xy, rad = state.humans.positions[c.index], float(state.humans.radii[c.index])
            elif c.kind == "target":
                xy, rad = (state.target.x, state.target.y), state.target.radius
            else:
                xy, rad = None, 0.0
            if xy is not None:
                self.ring.set_center((float(xy[0]), float(xy[1])))
                self.ring.set_radius(rad + 0.2)
                self.ring.set_visible(True)
            elif c.kind == "obstacle" and c.index in self.outlines:
                self.outlines[c.index].set_visible(True)
        caption = f"t = {float(log.t_s[k]):.1f} s   step {k}/{log.n_steps}"
        caption += f"   target {'visible' if state.target_visible else 'HIDDEN'} ({state.target_visible_fraction:.0%})"
        if log.planner_mode is not None and log.n_steps:
            mode = str(log.planner_mode[min(k, log.n_steps - 1)])
            if mode:
                caption += f"   planner: {mode}"
        if state.collisions:
            caption += f"   COLLISION ({state.collisions[0].kind})"
        self.caption = (caption, _COLLISION if state.collisions else _INK)
        self.ending = ("", _INK)
        if k == log.n_samples - 1:
            err = log.header.get("error")
            end = f"termination: {log.termination}" + (f" ({_short(str(err), 90)})" if err else "")
            self.ending = (end, _INK if log.termination == "completed" else _COLLISION)

    def image(self, k: int) -> Any:
        """The picture of sample ``k`` as an RGB ``PIL.Image``: the background, the moving
        artists, the caption."""
        from PIL import Image, ImageDraw

        self.update(k)
        self.canvas.restore_region(self.background)
        moving = sorted([*self._moving, *self.people.artists], key=lambda a: a.get_zorder())
        for a in moving:
            if a.get_visible():
                self.ax.draw_artist(a)
        w, h = self.canvas.get_width_height()
        img = Image.frombuffer("RGBA", (w, h), self.canvas.buffer_rgba(), "raw", "RGBA", 0, 1).convert("RGB")
        draw = ImageDraw.Draw(img)
        x = round(0.07 * _WIDTH_PX)
        for (text, color), font, y in ((self.caption, self._fonts[0], 34), (self.ending, self._fonts[1], 10)):
            if text:
                draw.text((x, self.h_px - y), text, fill=color, font=font, anchor="ls")
        return img

    def frame(self, k: int) -> np.ndarray:
        """The picture of sample ``k``, (H, W, 3) uint8."""
        return np.asarray(self.image(k))


_INK = "#1a1a1a"


def _caption_fonts() -> tuple[Any, Any]:
    """DejaVu Sans Mono and DejaVu Sans Bold at 10 pt (matplotlib ships both)."""
    import matplotlib
    from PIL import ImageFont

    folder = Path(matplotlib.get_data_path()) / "fonts" / "ttf"
    px = 10 * _DPI / 72
    try:
        return (
            ImageFont.truetype(str(folder / "DejaVuSansMono.ttf"), size=px),
            ImageFont.truetype(str(folder / "DejaVuSans-Bold.ttf"), size=px),
        )
    except OSError:  # a matplotlib build without its fonts
        return ImageFont.load_default(px), ImageFont.load_default(px)


def _short(text: str, n: int) -> str:
    text = " ".join(text.split())
    return text if len(text) <= n else text[: n - 3] + "..."


def render_log(
    log: EpisodeLog,
    out_path: str | Path,
    step: int | None = None,
    fps: int = 10,
    stride: int | None = None,
    progress: Progress | None = None,
) -> Path:
    """Render ``log`` to ``out_path``: ``.png`` (the state at ``step``, default the last
    one), ``.gif`` or ``.mp4`` (every ``stride``-th state, default :func:`default_stride`,
    at ``fps`` frames per second, the final state always included and held for 2 s).
    ``progress(done, total)`` is called after each frame. Returns the path written."""
    out = Path(out_path)
    suffix = out.suffix.lower()
    if suffix not in (".png", ".gif", ".mp4"):
        raise ParamError(f"replay output must end in .png, .gif or .mp4, got {str(out)!r}")
    if not (isinstance(fps, int) and 1 <= fps <= 60):
        raise ParamError(f"fps must be an integer in [1, 60], got {fps!r}")
    if stride is not None and not (isinstance(stride, int) and stride >= 1):
        raise ParamError(f"stride must be an integer >= 1, got {stride!r}")
    T = log.n_samples
    if T == 0:
        raise ParamError("the log has no samples")
    if step is not None and not (0 <= step < T):
        raise ParamError(f"step must be in [0, {T - 1}] for this log ({log.n_steps} steps), got {step}")
    if suffix == ".mp4" and not mp4_available():
        raise FollowbenchError(
            "MP4 replays need imageio and imageio-ffmpeg: pip install 'followbench-core[render]' (or write a .gif)"
        )
    out.parent.mkdir(parents=True, exist_ok=True)
    scene = _Scene(log)
    if suffix == ".png":
        tmp = out.with_name(out.name + ".tmp")
        scene.image(T - 1 if step is None else step).save(tmp, format="PNG")
        tmp.replace(out)
        if progress is not None:
            progress(1, 1)
        return out
    ks = frame_steps(T, default_stride(T) if stride is None else stride)
    if suffix == ".gif":
        _write_gif(out, scene, ks, fps, progress)
    else:
        _write_mp4(out, scene, ks, fps, progress)
    return out


def _write_gif(out: Path, scene: _Scene, ks: list[int], fps: int, progress: Progress | None) -> None:
    from PIL import Image

    # one palette for the whole replay, from a few frames spread over it: mapping a frame onto
    # a fixed palette is 5x faster than quantising each frame, and unchanged pixels keep their
    # index, so each GIF frame stores only the region that changed
    sample = [scene.frame(k) for k in sorted({ks[0], ks[len(ks) // 3], ks[2 * len(ks) // 3], ks[-1]})]
    palette = Image.fromarray(np.concatenate(sample, axis=0)).quantize(colors=255, method=Image.Quantize.FASTOCTREE)
    frames = []
    for i, k in enumerate(ks):
        frames.append(scene.image(k).quantize(palette=palette, dither=Image.Dither.NONE))
        if progress is not None:
            progress(i + 1, len(ks))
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
        optimize=True,  # pixels equal to the previous frame's become transparent: half the size, same picture
        disposal=1,
    )
    tmp.replace(out)


def _write_mp4(out: Path, scene: _Scene, ks: list[int], fps: int, progress: Progress | None) -> None:
    import imageio.v2 as iio

    tmp = out.with_name(out.stem + ".tmp.mp4")
    writer = iio.get_writer(
        str(tmp),
        fps=fps,
        codec="libx264",
        macro_block_size=16,
        quality=7,
        pixelformat="yuv420p",
        ffmpeg_params=["-preset", "veryfast"],  # half the encoding time of the default preset, about the same size
    )
    try:
        for i, k in enumerate(ks):
            last = scene.frame(k)
            writer.append_data(last)
            if progress is not None:
                progress(i + 1, len(ks))
        for _ in range(max(1, math.ceil(fps * 2.0))):  # hold the final state
            writer.append_data(last)
    finally:
        writer.close()
    tmp.replace(out)
