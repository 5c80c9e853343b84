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
from followbench.guard import (
    DEFAULT_CALL_LIMIT_S,
    DEFAULT_EPISODE_LIMIT_S,
    CallGuard,
    LimitExceeded,
    is_user_interrupt,
)
from followbench.params import ParamSpec, resolve_params
from followbench.protocols import Planner
from followbench.seeding import streams
from followbench.serialize import to_jsonable
from followbench.types import Command, PlanDebug, StepResult, WorldSpec

DEFAULT_PLAN_TIME_CAP_S = DEFAULT_CALL_LIMIT_S  # the earlier name of the per-call limit
#: The most steps an episode may have (``max_steps``, a world's time limit): 10^6 steps are
#: 27.8 simulated hours at 0.1 s.
MAX_STEPS = 1_000_000


class PlannerFailure(Exception):
    """Internal: the planner broke the contract during an episode."""


@dataclass(frozen=True, slots=True, kw_only=True)
class RunOptions:
    """How to run an episode.

    ``max_steps`` overrides the protocol's N_max; ``plan_time_cap_s`` is the per-call
    limit of each ``plan()`` (termination ``planner_error``); ``episode_time_cap_s`` limits
    the episode's total wall time (termination ``timeout``); ``None`` or 0 turns a limit
    off; ``stop_on_lost`` ends the episode once the target has been invisible for longer
    than the search timeout (0.5 N_min); ``record_paths`` stores the planner's planned
    paths for replays.
    """

    max_steps: int | None = None
    plan_time_cap_s: float | None = DEFAULT_CALL_LIMIT_S
    episode_time_cap_s: float | None = DEFAULT_EPISODE_LIMIT_S
    realtime: bool = False
    stop_on_lost: bool = False
    record_paths: bool = True


class _Recorder:
    """Arrays for an episode of at most ``n`` steps and ``H`` humans, grown on demand (an
    episode that ends early, or a huge ``max_steps``, costs only the steps it runs)."""

    _STATE = (
        "t_s",
        "robot_pose",
        "robot_vel",
        "target_pos",
        "target_vel",
        "target_visible",
        "target_visible_frac",
        "humans_pos",
        "humans_vel",
        "humans_visible",
        "collision",
        "collision_kind",
        "collision_index",
    )
    _STEP = ("cmd", "cmd_clipped", "plan_time_s", "path_offsets")

    def __init__(self, n: int, ids: np.ndarray, radii: np.ndarray) -> None:
        self.n, self.H = n, len(ids)
        self._ids, self._radii = ids, radii
        T, H = min(n, 1024) + 1, self.H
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
        self.cmd = np.zeros((T - 1, 2))
        self.cmd_clipped = np.zeros(T - 1, bool)
        self.plan_time_s = np.zeros(T - 1)
        self.planner_mode: list[str] = []
        self.path_offsets = np.zeros(T, np.int64)
        self.paths: list[np.ndarray] = []
        self.n_paths_pts = 0

    def _ensure(self, k: int) -> None:
        """Room for state sample ``k`` (and step ``k - 1``)."""
        T = self.t_s.shape[0]
        if k < T:
            return
        new_T = min(self.n, 2 * (T - 1)) + 1
        for name in self._STATE:
            a = getattr(self, name)
            grown = np.full((new_T, *a.shape[1:]), -1 if name == "collision_index" else 0, a.dtype)
            grown[:T] = a
            setattr(self, name, grown)
        for name in self._STEP:
            a = getattr(self, name)
            rows = new_T if name == "path_offsets" else new_T - 1
            grown = np.zeros((rows, *a.shape[1:]), a.dtype)
            grown[: a.shape[0]] = a
            setattr(self, name, grown)

    def state(self, k: int, res: StepResult) -> None:
        self._ensure(k)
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
        self._ensure(i + 1)
        self.cmd[i] = cmd
        self.cmd_clipped[i] = clipped
        self.plan_time_s[i] = wall
        self.planner_mode.append(mode)
        if path is not None and len(path):
            self.paths.append(path)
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


