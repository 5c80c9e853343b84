"""The episode runner: one planner, one world, one seed -> an :class:`EpisodeLog`.

Synchronous protocol (the paper's): at each step the planner is called once with the
observation at ``t_k``; the simulated clock advances by ``dt`` only after it returns.
The wall time of every call is recorded. A planner that raises, returns something that
is not a finite command, or exceeds the per-call time cap ends its episode with
``termination = "planner_error"`` and the error text in the log; the caller (a sweep)
goes on. Commands beyond the robot's limits are clipped by the simulated base and
counted (``cmd_clipped``).

Real-time mode (``realtime=True``): a call that takes longer than ``dt`` costs
``ceil(wall / dt) - 1`` extra steps during which the base keeps executing the previous
command, so slow planners pay for their slowness.
"""

from __future__ import annotations

import math
import time
import traceback
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from followbench import __version__
from followbench.episode import COLLISION_KINDS, EpisodeLog
from followbench.errors import FollowbenchError, ParamError
from followbench.params import ParamSpec, resolve_params
from followbench.protocols import Planner
from followbench.seeding import streams
from followbench.serialize import to_jsonable
from followbench.types import Command, StepResult, WorldSpec

#: Default per-call wall-time cap (s). Generous: it catches hung planners, it does not
#: judge speed (use real-time mode for that).
DEFAULT_PLAN_TIME_CAP_S = 5.0


class PlannerFailure(Exception):
    """Internal: the planner broke the contract during an episode."""


@dataclass(frozen=True, slots=True, kw_only=True)
class RunOptions:
    """How to run an episode.

    ``max_steps`` overrides the protocol's N_max; ``plan_time_cap_s`` is the per-call
    cap; ``episode_time_cap_s`` caps the episode's total wall time (termination
    ``timeout``); ``stop_on_lost`` ends the episode once the target has been invisible
    for longer than the search timeout (0.5 N_min); ``record_paths`` stores the
    planner's planned paths for replays.
    """

    max_steps: int | None = None
    plan_time_cap_s: float = DEFAULT_PLAN_TIME_CAP_S
    episode_time_cap_s: float | None = None
    realtime: bool = False
    stop_on_lost: bool = False
    record_paths: bool = True


class _Recorder:
    """Preallocated arrays for an episode of at most ``n`` steps and ``H`` humans."""

    def __init__(self, n: int, ids: np.ndarray, radii: np.ndarray) -> None:
        self.n, self.H = n, len(ids)
        self._ids, self._radii = ids, radii
        T, H = n + 1, self.H
        self.t_s = np.zeros(T)
        self.robot_pose = np.zeros((T, 3))
        self.robot_vel = np.zeros((T, 2))
        self.target_pos = np.zeros((T, 2))
        self.target_vel = np.zeros((T, 2))
        self.target_visible = np.zeros(T, bool)
        self.target_visible_frac = np.zeros(T)
        self.humans_pos = np.zeros((T, H, 2))
        self.humans_vel = np.zeros((T, H, 2))
        self.humans_visible = np.zeros((T, H), bool)
        self.collision = np.zeros(T, bool)
        self.collision_kind = np.zeros(T, np.int8)
        self.collision_index = np.full(T, -1, np.int64)
        self.cmd = np.zeros((n, 2))
        self.cmd_clipped = np.zeros(n, bool)
        self.plan_time_s = np.zeros(n)
        self.planner_mode: list[str] = []
        self.path_offsets = np.zeros(n + 1, np.int64)
        self.paths: list[np.ndarray] = []
        self.n_paths_pts = 0

    def state(self, k: int, res: StepResult) -> None:
        s = res.state
        self.t_s[k] = s.t_s
        r = s.robot
        self.robot_pose[k] = (r.x, r.y, r.theta)
        self.robot_vel[k] = (r.v, r.w)
        self.target_pos[k] = (s.target.x, s.target.y)
        self.target_vel[k] = (s.target.vx, s.target.vy)
        self.target_visible[k] = s.target_visible
        self.target_visible_frac[k] = s.target_visible_fraction
        if self.H:
            self.humans_pos[k] = s.humans.positions
            self.humans_vel[k] = s.humans.velocities
            self.humans_visible[k] = s.humans_visible
        if s.collisions:
            c = s.collisions[0]
            self.collision[k] = True
            self.collision_kind[k] = COLLISION_KINDS[c.kind]
            self.collision_index[k] = c.index

    def action(
        self, i: int, cmd: tuple[float, float], clipped: bool, wall: float, mode: str, path: np.ndarray | None
    ) -> None:
        self.cmd[i] = cmd
        self.cmd_clipped[i] = clipped
        self.plan_time_s[i] = wall
        self.planner_mode.append(mode)
        if path is not None and path.ndim == 2 and path.shape[1] == 2 and len(path):
            self.paths.append(np.asarray(path, float))
            self.n_paths_pts += len(path)
        self.path_offsets[i + 1] = self.n_paths_pts

    def finish(self, steps: int, header: dict[str, Any]) -> EpisodeLog:
        T = steps + 1
        return EpisodeLog(
            header=header,
            t_s=self.t_s[:T],
            robot_pose=self.robot_pose[:T],
            robot_vel=self.robot_vel[:T],
            target_pos=self.target_pos[:T],
            target_vel=self.target_vel[:T],
            target_visible=self.target_visible[:T],
            target_visible_frac=self.target_visible_frac[:T],
            humans_ids=self._ids,
            humans_radii=self._radii,
            humans_pos=self.humans_pos[:T],
            humans_vel=self.humans_vel[:T],
            humans_visible=self.humans_visible[:T],
            collision=self.collision[:T],
            collision_kind=self.collision_kind[:T],
            collision_index=self.collision_index[:T],
            cmd=self.cmd[:steps],
            cmd_clipped=self.cmd_clipped[:steps],
            plan_time_s=self.plan_time_s[:steps],
            planner_mode=np.array(self.planner_mode[:steps], dtype=str),
            path_offsets=self.path_offsets[: steps + 1],
            path_points=np.concatenate(self.paths) if self.paths else np.zeros((0, 2)),
        )


