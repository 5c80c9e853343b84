"""Shared base for scenario generators (built-in and third-party scenario packs).

A scenario is a seeded generator: ``build(params, rng) -> WorldSpec``. This module gives
scenario authors what every Follow-Bench scenario needs, so that a new scenario is a
short ``layout`` method:

* :class:`ScenarioBase`: class attributes ``name``, ``version``, ``family``, ``summary``
  and ``params_spec`` (the scenario's own :class:`~followbench.params.ParamSpec` plus
  :data:`COMMON_PARAMS`: ``follow``, ``distance``, ``side``, ``crowd``). Subclasses
  implement :meth:`ScenarioBase.layout`, which draws everything *except* the robot; the
  base places the robot last, at its preferred following pose, without using the rng,
  so back and side episodes of one seed share the same crowd.
* :class:`Placer`: rejection sampling of people's starts and waypoints (no start inside
  an obstacle inflated by the person's radius, overlapping another person, or inside any
  of the robot's possible start footprints; waypoints on the route grid and reachable).
* :class:`FreeSpace`: the inflated occupancy grid the people's A* routes use, for
  reachability checks without the simulator.
* :func:`follow_start`, :func:`fit_robot_start`, :func:`rect`, :func:`box`,
  :func:`boundary_walls`, :func:`person`, :func:`crowd_spec`.
* :func:`build_instance`: validate parameters, draw from the episode's ``scenario``
  stream (:func:`followbench.seeding.streams`) and stamp ``meta``.

Conventions: metres, radians, world frame x right / y up. The target is agent id 0,
humans are ids 1..N.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any, ClassVar, Literal

import numpy as np
from numpy.typing import NDArray

from followbench.errors import WorldSpecError
from followbench.params import ParamSpec, resolve_params
from followbench.seeding import streams
from followbench.types import (
    AgentSpec,
    CircleObstacle,
    CrowdSpec,
    FollowConfig,
    Obstacle,
    PolygonObstacle,
    RobotSpec,
    RobotState,
    WorldSpec,
    wrap_angle,
)

__all__ = [
    "AFTER_LAST",
    "COMMON_PARAMS",
    "FAMILIES",
    "FOLLOW_DISTANCE_RANGE",
    "ROBOT_PROFILES",
    "FreeSpace",
    "Layout",
    "Placer",
    "ScenarioBase",
    "after_last_param",
    "boundary_walls",
    "box",
    "build_instance",
    "crowd_spec",
    "fit_robot_start",
    "follow_config",
    "follow_start",
    "free_space",
    "humans_param",
    "person",
    "rect",
    "released_value",
    "scenario_id",
]

Family = Literal["trajectory", "crowd", "layout", "extra"]
FAMILIES: tuple[str, ...] = ("trajectory", "crowd", "layout", "extra")

#: Following distances the common ``distance`` parameter allows (paper Table V: 1.0..2.5 m).
FOLLOW_DISTANCE_RANGE = (1.0, 2.5)
#: What a human does at its last waypoint (see :class:`~followbench.types.AgentSpec`).
AFTER_LAST: tuple[str, ...] = ("reverse", "loop", "new_goal", "stop")

#: Parameters every :class:`ScenarioBase` scenario has (appended after its own).
COMMON_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec(
        name="follow",
        type="str",
        default="back",
        choices=("back", "side"),
        help="following mode: back or side (paper Table V)",
    ),
    ParamSpec(
        name="distance",
        type="float",
        default=1.5,
        low=FOLLOW_DISTANCE_RANGE[0],
        high=FOLLOW_DISTANCE_RANGE[1],
        help="preferred centre-to-centre following distance, m (paper: 1.5; Table V sweeps 1.0..2.5)",
    ),
    ParamSpec(
        name="side",
        type="str",
        default="left",
        choices=("left", "right"),
        help="which side of the target for side following (released code: left)",
    ),
    ParamSpec(
        name="crowd",
        type="str",
        default="orca",
        choices=("orca", "sfm", "cv"),
        help="crowd model moving the target and humans (paper: ORCA; SFM variants)",
    ),
    ParamSpec(
        name="robot",
        type="str",
        default="followbench",
        choices=("followbench", "paper", "released"),
        help="robot limits: followbench (|v| <= 2 m/s as the released YAMLs, braking at 2 m/s^2), paper "
        "(|v| <= 1.5 m/s as the paper's text) or released (the fork's get_vel_range: braking 50x the "
        "acceleration on v and w, any command from rest, reversing through zero in one step)",
        released="released",
    ),
    ParamSpec(
        name="n_min",
        type="str",
        default="measured",
        choices=("measured", "released"),
        help="N_min (sets N_max and the search timeout): measured per seed without the robot (ours), or the "
        "released per-scene value of the eval configs (MedlarTea/follow-bench evaluate_scripts/*.yaml) where "
        "the scene has one, else measured",
        released="released",
    ),
    ParamSpec(
        name="people_accel",
        type="str",
        default="limited",
        choices=("limited", "instant"),
        help="people's velocity changes: limited (1.0 m/s^2, the paper's appendix) or instant (the fork's "
        "ORCA and SFM read acceler and never apply it; docs/fidelity.md)",
        released="instant",
        keyed_at_default=False,  # added after stores of every scene existed (followbench.bench.jobs)
    ),
    ParamSpec(
        name="robot_avoidance",
        type="str",
        default="full",
        choices=("full", "released"),
        help="how ORCA people avoid the robot: full (alone, keeping safe_dist/2 more than from a person) or "
        "released (the fork's: half the avoidance, as against a person who also avoids, and 0.9 m between "
        "centres, the robot's size ignored); crowd model orca only",
        released="released",
        keyed_at_default=False,  # added after stores of every scene existed (followbench.bench.jobs)
    ),
)

#: ``people_accel=instant``: a person's acceleration limit, effectively none (the value must be finite).
INSTANT_ACCEL_MPS2 = 1e6

#: Robot limit profiles selectable with the common ``robot`` parameter (docs/fidelity.md).
#: ``paper``: the paper's text (+-1.5 m/s, +-2.0 m/s^2; angular limits as released) — the target
#: also walks at 1.5 m/s, so a robot that falls behind can never catch up. ``released``: the
#: authors' YAMLs (vel_max [2, pi], acce [2, pi]) with the fork's ``get_vel_range``: 50x braking on v
#: and w, any command from rest, reversing through zero in one step. ``followbench``
#: (default): the released speed limits with physical braking at the acceleration limit.
ROBOT_PROFILES: dict[str, RobotSpec] = {
    "followbench": RobotSpec(v_min_mps=-2.0, v_max_mps=2.0),
    "paper": RobotSpec(),
    "released": RobotSpec(
        v_min_mps=-2.0,
        v_max_mps=2.0,
        decel_max_mps2=50.0 * 2.0,
        alpha_decel_max_radps2=50.0 * math.pi,
        limit_rule="released",
    ),
}

#: The robot's start may be moved closer to the target (never farther) when the
#: preferred pose collides with a wall; it never goes below this centre distance.
MIN_START_OFFSET_M = 0.8
_START_CLEARANCE_M = 0.05  # gap kept between the robot's start footprint and obstacles
_PERSON_GAP_M = 0.1  # extra gap between people (and the robot) at the start


def humans_param(default: int, low: int = 0, high: int = 40, help: str = "") -> ParamSpec:  # noqa: A002
    """The ``humans`` parameter (number of pedestrians besides the target)."""
    return ParamSpec(
        name="humans",
        type="int",
        default=default,
        low=low,
        high=high,
        help=help or "number of pedestrians besides the target",
    )


def after_last_param(default: str = "reverse") -> ParamSpec:
    """The ``after_last`` parameter: what humans do at their last waypoint.

    ``reverse`` (default: walk the route back, so the flow keeps its structure for the
    whole N_max = 2 N_min episode), ``loop``, ``new_goal`` (a new free goal drawn by the
    simulator from the crowd stream) or ``stop`` (stand still, as the released code).
    """
    return ParamSpec(
        name="after_last",
        type="str",
        default=default,
        choices=AFTER_LAST,
        help="humans at their last waypoint: reverse | loop | new_goal | stop (released code: stop)",
        released="stop",
    )


# --------------------------------------------------------------------------- geometry helpers


def rect(cx: float, cy: float, w: float, h: float, angle: float = 0.0, name: str = "") -> PolygonObstacle:
    """A ``w`` x ``h`` rectangle centred at (cx, cy), rotated by ``angle`` (rad), CCW vertices."""
    c, s = math.cos(angle), math.sin(angle)
    pts = []
    for dx, dy in ((0.5 * w, 0.5 * h), (-0.5 * w, 0.5 * h), (-0.5 * w, -0.5 * h), (0.5 * w, -0.5 * h)):
        pts.append((_r(cx + c * dx - s * dy), _r(cy + s * dx + c * dy)))
    # CCW order starting from the +x,+y corner
    return PolygonObstacle(vertices=tuple(pts[i] for i in (3, 0, 1, 2)), name=name)


def box(xmin: float, ymin: float, xmax: float, ymax: float, name: str = "") -> PolygonObstacle:
    """An axis-aligned rectangle from its corners (counter-clockwise vertices)."""
    if not (xmin < xmax and ymin < ymax):
        raise WorldSpecError(
            f"box {name or ''}: needs xmin < xmax and ymin < ymax, got ({xmin}, {ymin}, {xmax}, {ymax})"
        )
    return PolygonObstacle(
        vertices=((_r(xmin), _r(ymin)), (_r(xmax), _r(ymin)), (_r(xmax), _r(ymax)), (_r(xmin), _r(ymax))), name=name
    )


def boundary_walls(
    bounds: tuple[float, float, float, float], thickness: float = 0.1, prefix: str = "wall"
) -> tuple[PolygonObstacle, ...]:
    """Four walls of ``thickness`` lining the inside of ``bounds`` (bottom, right, top, left)."""
    x0, y0, x1, y1 = bounds
    t = thickness
    return (
        box(x0, y0, x1, y0 + t, f"{prefix}-bottom"),
        box(x1 - t, y0 + t, x1, y1 - t, f"{prefix}-right"),
        box(x0, y1 - t, x1, y1, f"{prefix}-top"),
        box(x0, y0 + t, x0 + t, y1 - t, f"{prefix}-left"),
    )


def _r(x: float) -> float:
    """Round coordinates to 1e-9 m so that specs hash identically across platforms."""
    return round(float(x), 9)


def _pt(p: Sequence[float]) -> tuple[float, float]:
    return (_r(p[0]), _r(p[1]))


def person(id: int, start: Sequence[float], waypoints: Iterable[Sequence[float]], **kw: Any) -> AgentSpec:  # noqa: A002
    """An :class:`AgentSpec` with rounded coordinates (radius 0.3 m, 1.5 m/s as the paper)."""
    return AgentSpec(id=id, start=_pt(start), waypoints=tuple(_pt(w) for w in waypoints), **kw)


def crowd_spec(model: str, safe_dist: float = 0.5, robot_rule: str = "full") -> CrowdSpec:
    """The crowd model with the released code's ``safe_dist`` (0.5 m, or 0.4 m in the
    intersection, doorway and target-trajectory scenes). The other ORCA/SFM parameters
    are the crowd models' defaults, which are the released code's (its scenario YAMLs); the
    constant-velocity model takes none. ``robot_rule`` ``released`` sets ORCA's
    ``robot_rule`` (the fork's avoidance of the robot); the default leaves it out."""
    if model == "orca" and robot_rule != "full":
        return CrowdSpec(model=model, params=(("robot_rule", robot_rule), ("safe_dist", float(safe_dist))))
    if model in ("orca", "sfm"):
        return CrowdSpec(model=model, params=(("safe_dist", float(safe_dist)),))
    return CrowdSpec(model=model, params=())


# --------------------------------------------------------------------------- following pose


def follow_config(params: Mapping[str, Any]) -> FollowConfig:
    """The :class:`FollowConfig` of resolved scenario parameters (``follow``, ``distance``, ``side``)."""
    return FollowConfig(
        mode=params.get("follow", "back"),
        distance_m=float(params.get("distance", 1.5)),
        side=params.get("side", "left"),
    )


def follow_start(
    target_xy: Sequence[float], target_heading: float, follow: FollowConfig, distance_m: float | None = None
) -> RobotState:
    """The robot at its preferred following pose: ``follow.distance_m`` (or ``distance_m``)
    from the target along ``follow.angle_rad`` relative to the target's heading, facing
    the target's heading. (The released code always used 1.5 m; this uses the episode's
    distance.) ``adaptive`` side starts on the left."""
    d = follow.distance_m if distance_m is None else float(distance_m)
    bearing = target_heading + follow.angle_rad
    return RobotState(
        x=_r(target_xy[0] + d * math.cos(bearing)),
        y=_r(target_xy[1] + d * math.sin(bearing)),
        theta=_r(wrap_angle(target_heading)),
    )


def _robot_polygon(state: RobotState, robot: RobotSpec) -> Any:
    import shapely

    c, s = math.cos(state.theta), math.sin(state.theta)
    pts = [(state.x + c * x - s * y, state.y + s * x + c * y) for x, y in robot.corners_body]
    return shapely.Polygon(pts)


def fit_robot_start(
    target_xy: Sequence[float],
    target_heading: float,
    follow: FollowConfig,
    obstacles: Sequence[Obstacle],
    bounds: tuple[float, float, float, float],
    robot: RobotSpec | None = None,
) -> tuple[RobotState, float]:
    """The preferred start pose, moved towards the target in 5 cm steps (down to
    :data:`MIN_START_OFFSET_M`) while its footprint would touch an obstacle or leave the
    bounds, or a wall would stand between it and the target. Returns the pose and the offset used. Uses no randomness.

    Example: side following at 2.5 m in a 4.8 m intersection arm would put the robot in
    the corner block; it starts at the largest offset that fits instead.
    """
    import shapely

    robot = robot or RobotSpec()
    union = _obstacle_union(obstacles)
    x0, y0, x1, y1 = bounds
    d = follow.distance_m
    while True:
        state = follow_start(target_xy, target_heading, follow, d)
        poly = _robot_polygon(state, robot)
        bx0, by0, bx1, by1 = poly.bounds
        inside = bx0 >= x0 and by0 >= y0 and bx1 <= x1 and by1 <= y1
        clear = union is None or (
            poly.distance(union) >= _START_CLEARANCE_M
            and not union.intersects(shapely.LineString([target_xy, (state.x, state.y)]))
        )
        if inside and clear:
            return state, d
        d = round(d - 0.05, 6)
        if d < MIN_START_OFFSET_M - 1e-9:
            raise WorldSpecError(
                f"robot: no collision-free {follow.mode} start within "
                f"[{MIN_START_OFFSET_M}, {follow.distance_m}] m of the target at "
                f"({target_xy[0]:g}, {target_xy[1]:g})"
            )


def _obstacle_union(obstacles: Sequence[Obstacle]) -> Any:
    import shapely

    geoms = [_obstacle_geom(o) for o in obstacles]
    if not geoms:
        return None
    u = shapely.union_all(geoms)
    shapely.prepare(u)
    return u


def _obstacle_geom(o: Obstacle) -> Any:
    import shapely

    if isinstance(o, CircleObstacle):
        return shapely.Point(o.center).buffer(o.radius, quad_segs=16)
    return shapely.Polygon(o.vertices)


# --------------------------------------------------------------------------- free space


@dataclass(frozen=True, slots=True)
class _GridSpec:
    """The fields of a WorldSpec that the route grid depends on."""

    bounds: tuple[float, float, float, float]
    obstacles: tuple[Obstacle, ...]
    grid_resolution_m: float
    route_inflation_m: float


class FreeSpace:
    """The route grid people plan on: cells clear of the obstacles inflated by
    ``inflation``, with the components of the A* moves labelled (4-connectivity: A*
    does not cut corners).

    When the simulator is installed this *is* its grid
    (:func:`followbench.sim.routes.build_grid`), so a free waypoint in the start's
    component is exactly one the simulator can route to; otherwise cells whose centre
    is within ``inflation`` (+ half a cell) of an obstacle are blocked.
    """

    def __init__(
        self,
        bounds: tuple[float, float, float, float],
        obstacles: Sequence[Obstacle],
        inflation: float,
        resolution: float = 0.1,
    ) -> None:
        from scipy import ndimage

        self.bounds = bounds
        self.res = float(resolution)
        x0, y0, x1, y1 = bounds
        build_grid: Callable[[Any], Any] | None
        try:
            from followbench.sim.routes import build_grid
        except ImportError:  # pragma: no cover - simulator not installed
            build_grid = None
        if build_grid is not None:
            spec = _GridSpec(
                bounds=bounds,
                obstacles=tuple(obstacles),
                grid_resolution_m=self.res,
                route_inflation_m=float(inflation),
            )
            grid = build_grid(spec)
            self.ny, self.nx = grid.shape
            self.free: NDArray[np.bool_] = ~np.asarray(grid.inflated)
            self.labels = np.asarray(grid.component_labels())
            self.n_components = int(self.labels.max())
            return
        import shapely  # pragma: no cover - fallback

        self.nx = max(1, math.ceil((x1 - x0) / self.res - 1e-9))
        self.ny = max(1, math.ceil((y1 - y0) / self.res - 1e-9))
        xs = x0 + (np.arange(self.nx) + 0.5) * self.res
        ys = y0 + (np.arange(self.ny) + 0.5) * self.res
        gx, gy = np.meshgrid(xs, ys)  # (ny, nx)
        blocked = np.zeros((self.ny, self.nx), dtype=bool)
        union = _obstacle_union(obstacles)
        if union is not None:
            blocked = shapely.contains_xy(union.buffer(0.5 * self.res), gx, gy)
            if inflation > 0 and blocked.any():
                blocked = ndimage.distance_transform_edt(~blocked) * self.res <= inflation + 1e-9
        self.free = ~blocked
        self.labels, self.n_components = ndimage.label(self.free)

    def cell(self, p: Sequence[float]) -> tuple[int, int] | None:
        """(row, col) of the cell holding ``p``, or ``None`` outside the bounds."""
        i = math.floor((p[1] - self.bounds[1]) / self.res)
        j = math.floor((p[0] - self.bounds[0]) / self.res)
        if 0 <= i < self.ny and 0 <= j < self.nx:
            return i, j
        return None

    def is_free(self, p: Sequence[float]) -> bool:
        c = self.cell(p)
        return c is not None and bool(self.free[c])

    def component(self, p: Sequence[float]) -> int:
        """Component label of ``p`` (0 = blocked or outside)."""
        c = self.cell(p)
        return 0 if c is None else int(self.labels[c])

    def reachable(self, a: Sequence[float], b: Sequence[float]) -> bool:
        ca = self.component(a)
        return ca != 0 and ca == self.component(b)


@functools.lru_cache(maxsize=32)
def free_space(
    bounds: tuple[float, float, float, float],
    obstacles: tuple[Obstacle, ...],
    inflation: float,
    resolution: float = 0.1,
) -> FreeSpace:
    """A cached :class:`FreeSpace` (layouts with fixed geometry reuse their grid across seeds)."""
    fs = FreeSpace(bounds, obstacles, inflation, resolution)
    fs.free.setflags(write=False)
    fs.labels.setflags(write=False)
    return fs


# --------------------------------------------------------------------------- placement


@dataclass(slots=True)
class Placer:
    """Rejection sampler for people's starts and waypoints in one scenario instance.

    A start is valid when it is inside the bounds (by the person's radius), at least the
    person's radius (+5 cm) from every obstacle, on the route grid (when people plan
    routes), not overlapping a person already placed (+10 cm), and outside every start
    footprint the robot can have: the capsules from 0.75 to 2.5 m behind, left and right
    of the target (distance range of Table V), widened by the robot's circumradius. So
    the crowd never depends on the following mode or distance.
    """

    bounds: tuple[float, float, float, float]
    obstacles: Sequence[Obstacle]
    target_xy: tuple[float, float]
    target_heading: float
    rng: np.random.Generator
    inflation: float = 0.0
    route_grid: bool = True
    robot: RobotSpec = field(default_factory=RobotSpec)
    attempts: int = 500
    _union: Any = None
    _free: FreeSpace | None = None
    _people: list[tuple[float, float, float]] = field(default_factory=list)
    _capsules: list[tuple[NDArray[np.float64], NDArray[np.float64]]] = field(default_factory=list)

    def __post_init__(self) -> None:
        self._union = _obstacle_union(self.obstacles)
        if self.obstacles and self.route_grid:
            self._free = free_space(self.bounds, tuple(self.obstacles), self.inflation)
        t = np.asarray(self.target_xy, dtype=np.float64)
        for rel in (math.pi, 0.5 * math.pi, -0.5 * math.pi):
            u = np.array([math.cos(self.target_heading + rel), math.sin(self.target_heading + rel)])
            self._capsules.append((t + (MIN_START_OFFSET_M - 0.05) * u, t + FOLLOW_DISTANCE_RANGE[1] * u))

    @property
    def free_space(self) -> FreeSpace | None:
        return self._free

    def add_person(self, p: Sequence[float], radius: float = 0.3) -> None:
        """Record a placed person (the target is added by the caller first)."""
        self._people.append((float(p[0]), float(p[1]), float(radius)))

    def robot_keepout_distance(self, p: Sequence[float]) -> float:
        """Distance from ``p`` to the nearest possible robot start position."""
        q = np.asarray(p, dtype=np.float64)
        best = math.inf
        for a, b in self._capsules:
            ab = b - a
            s = float(np.clip(np.dot(q - a, ab) / float(np.dot(ab, ab)), 0.0, 1.0))
            best = min(best, float(np.linalg.norm(q - (a + s * ab))))
        return best

    def robot_keepout_lines(self) -> Any:
        """The possible robot start positions as a shapely MultiLineString (three segments)."""
        import shapely

        return shapely.MultiLineString([[tuple(a), tuple(b)] for a, b in self._capsules])

    def obstacle_clearance(self, p: Sequence[float]) -> float:
        import shapely

        if self._union is None:
            return math.inf
        pt = shapely.Point(float(p[0]), float(p[1]))
        if self._union.contains(pt):
            return -1.0
        return float(self._union.distance(pt))

    def point_ok(self, p: Sequence[float], radius: float = 0.3) -> bool:
        """In the bounds, clear of obstacles by ``radius`` (+5 cm) and on the route grid."""
        x0, y0, x1, y1 = self.bounds
        if not (x0 + radius <= p[0] <= x1 - radius and y0 + radius <= p[1] <= y1 - radius):
            return False
        if self.obstacle_clearance(p) < radius + 0.05:
            return False
        return self._free is None or self._free.is_free(p)

    def start_ok(self, p: Sequence[float], radius: float = 0.3) -> bool:
        """:meth:`point_ok`, no overlap with placed people, outside the robot's start zone."""
        if not self.point_ok(p, radius):
            return False
        for x, y, r in self._people:
            if math.hypot(p[0] - x, p[1] - y) < r + radius + _PERSON_GAP_M:
                return False
        return self.robot_keepout_distance(p) >= self.robot.circumradius_m + radius + _PERSON_GAP_M

    def reachable(self, a: Sequence[float], b: Sequence[float]) -> bool:
        """Whether a route from ``a`` to ``b`` exists on the route grid."""
        return self._free is None or self._free.reachable(a, b)

    def place_start(
        self,
        draw: Callable[[np.random.Generator], Sequence[float]],
        what: str,
        radius: float = 0.3,
        reachable_from: Sequence[float] | None = None,
    ) -> tuple[float, float]:
        """Draw starts with ``draw(rng)`` until one is valid (and, with ``reachable_from``,
        connected to that point on the route grid); record and return it. ``draw`` is
        called at once, so closures over loop variables are safe."""
        for _ in range(self.attempts):
            p = draw(self.rng)
            if self.start_ok(p, radius) and (reachable_from is None or self.reachable(reachable_from, p)):
                self.add_person(p, radius)
                return _pt(p)
        raise WorldSpecError(
            f"{what}: no valid start found in {self.attempts} attempts (too many people for the free space?)"
        )

    def place_waypoint(
        self,
        draw: Callable[[np.random.Generator], Sequence[float]],
        start: Sequence[float],
        what: str,
        radius: float = 0.3,
    ) -> tuple[float, float]:
        """Draw a waypoint with ``draw(rng)`` until it is free and reachable from ``start``."""
        for _ in range(self.attempts):
            p = draw(self.rng)
            if self.point_ok(p, radius) and self.reachable(start, p):
                return _pt(p)
        raise WorldSpecError(f"{what}: no reachable waypoint found in {self.attempts} attempts")


# --------------------------------------------------------------------------- layouts and the base


@dataclass(frozen=True, slots=True, kw_only=True)
class Layout:
    """Everything a scenario draws: the world without the robot.

    ``target_heading`` is the target's initial heading (the robot starts at its
    following pose relative to it). ``meta`` holds extra facts recorded in the world's
    meta (e.g. ``("personal_zone_m", (0.3, 0.8))``).
    """

    bounds: tuple[float, float, float, float]
    obstacles: tuple[Obstacle, ...]
    target: AgentSpec
    target_heading: float
    humans: tuple[AgentSpec, ...] = ()
    safe_dist: float = 0.5
    route_inflation_m: float = 0.8
    grid_resolution_m: float = 0.1
    meta: tuple[tuple[str, Any], ...] = ()


class ScenarioBase:
    """Base class of scenario generators (implements the Scenario protocol).

    Subclasses set ``name`` (unversioned, e.g. ``corridor``), ``version``, ``family``
    (trajectory | crowd | layout | extra), ``summary``, and ``scenario_params`` (their
    own parameters); ``params_spec`` is then ``scenario_params`` followed by
    :data:`COMMON_PARAMS` (a common parameter redeclared in ``scenario_params``
    replaces the common one). They implement :meth:`layout`; :meth:`build` places the
    robot and assembles the :class:`WorldSpec`.

    Rule for reproducibility: ``layout`` may use ``rng`` freely but must not read
    ``follow``, ``distance`` or ``side``; the robot is placed afterwards with no rng use.
    """

    name: ClassVar[str] = ""
    version: ClassVar[int] = 1
    family: ClassVar[str] = "extra"
    summary: ClassVar[str] = ""
    scenario_params: ClassVar[tuple[ParamSpec, ...]] = ()
    params_spec: ClassVar[tuple[ParamSpec, ...]] = COMMON_PARAMS

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if "scenario_params" in cls.__dict__ and "params_spec" not in cls.__dict__:
            own = tuple(cls.scenario_params)
            names = {p.name for p in own}
            cls.params_spec = own + tuple(p for p in COMMON_PARAMS if p.name not in names)
        if cls.family not in FAMILIES:
            raise TypeError(f"{cls.__name__}.family must be one of {', '.join(FAMILIES)}, got {cls.family!r}")

    @classmethod
    def versioned_name(cls) -> str:
        """The registry name, ``<name>-v<version>``."""
        return f"{cls.name}-v{cls.version}"

    def layout(self, params: Mapping[str, Any], rng: np.random.Generator) -> Layout:
        """Draw the instance without the robot. Must not depend on the follow parameters."""
        raise NotImplementedError

    def released_n_min(self, params: Mapping[str, Any]) -> int | None:
        """The released N_min (steps) of the scene these parameters describe, or ``None`` when the
        authors' release has no value for it (then ``n_min=released`` falls back to the measured
        one). Scenarios of the paper override this with the ``-m`` values of the released eval
        configs (MedlarTea/follow-bench ``socialRPF/example/robot_person_following/evaluate_scripts``)."""
        return None

    def build(self, params: Mapping[str, Any], rng: np.random.Generator) -> WorldSpec:
        """The Scenario protocol: ``params`` resolved, ``rng`` the scenario stream."""
        lay = self.layout(params, rng)
        follow = follow_config(params)
        start, offset = fit_robot_start(lay.target.start, lay.target_heading, follow, lay.obstacles, lay.bounds)
        meta = list(lay.meta)
        if abs(offset - follow.distance_m) > 1e-9:
            meta.append(("robot_start_offset_m", offset))
        n_min: int | None = None
        if str(params.get("n_min", "measured")) == "released":
            n_min = self.released_n_min(params)
            meta.append(("n_min_source", "released" if n_min is not None else "measured (no released value)"))
        target, humans = lay.target, lay.humans
        if str(params.get("people_accel", "limited")) == "instant":
            target = replace(target, a_max_mps2=INSTANT_ACCEL_MPS2)
            humans = tuple(replace(h, a_max_mps2=INSTANT_ACCEL_MPS2) for h in humans)
        world = WorldSpec(
            bounds=lay.bounds,
            obstacles=lay.obstacles,
            robot_start=start,
            target=target,
            humans=humans,
            follow=follow,
            crowd=crowd_spec(
                str(params.get("crowd", "orca")),
                lay.safe_dist,
                robot_rule=str(params.get("robot_avoidance", "full")),
            ),
            route_inflation_m=lay.route_inflation_m,
            grid_resolution_m=lay.grid_resolution_m,
            meta=tuple(meta),
            robot=ROBOT_PROFILES[str(params.get("robot", "followbench"))],
            n_min_steps=n_min,
        )
        return world


def released_value(table: Mapping[tuple[Any, ...], int], *key: Any) -> int | None:
    """Look up a released per-scene value; float key parts are compared rounded to 0.1
    (widths and gaps such as 5.6 m), ``None`` when the scene is not in ``table``."""
    norm = tuple(round(float(k), 1) if isinstance(k, float) else k for k in key)
    return table.get(norm)


def scenario_id(scenario: Any) -> str:
    """``name-vN`` of a scenario class or instance (name as is if it is already versioned)."""
    name = str(getattr(scenario, "name", type(scenario).__name__))
    version = getattr(scenario, "version", None)
    if version is None or name.endswith(f"-v{version}"):
        return name
    return f"{name}-v{version}"


def build_instance(scenario: Any, params: Mapping[str, Any] | None, seed: int, *, validate: bool = True) -> WorldSpec:
    """Build one instance of ``scenario`` (a class or an instance) for ``seed``.

    Parameters are resolved against ``params_spec`` (unknown or out-of-range values
    raise :class:`~followbench.errors.ParamError` naming the parameter and what it
    allows); ``build`` draws from ``streams(seed).scenario``; ``meta`` is stamped with
    ``scenario``, ``version``, ``params`` (sorted (name, value) pairs) and ``seed``,
    followed by what the scenario recorded. With ``validate`` the world is checked by
    :func:`followbench.sim.world.validate_world` when the simulator is installed.
    """
    inst = scenario() if isinstance(scenario, type) else scenario
    sid = scenario_id(inst)
    resolved = resolve_params(tuple(getattr(inst, "params_spec", ())), params, owner=f"scenario {sid!r}")
    rng = streams(seed).scenario
    world = inst.build(resolved, rng)
    if not isinstance(world, WorldSpec):
        raise WorldSpecError(f"scenario {sid!r}: build() returned {type(world).__name__}, not a WorldSpec")
    stamped = (
        ("scenario", str(getattr(inst, "name", sid))),
        ("version", int(getattr(inst, "version", 1))),
        ("params", tuple(sorted(resolved.items()))),
        ("seed", int(seed)),
    )
    own = tuple((k, v) for k, v in world.meta if k not in {"scenario", "version", "params", "seed"})
    world = replace(world, meta=stamped + own)
    if validate:
        _validate(world, sid, seed)
    return world


def _validate(world: WorldSpec, sid: str, seed: int) -> None:
    try:
        from followbench.sim.world import validate_world
    except ImportError:  # pragma: no cover - simulator not installed
        return
    try:
        validate_world(world)
    except WorldSpecError as exc:
        raise WorldSpecError(f"scenario {sid!r} seed {seed}: {exc}") from None