def _finite_array(value: Any, what: str, cols: int | None = 2) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float)
    except Exception as exc:  # noqa: BLE001 - whatever the planner put there
        raise PlannerFailure(f"{what} is not numeric ({type(exc).__name__}: {exc})") from None
    if cols is not None and (arr.ndim != 2 or arr.shape[1] != cols):
        raise PlannerFailure(f"{what} has shape {arr.shape}, expected (K, {cols})")
    # one reduction in the common case; the exact test only when the sum is not finite
    if arr.size and not math.isfinite(float(arr.sum())) and not np.isfinite(arr).all():
        raise PlannerFailure(f"{what} is not finite")
    return arr


def _check_command(cmd: Any, record_path: bool = True) -> tuple[float, float, str, np.ndarray | None]:
    """Validate everything ``plan()`` returned, ``debug`` included, and convert it to what
    the log records: ``(v, w, mode, path)``. Raises :class:`PlannerFailure` naming the field."""
    if not isinstance(cmd, Command):
        raise PlannerFailure(f"plan() returned {type(cmd).__name__}, expected followbench.types.Command")
    try:
        v, w = float(cmd.v), float(cmd.w)
    except Exception:  # noqa: BLE001 - TypeError, ValueError, or whatever a custom __float__ raises
        raise PlannerFailure(
            f"plan() returned a command with non-numeric v/w ({_short_repr(cmd.v)}, {_short_repr(cmd.w)})"
        ) from None
    if not (math.isfinite(v) and math.isfinite(w)):
        raise PlannerFailure(f"plan() returned a non-finite command (v={v}, w={w})")
    dbg = cmd.debug
    if dbg is None:
        return v, w, "", None
    if not isinstance(dbg, PlanDebug):
        raise PlannerFailure(f"plan() returned Command.debug of type {type(dbg).__name__}, expected PlanDebug or None")
    if not isinstance(dbg.mode, str):
        raise PlannerFailure(f"plan() returned PlanDebug.mode of type {type(dbg.mode).__name__}, expected str")
    path = None
    if dbg.path is not None:
        path = _finite_array(dbg.path, "plan() returned PlanDebug.path that")
        if not record_path:
            path = None
    if dbg.goal is not None:
        goal = _finite_array(dbg.goal, "plan() returned PlanDebug.goal that", cols=None)
        if goal.shape != (2,):
            raise PlannerFailure(f"plan() returned PlanDebug.goal of shape {goal.shape}, expected (2,)")
    if not isinstance(dbg.obstacles, (tuple, list)):
        raise PlannerFailure(
            f"plan() returned PlanDebug.obstacles of type {type(dbg.obstacles).__name__}, expected a tuple of arrays"
        )
    for i, ob in enumerate(dbg.obstacles):
        _finite_array(ob, f"plan() returned PlanDebug.obstacles[{i}] that")
    if not isinstance(dbg.info, dict):
        raise PlannerFailure(f"plan() returned PlanDebug.info of type {type(dbg.info).__name__}, expected dict")
    for key, value in dbg.info.items():  # numbers (bools count as 0/1)
        if not isinstance(key, str) or not isinstance(value, (int, float, np.number)):
            raise PlannerFailure(
                f"plan() returned PlanDebug.info[{_short_repr(key)}] = {_short_repr(value)}, expected str -> float"
            )
    return v, w, dbg.mode, path


def _short_repr(x: Any, n: int = 60) -> str:
    try:
        r = repr(x)
    except Exception:  # noqa: BLE001
        r = f"<{type(x).__name__}>"
    return r if len(r) <= n else r[: n - 3] + "..."


def _error_text(exc: BaseException) -> str:
    tb = traceback.extract_tb(exc.__traceback__)
    where = f" at {tb[-1].filename}:{tb[-1].lineno}" if tb else ""
    try:
        text = str(exc)
    except Exception:  # noqa: BLE001 - a planner's exception whose __str__ raises
        text = "<unprintable>"
    text = " ".join(text.split())
    line = f"{type(exc).__name__}: {text}" if text else type(exc).__name__
    return f"{line[:500]}{where}"


def _limit_outcome(exc: LimitExceeded, what: str) -> tuple[str, str]:
    if exc.kind == "call":
        return "planner_error", f"{what} did not return within the per-call limit of {exc.limit_s:g} s"
    return "timeout", f"the episode exceeded its wall-time limit of {exc.limit_s:g} s (in {what})"


