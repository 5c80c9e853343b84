"""Conformance checks for planners (dm_env-style): :func:`check_planner` and
:class:`PlannerContractTests`.

Use them in a planner package's own tests::

    from followbench.testing import PlannerContractTests

    class TestMyPlanner(PlannerContractTests):
        def make_planner(self):
            return MyPlanner()

or call :func:`check_planner` directly; it runs every check, collects every problem and
then raises one :class:`~followbench.errors.PlannerContractError` listing them all (one
line each), so a single run shows everything to fix. What is checked:

* ``reset(context, rng)`` and ``plan(obs)`` can be called, and ``plan`` returns a
  :class:`~followbench.types.Command` with finite ``v`` and ``w`` at every step of five
  scripted episodes (:func:`synthetic_episode`): ``straight``, ``turn``, ``occluded`` (the
  target is not visible, ``target=None``, for 25 steps), ``empty`` (no scan returns, no
  humans) and ``crowded`` (25 humans, a wall close by), and of side following at 1.0 m and
  back following at 2.5 m;
* determinism: two fresh planners reset with the same seed give identical commands on the
  same observations (for each episode and each seed), and in a closed-loop run in the
  reference simulator (a target walking past a pillar and two crossing humans) a fresh
  planner fed the recorded observations reproduces the recorded commands bit for bit, so
  the commands depend on the observations and the rng only;
* no ground-truth access: after ``reset`` and ``plan`` no simulator object, world spec or
  ground-truth state is reachable from the planner's attributes.

The closed-loop part needs the reference simulator (``followbench.sim``, part of core).
"""

from __future__ import annotations

import math
import types
from collections.abc import Callable, Iterable, Sequence
from typing import Any

import numpy as np

from followbench.errors import PlannerContractError
from followbench.types import (
    Command,
    FollowConfig,
    LidarScan,
    LidarSpec,
    Observation,
    People,
    Person,
    PlannerContext,
    RobotSpec,
    RobotState,
    VisibilitySpec,
    WorldSpec,
    WorldState,
    readonly,
)

__all__ = ["PlannerContractTests", "check_planner", "default_context", "synthetic_episode"]

PlannerFactory = Callable[[], Any]


def default_context(follow: FollowConfig | None = None) -> PlannerContext:
    """The :class:`~followbench.types.PlannerContext` of the checks: the paper's robot,
    LiDAR and visibility, ``follow`` (default: back at 1.5 m), dt 0.1 s."""
    return PlannerContext(
        robot=RobotSpec(), lidar=LidarSpec(), visibility=VisibilitySpec(), follow=follow or FollowConfig(), dt_s=0.1
    )


def _scan_wall(robot: RobotState, spec: LidarSpec, wall_y: float | None, empty: bool) -> LidarScan:
    """Exact scan of a horizontal wall ``y = wall_y`` (world frame), or nothing."""
    angles = spec.angles()
    ranges = np.full(angles.shape, spec.range_max_m)
    if not empty and wall_y is not None:
        world_a = angles + robot.theta
        s = np.sin(world_a)
        dy = wall_y - robot.y
        with np.errstate(divide="ignore", invalid="ignore"):
            r = np.where(np.abs(s) > 1e-9, dy / s, np.inf)
        hit = (r > 0) & (r < spec.range_max_m)
        ranges = np.where(hit, r, spec.range_max_m)
    return LidarScan(angles=angles, ranges=readonly(ranges), range_max_m=spec.range_max_m, range_min_m=spec.range_min_m)


def synthetic_episode(
    kind: str = "straight", steps: int = 60, follow: FollowConfig | None = None, n_humans: int = 3, seed: int = 0
) -> list[Observation]:
    """A scripted sequence of observations (open loop: the robot pose follows the
    target at 1.5 m). ``kind``: ``straight`` | ``turn`` | ``occluded`` (target invisible
    for steps 20-45) | ``empty`` (no scan returns, no humans) | ``crowded`` (25 humans,
    dense wall)."""
    rng = np.random.default_rng(seed)
    follow = follow or FollowConfig()
    spec = LidarSpec()
    dt = 0.1
    out: list[Observation] = []
    tx, ty, heading = 2.0, 0.0, 0.0
    H = 25 if kind == "crowded" else (0 if kind == "empty" else n_humans)
    hum = np.column_stack((rng.uniform(0, 12, H), rng.uniform(-3, 3, H)))
    hvel = rng.normal(0, 0.5, (H, 2))
    for k in range(steps):
        if kind == "turn" and k > 20:
            heading = min(heading + 0.05, math.pi / 2)
        tvx, tvy = 1.0 * math.cos(heading), 1.0 * math.sin(heading)
        tx, ty = tx + tvx * dt, ty + tvy * dt
        rx, ry = tx - 1.5 * math.cos(heading), ty - 1.5 * math.sin(heading)
        robot = RobotState(x=rx, y=ry, theta=heading, v=1.0, w=0.0)
        hum = hum + hvel * dt
        visible = not (kind == "occluded" and 20 <= k < 45)
        target = Person(id=0, x=tx, y=ty, vx=tvx, vy=tvy, radius=0.3) if visible else None
        humans = (
            People(
                ids=readonly(np.arange(1, H + 1), np.int64),
                positions=readonly(hum),
                velocities=readonly(hvel),
                radii=readonly(np.full(H, 0.3)),
            )
            if H
            else People.empty()
        )
        wall = -4.0 if kind != "crowded" else ry - 1.2
        scan = _scan_wall(robot, spec, wall, empty=(kind == "empty"))
        out.append(
            Observation(
                step=k,
                t_s=round(k * dt, 10),
                dt_s=dt,
                robot=robot,
                scan=scan,
                target=target,
                humans=humans,
                follow=follow,
            )
        )
    return out