def protocol_max_steps(world: WorldSpec, n_min: int) -> int:
    """N_max of the paper's protocol: 2 N_min with humans, N_min without."""
    return 2 * n_min if world.humans else n_min


def episode_length(world: WorldSpec, seed: int, max_steps: int | None = None) -> tuple[int, int | None]:
    """The number of steps of an episode of ``world`` for ``seed``, and its N_min.

    ``max_steps`` if given, else the world's ``time_limit_steps``, else the protocol's
    N_max from N_min (``world.n_min_steps``, or computed by running the scenario without
    the robot: :func:`followbench.nmin.compute_n_min`, cached). N_min is ``None`` when it
    was not needed and the world does not state it."""
    n_min = world.n_min_steps
    if max_steps is not None:
        return int(max_steps), n_min
    if world.time_limit_steps is not None:
        return int(world.time_limit_steps), n_min
    if n_min is None:
        from followbench.nmin import compute_n_min

        n_min = compute_n_min(world, seed)
    return protocol_max_steps(world, n_min), n_min


def _check_command(cmd: Any) -> tuple[float, float]:
    if not isinstance(cmd, Command):
        raise PlannerFailure(f"plan() returned {type(cmd).__name__}, expected followbench.types.Command")
    try:
        v, w = float(cmd.v), float(cmd.w)
    except (TypeError, ValueError):
        raise PlannerFailure(f"plan() returned a command with non-numeric v/w ({cmd.v!r}, {cmd.w!r})") from None
    if not (math.isfinite(v) and math.isfinite(w)):
        raise PlannerFailure(f"plan() returned a non-finite command (v={v}, w={w})")
    return v, w


def _error_text(exc: BaseException) -> str:
    tb = traceback.extract_tb(exc.__traceback__)
    where = f" at {tb[-1].filename}:{tb[-1].lineno}" if tb else ""
    return f"{type(exc).__name__}: {exc}{where}"