def run_episode(
    planner: Planner,
    world: WorldSpec,
    seed: int,
    *,
    options: RunOptions | None = None,
    simulator: Any = None,
    header: Mapping[str, Any] | None = None,
    on_step: Callable[[int, StepResult], None] | None = None,
    guard: CallGuard | None = None,
) -> EpisodeLog:
    """Run one episode and return its log. Never raises for planner misbehaviour.

    ``world.n_min_steps`` (or ``options.max_steps``) fixes the episode length; without
    either, N_min is computed by running the scenario without the robot
    (:func:`followbench.nmin.compute_n_min`, cached).

    Whatever ``reset``/``plan`` raise (any ``BaseException`` except this process being
    interrupted, see :func:`followbench.guard.is_user_interrupt`) and whatever malformed
    command ``plan`` returns end the episode as ``planner_error``. The per-call limit
    (``options.plan_time_cap_s``, each ``plan()``) and the episode limit
    (``options.episode_time_cap_s``) are enforced by ``guard``
    (:class:`~followbench.guard.CallGuard`; by default one built from ``options``).
    """
    options = options or RunOptions()
    if guard is None:
        with CallGuard(options.plan_time_cap_s, options.episode_time_cap_s) as own:
            return run_episode(
                planner,
                world,
                seed,
                options=options,
                simulator=simulator,
                header=header,
                on_step=on_step,
                guard=own,
            )
    if simulator is None:
        from followbench.sim.simulator import ReferenceSimulator

        simulator = ReferenceSimulator()
    max_steps, n_min = episode_length(world, seed, options.max_steps)
    if not 1 <= max_steps <= MAX_STEPS:
        raise ParamError(f"max_steps must be in [1, {MAX_STEPS}], got {max_steps}")
    search_timeout = int(0.5 * n_min) if n_min else None
    call_cap = options.plan_time_cap_s if options.plan_time_cap_s and options.plan_time_cap_s > 0 else math.inf

    wall0 = time.perf_counter()
    res = simulator.reset(world, seed)
    rec = _Recorder(
        max_steps, np.array([h.id for h in world.humans], np.int64), np.array([h.radius for h in world.humans], float)
    )
    rec.state(0, res)

    termination: str = "completed"
    error: str | None = None
    n_max = max_steps
    steps = 0
    invisible_run = 0 if res.state.target_visible else 1
    guard.enter("reset()", 0, per_call=False)
    try:
        planner.reset(simulator.context, streams(seed).planner)
        guard.exit()
    except LimitExceeded as exc:
        guard.exit()
        termination, error = _limit_outcome(exc, "reset()")
        max_steps = 0
    except BaseException as exc:
        guard.exit()
        if is_user_interrupt(exc):
            raise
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
            guard.enter("plan()", k)
            t0 = time.perf_counter()
            try:
                cmd = planner.plan(obs)
                wall = time.perf_counter() - t0
                v, w, mode, path = _check_command(cmd, options.record_paths)
                guard.exit()
            except LimitExceeded as exc:
                guard.exit()
                termination, error = _limit_outcome(exc, "plan()")
                break
            except PlannerFailure as exc:
                guard.exit()
                termination, error = "planner_error", str(exc)
                break
            except BaseException as exc:
                guard.exit()
                if is_user_interrupt(exc):
                    raise
                termination, error = "planner_error", f"plan() raised {_error_text(exc)}"
                break
            if wall > call_cap:
                termination = "planner_error"
                error = f"plan() took {wall:.3f} s, over the per-call limit of {call_cap:g} s"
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
            rec.action(k, (v, w), res.clipped, wall, mode, path)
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
        if guard.episode_over():
            termination = "timeout"
            error = f"the episode exceeded its wall-time limit of {guard.episode_s:g} s"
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
            "limits": {"call_s": guard.call_s, "episode_s": guard.episode_s},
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
    except BaseException as exc:  # the planner's code: whatever it raises (sys.exit included)
        if is_user_interrupt(exc) or isinstance(exc, LimitExceeded):
            raise
        raise ParamError(f"planner {entry.name!r}: constructor failed ({_error_text(exc)})") from None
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
    """Versions of core and of every loaded plugin's distribution, and how the numerical
    libraries choose their kernels (``numerics``: :func:`followbench._numerics.status`)."""
    from followbench import _numerics
    from followbench.plugins import get_registry

    reg = registry or get_registry()
    out = {"followbench-core": __version__, "numerics": _numerics.status()}
    for p in reg.plugins:
        if p.status == "loaded":
            out[p.dist] = p.version
    return out