def _commands(
    planner: Any, observations: Sequence[Observation], seed: int, context: PlannerContext
) -> list[tuple[float, float]]:
    planner.reset(context, np.random.default_rng(seed))
    out = []
    for obs in observations:
        cmd = planner.plan(obs)
        if not isinstance(cmd, Command):
            raise PlannerContractError(f"plan() returned {type(cmd).__name__}, expected Command (step {obs.step})")
        v, w = float(cmd.v), float(cmd.w)
        if not (math.isfinite(v) and math.isfinite(w)):
            raise PlannerContractError(f"plan() returned a non-finite command v={v}, w={w} (step {obs.step})")
        out.append((v, w))
    return out


_FORBIDDEN_MODULE_PREFIX = "followbench.sim"


def _children(o: Any) -> list[Any]:
    if isinstance(o, dict):
        return list(o.values())
    if isinstance(o, (list, tuple, set, frozenset)):
        return list(o)
    out: list[Any] = []
    d = getattr(o, "__dict__", None)
    if isinstance(d, dict):
        out.extend(d.values())
    for cls in type(o).__mro__:
        for slot in getattr(cls, "__slots__", ()) or ():
            if isinstance(slot, str) and hasattr(o, slot):
                out.append(getattr(o, slot))
    return out


_LEAF = (
    str,
    bytes,
    int,
    float,
    bool,
    complex,
    np.ndarray,
    np.generic,
    type,
    types.ModuleType,
    types.FunctionType,
    types.BuiltinFunctionType,
    types.MethodType,
    np.random.Generator,
)


def _ground_truth_refs(obj: Any, limit: int = 20000) -> list[str]:
    """Types of forbidden objects (simulator, world spec, ground-truth state) reachable
    from the planner's attributes."""
    found: list[str] = []
    seen: set[int] = set()
    stack = [obj]
    while stack and len(seen) < limit:
        o = stack.pop()
        if id(o) in seen or o is None or isinstance(o, _LEAF):
            continue
        seen.add(id(o))
        t = type(o)
        mod = getattr(t, "__module__", "") or ""
        if isinstance(o, (WorldSpec, WorldState)) or mod.startswith(_FORBIDDEN_MODULE_PREFIX):
            found.append(f"{mod}.{t.__name__}")
            continue
        stack.extend(_children(o))
    return found


def check_planner(
    factory: PlannerFactory, *, seeds: Iterable[int] = (0, 1), steps: int = 50, closed_loop: bool = True
) -> None:
    """Run every contract check (see :mod:`followbench.testing`) on planners made by ``factory``.

    ``factory()`` must return a fresh planner each call (a planner class with default
    parameters will do). ``seeds``: the rng seeds of the determinism checks; ``steps``: the
    length of each scripted episode; ``closed_loop``: also run the closed-loop and replay
    check. Returns ``None`` when the planner passes; otherwise raises
    :class:`~followbench.errors.PlannerContractError` whose message lists every problem
    found, one per line (``planner contract violated:`` then ``- <episode>: <problem>``).
    """
    problems: list[str] = []
    context = default_context()
    kinds = ("straight", "turn", "occluded", "empty", "crowded")
    for kind in kinds:
        obs = synthetic_episode(kind, steps=steps)
        for seed in seeds:
            try:
                a = _commands(factory(), obs, seed, context)
                b = _commands(factory(), obs, seed, context)
            except PlannerContractError as exc:
                problems.append(f"{kind}: {exc}")
                break
            except Exception as exc:  # noqa: BLE001
                problems.append(f"{kind}: planner raised {type(exc).__name__}: {exc}")
                break
            if a != b:
                i = next(i for i, (x, y) in enumerate(zip(a, b, strict=True)) if x != y)
                problems.append(
                    f"{kind}: not deterministic for seed {seed} (first difference at step {i}: {a[i]} vs {b[i]})"
                )
                break
    for follow in (FollowConfig(mode="side", distance_m=1.0), FollowConfig(mode="back", distance_m=2.5)):
        try:
            _commands(factory(), synthetic_episode("turn", steps=20, follow=follow), 0, default_context(follow))
        except Exception as exc:  # noqa: BLE001
            problems.append(f"follow {follow.mode} {follow.distance_m} m: {type(exc).__name__}: {exc}")
    planner = factory()
    try:
        _commands(planner, synthetic_episode("straight", steps=5), 0, context)
        refs = _ground_truth_refs(planner)
        if refs:
            problems.append(f"planner holds ground-truth objects: {sorted(set(refs))}")
    except Exception:  # noqa: BLE001 - already reported above
        pass
    if closed_loop:
        problems.extend(_closed_loop_checks(factory, steps))
    if problems:
        raise PlannerContractError("planner contract violated:\n  - " + "\n  - ".join(problems))