def run_episode(
    planner: Planner,
    world: WorldSpec,
    seed: int,
    *,
    options: RunOptions | None = None,
    simulator: Any = None,
    header: Mapping[str, Any] | None = None,
    on_step: Callable[[int, StepResult], None] | None = None,
) -> EpisodeLog:
    """Run one episode and return its log. Never raises for planner misbehaviour.

    ``world.n_min_steps`` (or ``options.max_steps``) fixes the episode length; without
    either, N_min is computed by running the scenario without the robot
    (:func:`followbench.nmin.compute_n_min`, cached).
    """
    options = options or RunOptions()
    if simulator is None:
        from followbench.sim.simulator import ReferenceSimulator

        simulator = ReferenceSimulator()
    max_steps, n_min = episode_length(world, seed, options.max_steps)
    if max_steps < 1:
        raise ParamError(f"max_steps must be >= 1, got {max_steps}")
    search_timeout = int(0.5 * n_min) if n_min else None

    wall0 = time.perf_counter()
    res = simulator.reset(world, seed)
    rec = _Recorder(
        max_steps, np.array([h.id for h in world.humans], np.int64), np.array([h.radius for h in world.humans], float)
    )
    rec.state(0, res)

    termination, error = "completed", None
    n_max = max_steps
    steps = 0
    invisible_run = 0 if res.state.target_visible else 1
    try:
        planner.reset(simulator.context, streams(seed).planner)
    except Exception as exc:  # noqa: BLE001 - planner code is untrusted
        termination, error = "planner_error", f"reset() raised {_error_text(exc)}"
        max_steps = 0
    obs = res.observation
    held = (0.0, 0.0)  # the last command whose computation has finished
    pending: tuple[float, float] | None = None  # real-time mode: ready when the overrun ends
    overrun = 0
    k = 0
    while k < max_steps:
        if overrun > 0:  # real-time mode: the planner is still "thinking", the base keeps the last command
            overrun -= 1
            res = simulator.step(*held)
            rec.action(k, held, res.clipped, 0.0, "overrun", None)
            if overrun == 0 and pending is not None:
                held, pending = pending, None
        else:
            t0 = time.perf_counter()
            try:
                cmd = planner.plan(obs)
                wall = time.perf_counter() - t0
                v, w = _check_command(cmd)
            except PlannerFailure as exc:
                termination, error = "planner_error", str(exc)
                break
            except Exception as exc:  # noqa: BLE001
                termination, error = "planner_error", f"plan() raised {_error_text(exc)}"
                break
            if wall > options.plan_time_cap_s:
                termination = "planner_error"
                error = f"plan() took {wall:.3f} s, over the per-call cap of {options.plan_time_cap_s:g} s"
                break
            if options.realtime and wall > world.dt_s:
                overrun = math.ceil(wall / world.dt_s) - 1
                res = simulator.step(*held)  # the new command is not ready during this step
                pending = (v, w)
                if overrun == 0:
                    held, pending = pending, None
            else:
                res = simulator.step(v, w)
                held, pending = (v, w), None
            dbg = cmd.debug
            rec.action(
                k,
                (v, w),
                res.clipped,
                wall,
                dbg.mode if dbg is not None else "",
                dbg.path if (dbg is not None and options.record_paths and dbg.path is not None) else None,
            )
        k += 1
        steps = k
        rec.state(k, res)
        if on_step is not None:
            on_step(k, res)
        obs = res.observation
        invisible_run = 0 if res.state.target_visible else invisible_run + 1
        if res.state.collisions and world.stop_on_collision:
            termination = "collision"
            break
        if options.stop_on_lost and search_timeout is not None and invisible_run > search_timeout:
            termination = "lost"
            break
        if options.episode_time_cap_s is not None and time.perf_counter() - wall0 > options.episode_time_cap_s:
            termination = "timeout"
            error = f"episode exceeded its wall-time cap of {options.episode_time_cap_s:g} s"
            break

    hdr: dict[str, Any] = dict(header or {})
    hdr.update(
        {
            "format": "followbench.episode",
            "version": 1,
            "source": "sim",
            "dt_s": world.dt_s,
            "seed": int(seed),
            "termination": termination,
            "error": error,
            "n_min_steps": n_min,
            "max_steps": n_max,
            "steps_run": steps,
            "follow": to_jsonable(world.follow),
            "robot": to_jsonable(world.robot),
            "world": to_jsonable(world),
            "realtime": options.realtime,
            "clipped_count": int(rec.cmd_clipped[:steps].sum()),
            "wall_s": time.perf_counter() - wall0,
        }
    )
    hdr.setdefault("versions", {"followbench-core": __version__})
    return rec.finish(steps, hdr)


# ---------------------------------------------------------------------- construction by name


@dataclass(frozen=True, slots=True)
class Built:
    """A component built from the registry: the object and what to record about it."""

    obj: Any
    info: dict[str, Any]


def planner_params_spec(cls: Any) -> tuple[ParamSpec, ...]:
    return tuple(getattr(cls, "params", ()) or ())


def make_planner(name: str, params: Mapping[str, Any] | None = None, registry: Any = None) -> Built:
    """Instantiate a registered planner with validated parameters."""
    from followbench.plugins import get_registry

    reg = registry or get_registry()
    entry = reg.get("planner", name)
    cls = entry.load()
    resolved = resolve_params(planner_params_spec(cls), params, owner=f"planner {entry.name!r}")
    try:
        obj = cls(**resolved)
    except FollowbenchError:
        raise
    except Exception as exc:
        raise ParamError(f"planner {entry.name!r}: constructor failed ({type(exc).__name__}: {exc})") from exc
    info = {
        "name": entry.name,
        "version": str(getattr(cls, "version", entry.dist_version)),
        "dist": entry.dist,
        "dist_version": entry.dist_version,
        "params": resolved,
    }
    return Built(obj, info)


def make_world(name: str, params: Mapping[str, Any] | None, seed: int, registry: Any = None) -> Built:
    """Build a registered scenario's instance for ``seed`` (validated parameters)."""
    from followbench.plugins import get_registry
    from followbench.scenario import build_instance

    reg = registry or get_registry()
    entry = reg.get("scenario", name)
    cls = entry.load()
    world = build_instance(cls, params or {}, seed)
    meta = world.meta_dict()
    info = {
        "name": entry.name,
        "version": int(getattr(cls, "version", 1)),
        "dist": entry.dist,
        "dist_version": entry.dist_version,
        "params": dict(meta.get("params", ())),
        "family": getattr(cls, "family", None),
    }
    return Built(world, info)


def installed_versions(registry: Any = None) -> dict[str, str]:
    """Versions of core and of every loaded plugin's distribution."""
    from followbench.plugins import get_registry

    reg = registry or get_registry()
    out = {"followbench-core": __version__}
    for p in reg.plugins:
        if p.status == "loaded":
            out[p.dist] = p.version
    return out
