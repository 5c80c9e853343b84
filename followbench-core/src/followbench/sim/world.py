"""Static world: validation of a :class:`~followbench.types.WorldSpec` and its compiled,
array form used by the LiDAR, visibility, collision and crowd code.

``validate_world`` raises :class:`~followbench.errors.WorldSpecError` with a one-line
message naming the object (``obstacle 3 (wall-left): polygon is self-intersecting``,
``human 7: starts inside obstacle 2``, ``target: start is NaN``, ...). People are named
``target`` or ``human <i>`` where ``i`` is the index in ``WorldSpec.humans`` (the index
that :class:`~followbench.types.Collision` also uses); obstacles by their index in
``WorldSpec.obstacles`` and, when set, their name.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, TypeVar

import numpy as np

from followbench.errors import WorldSpecError
from followbench.sim import geometry as geo
from followbench.types import (
    AgentSpec,
    CircleObstacle,
    FloatArray,
    IntArray,
    PolygonObstacle,
    WorldSpec,
    readonly,
)

# numpy's C count_nonzero: np.count_nonzero wraps it in a Python function (0.2 us vs 0.05 us a
# call). Its module is private, so any layout change falls back to the public function.
try:
    from numpy._core.multiarray import count_nonzero
except ImportError:  # pragma: no cover - numpy < 2 or a moved module
    try:
        from numpy.core.multiarray import count_nonzero  # type: ignore[no-redef]
    except ImportError:
        count_nonzero = np.count_nonzero  # type: ignore[assignment]

__all__ = [
    "StaticWorld",
    "agent_label",
    "compile_world",
    "count_nonzero",
    "obstacle_label",
    "record_maker",
    "validate_world",
]

_R = TypeVar("_R")


def record_maker(cls: type[_R]) -> Callable[..., _R]:
    """A faster keyword-only constructor for a frozen, slotted dataclass without
    ``__post_init__`` (the records the simulator builds at every step: ``RobotState``,
    ``Person``, ``People``, ``LidarScan``, ``Observation``, ``WorldState``, ``StepResult``).

    The dataclass ``__init__`` of a frozen class sets each field through
    ``object.__setattr__``; this one writes the slots through their descriptors, the same
    values, so the object is the same (equal, same fields, still frozen): about 0.4-0.7 us
    instead of 0.9-1.8 us per record. Same parameters and defaults as the class; any other
    class (no slots, a ``__post_init__``, a default factory) gets the class itself."""
    flds = dataclasses.fields(cls)  # type: ignore[arg-type]
    if (
        not dataclasses.is_dataclass(cls)
        or hasattr(cls, "__post_init__")
        or "__slots__" not in cls.__dict__
        or any(f.default_factory is not dataclasses.MISSING or not f.init for f in flds)
    ):
        return cls
    ns: dict[str, Any] = {"_new": object.__new__, "_cls": cls}
    params, body = [], []
    for i, f in enumerate(flds):
        ns[f"_s{i}"] = getattr(cls, f.name).__set__
        if f.default is dataclasses.MISSING:
            params.append(f.name)
        else:
            ns[f"_d{i}"] = f.default
            params.append(f"{f.name}=_d{i}")
        body.append(f"    _s{i}(o, {f.name})\n")
    src = f"def make(*, {', '.join(params)}):\n    o = _new(_cls)\n{''.join(body)}    return o\n"
    exec(src, ns)  # noqa: S102 - generated from the dataclass fields above
    make = ns["make"]
    make.__doc__ = f"{cls.__name__}(...) without the frozen __setattr__ (see record_maker)"
    return make  # type: ignore[no-any-return]


@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class StaticWorld:
    """The static part of a world as read-only arrays (metres).

    ``segments`` (M, 2, 2): every polygon edge; ``segment_owner`` (M,): the index of its
    obstacle in ``WorldSpec.obstacles``; ``circles`` (C, 3): x, y, r of the circle
    obstacles; ``circle_owner`` (C,): their obstacle index; ``bounds`` (xmin, ymin, xmax,
    ymax); ``n_obstacles``: ``len(WorldSpec.obstacles)``; ``polygons``: each polygon's
    vertices (n, 2), indexed like ``polygon_owner``.
    """

    bounds: tuple[float, float, float, float]
    segments: FloatArray
    segment_owner: IntArray
    circles: FloatArray
    circle_owner: IntArray
    n_obstacles: int
    polygons: tuple[FloatArray, ...]
    polygon_owner: IntArray
    #: (M,) -1 for edges of counter-clockwise polygons, +1 for clockwise ones: edge m faces
    #: a point p (p is on its outer side) iff ``cross(a_m - p, b_m - a_m) * facing[m] > 0``.
    segment_facing: FloatArray
    #: (M, 4) each edge's bounding box xmin, ymin, xmax, ymax (broad phase).
    segment_bboxes: FloatArray
    #: (K, 4) each obstacle's bounding box (circles included), indexed like ``obstacles``.
    obstacle_bboxes: FloatArray
    #: Derived, pose-independent arrays that the sensing code computes once per compiled
    #: world (e.g. edge vectors and lengths); not part of the world's value.
    cache: dict[Any, Any] = field(default_factory=dict, repr=False, compare=False)


def compile_world(spec: WorldSpec) -> StaticWorld:
    """Compile the obstacles of a (validated) world into segment and circle arrays."""
    segs: list[FloatArray] = []
    owners: list[int] = []
    circles: list[tuple[float, float, float]] = []
    circle_owner: list[int] = []
    polys: list[FloatArray] = []
    poly_owner: list[int] = []
    facing: list[float] = []
    for k, ob in enumerate(spec.obstacles):
        if isinstance(ob, PolygonObstacle):
            s = geo.polygon_segments(ob.vertices)
            segs.append(s)
            owners.extend([k] * s.shape[0])
            polys.append(readonly(ob.vertices))
            poly_owner.append(k)
            cross = s[:, 0, 0] * s[:, 1, 1] - s[:, 0, 1] * s[:, 1, 0]  # shoelace: 2 x signed area
            facing.extend([-1.0 if cross.sum() > 0.0 else 1.0] * s.shape[0])
        else:
            circles.append((float(ob.center[0]), float(ob.center[1]), float(ob.radius)))
            circle_owner.append(k)
    seg_arr = np.concatenate(segs, axis=0) if segs else np.zeros((0, 2, 2))
    seg_bb = np.column_stack((seg_arr.min(axis=1), seg_arr.max(axis=1))) if segs else np.zeros((0, 4))
    ob_bb = np.zeros((len(spec.obstacles), 4))
    for k, ob in enumerate(spec.obstacles):
        if isinstance(ob, PolygonObstacle):
            v = np.asarray(ob.vertices, dtype=np.float64)
            ob_bb[k] = (*v.min(axis=0), *v.max(axis=0))
        else:
            cx, cy, r = float(ob.center[0]), float(ob.center[1]), float(ob.radius)
            ob_bb[k] = (cx - r, cy - r, cx + r, cy + r)
    return StaticWorld(
        bounds=tuple(float(b) for b in spec.bounds),  # type: ignore[arg-type]
        segments=readonly(seg_arr),
        segment_owner=readonly(owners, np.int64).reshape(-1),
        circles=readonly(np.array(circles, dtype=np.float64).reshape(-1, 3)),
        circle_owner=readonly(circle_owner, np.int64).reshape(-1),
        n_obstacles=len(spec.obstacles),
        polygons=tuple(polys),
        polygon_owner=readonly(poly_owner, np.int64).reshape(-1),
        segment_facing=readonly(facing).reshape(-1),
        segment_bboxes=readonly(seg_bb),
        obstacle_bboxes=readonly(ob_bb),
    )


# --------------------------------------------------------------------------- validation


def obstacle_label(spec: WorldSpec, k: int) -> str:
    """``obstacle 3`` or ``obstacle 3 (wall-left)``."""
    name = spec.obstacles[k].name
    return f"obstacle {k} ({name})" if name else f"obstacle {k}"


def agent_label(i: int) -> str:
    """``target`` for agent 0, ``human <i-1>`` for the others (agent order of the simulator)."""
    return "target" if i == 0 else f"human {i - 1}"


def _finite_problem(values: Sequence[float]) -> str | None:
    arr = np.asarray(values, dtype=np.float64)
    if np.isnan(arr).any():
        return "NaN"
    if not np.isfinite(arr).all():
        return "infinite"
    return None


def _check_positive(label: str, name: str, value: float, *, allow_zero: bool = False) -> None:
    ok = math.isfinite(value) and (value >= 0.0 if allow_zero else value > 0.0)
    if not ok:
        need = "a non-negative" if allow_zero else "a positive"
        raise WorldSpecError(f"{label}: {name} must be {need} finite number, got {value!r}")


def _check_agent(label: str, a: AgentSpec) -> None:
    bad = _finite_problem(a.start)
    if len(a.start) != 2:
        raise WorldSpecError(f"{label}: start must be an (x, y) pair")
    if bad:
        raise WorldSpecError(f"{label}: start is {bad}")
    for j, wp in enumerate(a.waypoints):
        if len(wp) != 2:
            raise WorldSpecError(f"{label}: waypoint {j} must be an (x, y) pair")
        bad = _finite_problem(wp)
        if bad:
            raise WorldSpecError(f"{label}: waypoint {j} is {bad}")
    _check_positive(label, "radius", a.radius)
    _check_positive(label, "v_pref_mps", a.v_pref_mps, allow_zero=True)
    _check_positive(label, "v_max_mps", a.v_max_mps)
    _check_positive(label, "a_max_mps2", a.a_max_mps2)
    _check_positive(label, "waypoint_threshold_m", a.waypoint_threshold_m)
    _check_positive(label, "goal_threshold_m", a.goal_threshold_m)
    _check_positive(label, "start_delay_s", a.start_delay_s, allow_zero=True)
    for key, val in a.overrides:
        if not math.isfinite(float(val)):
            raise WorldSpecError(f"{label}: override {key} is {_finite_problem([val])}")


def validate_world(spec: WorldSpec) -> None:
    """Raise :class:`WorldSpecError` if ``spec`` cannot be simulated.

    Checks, in this order: bounds; time step and grid; robot, LiDAR, visibility and
    follow settings; every obstacle (finite, >= 3 vertices, non-zero area, simple; circle
    radius > 0); every person (finite start and waypoints, positive limits, start inside
    the bounds, not inside or overlapping an obstacle, no waypoint inside an obstacle);
    people overlapping each other at the start; the robot (finite pose, footprint free of
    obstacles and people at the start).
    """
    b = spec.bounds
    if len(b) != 4 or _finite_problem(b):
        raise WorldSpecError(f"world: bounds must be 4 finite numbers (xmin, ymin, xmax, ymax), got {b!r}")
    if not (b[0] < b[2] and b[1] < b[3]):
        raise WorldSpecError(f"world: bounds must have xmin < xmax and ymin < ymax, got {b!r}")
    _check_positive("world", "dt_s", spec.dt_s)
    _check_positive("world", "grid_resolution_m", spec.grid_resolution_m)
    _check_positive("world", "route_inflation_m", spec.route_inflation_m, allow_zero=True)
    try:
        spec.robot.validate()
        spec.follow.validate()
    except ValueError as exc:
        raise WorldSpecError(f"robot: {exc}") from None
    if spec.robot.decel_max_mps2 is not None:
        _check_positive("robot", "decel_max_mps2", spec.robot.decel_max_mps2)
    lid = spec.lidar
    if lid.beams < 1:
        raise WorldSpecError(f"lidar: beams must be >= 1, got {lid.beams}")
    _check_positive("lidar", "fov_rad", lid.fov_rad)
    if lid.fov_rad > 2.0 * math.pi + 1e-12:
        raise WorldSpecError(f"lidar: fov_rad must be <= 2 pi, got {lid.fov_rad!r}")
    _check_positive("lidar", "range_min_m", lid.range_min_m, allow_zero=True)
    _check_positive("lidar", "range_max_m", lid.range_max_m)
    if lid.range_min_m >= lid.range_max_m:
        raise WorldSpecError("lidar: range_min_m must be < range_max_m")
    _check_positive("lidar", "noise_std_m", lid.noise_std_m, allow_zero=True)
    if not (0.0 <= lid.dropout <= 1.0):
        raise WorldSpecError(f"lidar: dropout must be in [0, 1], got {lid.dropout!r}")
    vis = spec.visibility
    _check_positive("visibility", "range_m", vis.range_m)
    _check_positive("visibility", "fov_rad", vis.fov_rad)
    if vis.fov_rad > 2.0 * math.pi + 1e-12:
        raise WorldSpecError(f"visibility: fov_rad must be <= 2 pi, got {vis.fov_rad!r}")
    if not (0.0 <= vis.min_visible_fraction <= 1.0):
        raise WorldSpecError(f"visibility: min_visible_fraction must be in [0, 1], got {vis.min_visible_fraction!r}")

    for k, ob in enumerate(spec.obstacles):
        label = obstacle_label(spec, k)
        if isinstance(ob, PolygonObstacle):
            problem = geo.polygon_problem(ob.vertices)
            if problem:
                raise WorldSpecError(f"{label}: {problem}")
        elif isinstance(ob, CircleObstacle):
            bad = _finite_problem(ob.center)
            if bad:
                raise WorldSpecError(f"{label}: center is {bad}")
            _check_positive(label, "radius", ob.radius)
        else:
            raise WorldSpecError(f"{label}: unknown obstacle type {type(ob).__name__}")

    agents = (spec.target, *spec.humans)
    for i, a in enumerate(agents):
        _check_agent(agent_label(i), a)
    ids = [a.id for a in agents]
    if len(set(ids)) != len(ids):
        dup = next(x for x in ids if ids.count(x) > 1)
        raise WorldSpecError(f"people: id {dup} is used twice")

    sw = compile_world(spec)
    starts = np.array([a.start for a in agents], dtype=np.float64)
    radii = np.array([a.radius for a in agents], dtype=np.float64)
    _check_people_vs_obstacles(spec, sw, agents, starts, radii)
    _check_people_overlap(starts, radii)
    _check_robot(spec, sw, starts, radii)


def _obstacle_distances(sw: StaticWorld, points: FloatArray) -> tuple[FloatArray, np.ndarray]:
    """Distance from each point to each obstacle's boundary (P, K), and whether each point
    is inside each obstacle (P, K)."""
    p = points.reshape(-1, 2)
    k = sw.n_obstacles
    dist = np.full((p.shape[0], k), np.inf)
    inside = np.zeros((p.shape[0], k), dtype=bool)
    if sw.segments.shape[0]:
        d = geo.point_segment_distances(p, sw.segments)
        for col in range(k):  # validation only, not the hot path
            sel = sw.segment_owner == col
            if sel.any():
                dist[:, col] = d[:, sel].min(axis=1)
        inside |= geo.points_in_polygons(p, sw.segments, sw.segment_owner, k)
    if sw.circles.shape[0]:
        dc = np.hypot(p[:, 0:1] - sw.circles[:, 0], p[:, 1:2] - sw.circles[:, 1])
        dist[:, sw.circle_owner] = np.abs(dc - sw.circles[:, 2])
        inside[:, sw.circle_owner] = dc < sw.circles[:, 2]
    return dist, inside


def _check_people_vs_obstacles(
    spec: WorldSpec, sw: StaticWorld, agents: Sequence[AgentSpec], starts: FloatArray, radii: FloatArray
) -> None:
    xmin, ymin, xmax, ymax = spec.bounds
    for i, (x, y) in enumerate(starts):
        if not (xmin <= x <= xmax and ymin <= y <= ymax):
            raise WorldSpecError(f"{agent_label(i)}: starts outside the world bounds at ({x:g}, {y:g})")
    if sw.n_obstacles == 0:
        return
    dist, inside = _obstacle_distances(sw, starts)
    for i in range(len(agents)):
        if inside[i].any():
            k = int(np.argmax(inside[i]))
            raise WorldSpecError(f"{agent_label(i)}: starts inside {obstacle_label(spec, k)}")
        k = int(np.argmin(dist[i]))
        if dist[i, k] < radii[i]:
            raise WorldSpecError(
                f"{agent_label(i)}: starts overlapping {obstacle_label(spec, k)} "
                f"(clearance {dist[i, k]:.3f} m < radius {radii[i]:.3f} m)"
            )
        if agents[i].waypoints:
            _, win = _obstacle_distances(sw, np.asarray(agents[i].waypoints, dtype=np.float64))
            if win.any():
                j, k = (int(v) for v in np.argwhere(win)[0])
                raise WorldSpecError(f"{agent_label(i)}: waypoint {j} is inside {obstacle_label(spec, k)}")


def _check_people_overlap(starts: FloatArray, radii: FloatArray) -> None:
    n = starts.shape[0]
    if n < 2:
        return
    d = np.hypot(starts[:, None, 0] - starts[None, :, 0], starts[:, None, 1] - starts[None, :, 1])
    gap = d - (radii[:, None] + radii[None, :])
    iu = np.triu_indices(n, k=1)
    bad = gap[iu] < 0.0
    if bad.any():
        m = int(np.argmax(bad))
        i, j = int(iu[0][m]), int(iu[1][m])
        raise WorldSpecError(
            f"{agent_label(i)} and {agent_label(j)} overlap at start "
            f"(distance {d[i, j]:.3f} m < {radii[i] + radii[j]:.3f} m)"
        )


def _check_robot(spec: WorldSpec, sw: StaticWorld, starts: FloatArray, radii: FloatArray) -> None:
    rs = spec.robot_start
    bad = _finite_problem([rs.x, rs.y, rs.theta, rs.v, rs.w])
    if bad:
        raise WorldSpecError(f"robot: start is {bad}")
    L, W = spec.robot.length_m, spec.robot.width_m
    poly_hit = geo.rect_polygons_intersect(rs.x, rs.y, rs.theta, L, W, sw.segments, sw.segment_owner, sw.n_obstacles)
    circ_hit = geo.rect_disks_intersect(rs.x, rs.y, rs.theta, L, W, sw.circles)
    hit = poly_hit.copy()
    hit[sw.circle_owner[circ_hit]] = True
    if hit.any():
        raise WorldSpecError(f"robot: starts in collision with {obstacle_label(spec, int(np.argmax(hit)))}")
    people = np.column_stack((starts, radii))
    ph = geo.rect_disks_intersect(rs.x, rs.y, rs.theta, L, W, people)
    if ph.any():
        raise WorldSpecError(f"robot: starts in collision with {agent_label(int(np.argmax(ph)))}")