def _closed_loop_world() -> WorldSpec:
    from followbench.types import AgentSpec, CircleObstacle, CrowdSpec

    target = AgentSpec(id=0, start=(4.0, 5.0), waypoints=((16.0, 5.0),), plan_path=False, yields_to_robot=False)
    humans = (
        AgentSpec(id=1, start=(14.0, 6.0), waypoints=((3.0, 6.0),), plan_path=False),
        AgentSpec(id=2, start=(9.0, 2.0), waypoints=((9.0, 9.0),), plan_path=False),
    )
    return WorldSpec(
        bounds=(0.0, 0.0, 20.0, 10.0),
        obstacles=(CircleObstacle(center=(10.0, 3.5), radius=0.4),),
        robot_start=RobotState(x=2.5, y=5.0, theta=0.0),
        target=target,
        humans=humans,
        crowd=CrowdSpec(model="orca"),
        time_limit_steps=80,
        n_min_steps=40,
    )


def _closed_loop_checks(factory: PlannerFactory, steps: int) -> list[str]:
    """Closed loop in the reference simulator, then an open-loop replay of the same
    observations in a fresh planner: commands must match bit for bit."""
    try:
        from followbench.sim.simulator import ReferenceSimulator
    except ImportError:  # simulator not available: synthetic checks only
        return []
    world = _closed_loop_world()
    sim = ReferenceSimulator()
    res = sim.reset(world, 0)
    planner = factory()
    rng_seed = 7
    planner.reset(sim.context, np.random.default_rng(rng_seed))
    observations, commands = [], []
    try:
        for _ in range(min(steps, 60)):
            observations.append(res.observation)
            cmd = planner.plan(res.observation)
            commands.append((float(cmd.v), float(cmd.w)))
            res = sim.step(cmd.v, cmd.w)
    except Exception as exc:  # noqa: BLE001
        return [f"closed loop: planner raised {type(exc).__name__}: {exc}"]
    refs = _ground_truth_refs(planner)
    out = []
    if refs:
        out.append(f"closed loop: planner holds ground-truth objects: {sorted(set(refs))}")
    try:
        replay = _commands(factory(), observations, rng_seed, sim.context)
    except Exception as exc:  # noqa: BLE001
        return [*out, f"replay: planner raised {type(exc).__name__}: {exc}"]
    if replay != commands:
        i = next(i for i, (x, y) in enumerate(zip(replay, commands, strict=True)) if x != y)
        out.append(
            f"replay of the closed-loop observations differs at step {i} ({replay[i]} vs {commands[i]}): "
            "commands must depend only on observations and the rng"
        )
    return out


class PlannerContractTests:
    """Mixin of pytest tests; subclass and implement :meth:`make_planner`.

    Gives one test per check (finite commands, determinism for a seed, a target that is not
    visible, an empty scan, side following, no ground-truth access), so that pytest names
    the one that fails, plus ``test_full_contract``, which runs :func:`check_planner`.
    """

    def make_planner(self) -> Any:  # pragma: no cover - abstract
        """Return a fresh planner (called once per run of a check)."""
        raise NotImplementedError

    def _obs(self, kind: str, steps: int = 40) -> list[Observation]:
        return synthetic_episode(kind, steps=steps)

    def test_returns_finite_commands(self) -> None:
        _commands(self.make_planner(), self._obs("straight"), 0, default_context())

    def test_deterministic_for_a_seed(self) -> None:
        obs = self._obs("crowded")
        assert _commands(self.make_planner(), obs, 3, default_context()) == _commands(
            self.make_planner(), obs, 3, default_context()
        )

    def test_handles_target_not_visible(self) -> None:
        _commands(self.make_planner(), self._obs("occluded", 60), 0, default_context())

    def test_survives_empty_scan(self) -> None:
        _commands(self.make_planner(), self._obs("empty"), 0, default_context())

    def test_side_following(self) -> None:
        follow = FollowConfig(mode="side", distance_m=1.5)
        _commands(self.make_planner(), synthetic_episode("turn", 30, follow=follow), 0, default_context(follow))

    def test_no_ground_truth_access(self) -> None:
        p = self.make_planner()
        _commands(p, self._obs("straight", 5), 0, default_context())
        assert not _ground_truth_refs(p)

    def test_full_contract(self) -> None:
        check_planner(self.make_planner, seeds=(0,), steps=30)
