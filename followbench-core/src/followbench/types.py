"""Typed contracts shared by the simulator, planners, scenarios and metrics.

Conventions (the whole code base follows them):

* SI units everywhere: metres, seconds, radians, m/s, rad/s. Field names carry the unit
  where it is not obvious (``dt_s``, ``distance_m``).
* World frame: x right, y up, angles counter-clockwise from +x, wrapped to ``[-pi, pi)``.
* Everything here is a frozen, slotted, keyword-only dataclass. Arrays inside are
  made read-only by the code that creates them (:func:`readonly`).
* *Specs* (``WorldSpec``, ``AgentSpec``, ...) are immutable and hashable: they hold
  tuples, not arrays, so that one scenario instance can be replayed with many seeds and
  planners, hashed into a results-store key and serialised to JSON.
* *Observations* hold numpy arrays (planners are numeric code).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

FollowMode = Literal["back", "side", "front"]
SideChoice = Literal["left", "right", "adaptive"]

#: Termination reasons an episode can end with (``EpisodeLog.termination``).
TERMINATIONS = ("completed", "collision", "lost", "planner_error", "timeout")


def readonly(a: Any, dtype: Any = np.float64) -> NDArray[Any]:
    """Return ``a`` as a C-contiguous array of ``dtype`` with the write flag cleared."""
    arr = np.array(a, dtype=dtype, copy=True)
    arr.setflags(write=False)
    return arr


def wrap_angle(a: float) -> float:
    """Wrap an angle to ``[-pi, pi)``."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


# --------------------------------------------------------------------------- robot

#: How a :class:`RobotSpec`'s acceleration limits apply (``RobotSpec.limit_rule``).
ROBOT_LIMIT_RULES = ("physical", "released")


@dataclass(frozen=True, slots=True, kw_only=True)
class RobotSpec:
    """Differential-drive robot: rectangular footprint and actuator limits.

    Defaults are the paper's (Appendix, Table "appendixSimulator"): a 0.7 x 0.55 m
    rectangle, wheelbase 0.5 m, ``|v| <= 1.5`` m/s, ``|a| <= 2.0`` m/s^2; angular limits as in
    the authors' released code (pi rad/s, pi rad/s^2).
    """

    #: Footprint length along the robot's x axis (forward), m.
    length_m: float = 0.70
    #: Footprint width, m.
    width_m: float = 0.55
    #: Distance between the wheels, m.
    wheelbase_m: float = 0.50
    #: Lowest linear velocity (reversing), m/s; <= 0.
    v_min_mps: float = -1.5
    #: Highest linear velocity, m/s. The scenarios' default ``robot`` profile (``followbench``)
    #: sets +-2.0 m/s, the released YAMLs' limit (docs/scenarios.md).
    v_max_mps: float = 1.5
    #: Highest angular velocity magnitude, rad/s.
    w_max_radps: float = math.pi
    #: Linear acceleration limit (speeding up), m/s^2.
    a_max_mps2: float = 2.0
    #: Angular acceleration limit, rad/s^2.
    alpha_max_radps2: float = math.pi
    #: Braking deceleration limit; ``None`` means the same as ``a_max_mps2``.
    #: (The released code brakes 50x harder than it accelerates; see docs/fidelity.md.)
    decel_max_mps2: float | None = None
    #: Angular braking limit (turn rate toward zero); ``None`` means ``alpha_max_radps2``.
    alpha_decel_max_radps2: float | None = None
    #: How the limits apply (:func:`followbench.sim.robot.clip_command`): ``physical`` (a
    #: speed crosses zero by braking to a stop and then accelerating the other way; a robot at
    #: rest accelerates like any other) or ``released`` (the authors' ``get_vel_range``,
    #: MedlarTea/follow-bench ``ir-sim/irsim/world/object_base.py``: per component, a moving
    #: robot may go anywhere between ``prev - brake dt`` and ``prev + accel dt`` (for a positive
    #: ``prev``), so it reverses through zero in one step at the braking rate, and one exactly at
    #: rest may take any command within the velocity box).
    limit_rule: str = "physical"

    @property
    def circumradius_m(self) -> float:
        """Radius of the circle through the footprint's corners (0.445 m by default)."""
        return 0.5 * math.hypot(self.length_m, self.width_m)

    @property
    def corners_body(self) -> FloatArray:
        """Footprint corners in the body frame, counter-clockwise, shape (4, 2)."""
        hl, hw = 0.5 * self.length_m, 0.5 * self.width_m
        return readonly([[hl, hw], [-hl, hw], [-hl, -hw], [hl, -hw]])

    def validate(self) -> None:
        for name in (
            "length_m",
            "width_m",
            "wheelbase_m",
            "v_max_mps",
            "w_max_radps",
            "a_max_mps2",
            "alpha_max_radps2",
        ):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"RobotSpec.{name} must be a positive finite number, got {value!r}")
        if not (math.isfinite(self.v_min_mps) and self.v_min_mps <= 0):
            raise ValueError(f"RobotSpec.v_min_mps must be <= 0, got {self.v_min_mps!r}")
        for name in ("decel_max_mps2", "alpha_decel_max_radps2"):
            value = getattr(self, name)
            if value is not None and not (math.isfinite(value) and value > 0):
                raise ValueError(f"RobotSpec.{name} must be positive and finite, or None; got {value!r}")
        if self.limit_rule not in ROBOT_LIMIT_RULES:
            raise ValueError(
                f"RobotSpec.limit_rule must be one of {', '.join(ROBOT_LIMIT_RULES)}, got {self.limit_rule!r}"
            )


@dataclass(frozen=True, slots=True, kw_only=True)
class RobotState:
    """Robot pose (world frame) and its current, executed velocity."""

    #: Position of the footprint centre, m (world frame).
    x: float
    #: Position of the footprint centre, m (world frame).
    y: float
    #: Heading, rad, counter-clockwise from the world's +x, in ``[-pi, pi)``.
    theta: float
    #: Linear velocity the base executed over the last step, m/s (after clipping to the limits).
    v: float = 0.0
    #: Angular velocity the base executed over the last step, rad/s.
    w: float = 0.0

    @property
    def position(self) -> FloatArray:
        """``[x, y]``, shape (2,)."""
        return np.array([self.x, self.y])

    @property
    def pose(self) -> FloatArray:
        """``[x, y, theta]``, shape (3,)."""
        return np.array([self.x, self.y, self.theta])


# --------------------------------------------------------------------------- people


@dataclass(frozen=True, slots=True, kw_only=True)
class Person:
    """One person as the robot perceives it (or as ground truth records it)."""

    #: Stable id (0 is the target; humans 1..H), as from a tracker.
    id: int
    #: Centre, m (world frame).
    x: float
    #: Centre, m (world frame).
    y: float
    #: Velocity, m/s (world frame).
    vx: float = 0.0
    #: Velocity, m/s (world frame).
    vy: float = 0.0
    #: Radius of the person's disk, m.
    radius: float = 0.3

    @property
    def position(self) -> FloatArray:
        """``[x, y]``, shape (2,)."""
        return np.array([self.x, self.y])

    @property
    def velocity(self) -> FloatArray:
        """``[vx, vy]``, shape (2,)."""
        return np.array([self.vx, self.vy])


@dataclass(frozen=True, slots=True, kw_only=True)
class People:
    """A batch of people, as arrays (what planners get for the visible humans).

    Row ``i`` of every array is one person; the arrays are read-only. ``len(people)`` is
    the number of people, iterating yields :class:`Person` objects, and
    :meth:`person` gives one.
    """

    #: Stable ids, shape (N,), int64.
    ids: IntArray
    #: Centres, m (world frame), shape (N, 2).
    positions: FloatArray
    #: Velocities, m/s (world frame), shape (N, 2).
    velocities: FloatArray
    #: Disk radii, m, shape (N,).
    radii: FloatArray

    @staticmethod
    def empty() -> People:
        """No people (the shared empty batch)."""
        return _EMPTY_PEOPLE

    def __len__(self) -> int:
        return int(self.ids.shape[0])

    def person(self, i: int) -> Person:
        """Row ``i`` as a :class:`Person`."""
        return Person(
            id=int(self.ids[i]),
            x=float(self.positions[i, 0]),
            y=float(self.positions[i, 1]),
            vx=float(self.velocities[i, 0]),
            vy=float(self.velocities[i, 1]),
            radius=float(self.radii[i]),
        )

    def __iter__(self):  # type: ignore[no-untyped-def]
        return (self.person(i) for i in range(len(self)))


_EMPTY_PEOPLE = People(
    ids=readonly(np.zeros(0), np.int64),
    positions=readonly(np.zeros((0, 2))),
    velocities=readonly(np.zeros((0, 2))),
    radii=readonly(np.zeros(0)),
)


# --------------------------------------------------------------------------- sensing


@dataclass(frozen=True, slots=True, kw_only=True)
class LidarSpec:
    """2D LiDAR. Paper: 200 beams over 360 deg, 5 m. Beams are spaced over
    ``[-fov/2, fov/2)`` so a 360 deg scan has no duplicated beam."""

    #: Number of beams.
    beams: int = 200
    #: Field of view, rad, centred on the robot's heading.
    fov_rad: float = 2.0 * math.pi
    #: Shortest range reported, m.
    range_min_m: float = 0.0
    #: Longest range, m; a beam without a return reports exactly this value.
    range_max_m: float = 5.0
    #: Gaussian range noise (std, m); 0 = exact. Drawn from the episode's sensor stream.
    noise_std_m: float = 0.0
    #: Probability that a beam returns no echo (reported as ``range_max_m``).
    dropout: float = 0.0

    def angles(self) -> FloatArray:
        """Beam angles in the robot frame, shape (beams,)."""
        return readonly(-0.5 * self.fov_rad + self.fov_rad * np.arange(self.beams) / self.beams)


@dataclass(frozen=True, slots=True, kw_only=True)
class VisibilitySpec:
    """When a person counts as visible (see docs/simulator.md, "Visibility").

    A person is visible when its centre is within ``range_m`` (plus its radius) of the
    sensor, some part of its disk lies inside the field of view, and the unoccluded
    fraction of the disk's angular extent, seen from the sensor, is at least
    ``min_visible_fraction``. Occluders are static obstacles and other people's disks.
    """

    #: Sensing range, m (to the person's disk).
    range_m: float = 5.0
    #: Field of view, rad, centred on the robot's heading.
    fov_rad: float = 2.0 * math.pi
    #: Unoccluded fraction of the disk's angular extent needed to count as visible.
    min_visible_fraction: float = 0.2


@dataclass(frozen=True, slots=True, kw_only=True)
class LidarScan:
    """A scan in the robot frame: ``ranges[i]`` along ``angles[i]``; ``range_max_m``
    means no return. :meth:`points_robot` and :meth:`points_world` give the hit points."""

    #: Beam angles, rad, in the robot frame (0 = straight ahead, counter-clockwise), shape (B,).
    angles: FloatArray
    #: Range along each beam, m, shape (B,); exactly ``range_max_m`` where the beam hit nothing.
    ranges: FloatArray
    #: The sensor's maximum range, m (the "no return" value).
    range_max_m: float
    #: The sensor's minimum range, m.
    range_min_m: float = 0.0

    def points_robot(self) -> FloatArray:
        """Hit points (beams with a return) in the robot frame, shape (K, 2)."""
        hit = self.ranges < self.range_max_m
        r, a = self.ranges[hit], self.angles[hit]
        return np.column_stack((r * np.cos(a), r * np.sin(a)))

    def points_world(self, robot: RobotState) -> FloatArray:
        """Hit points in the world frame, shape (K, 2)."""
        p = self.points_robot()
        c, s = math.cos(robot.theta), math.sin(robot.theta)
        return np.column_stack((robot.x + c * p[:, 0] - s * p[:, 1], robot.y + s * p[:, 0] + c * p[:, 1]))


# --------------------------------------------------------------------------- following


@dataclass(frozen=True, slots=True, kw_only=True)
class FollowConfig:
    """The preferred following pose relative to the target.

    ``mode`` back | side | front; ``distance_m`` centre-to-centre distance (paper: 1.5 m;
    Table V sweeps 1.0..2.5 m); for side following, ``side`` left | right | adaptive.
    """

    #: ``back``, ``side`` or ``front``.
    mode: FollowMode = "back"
    #: Preferred centre-to-centre distance to the target, m.
    distance_m: float = 1.5
    #: For side following: ``left``, ``right`` or ``adaptive`` (the nearer side).
    side: SideChoice = "left"

    @property
    def angle_rad(self) -> float:
        """Preferred bearing of the robot seen from the target, relative to the target's
        heading: back = pi, left side = +pi/2, right side = -pi/2, front = 0."""
        if self.mode == "back":
            return math.pi
        if self.mode == "front":
            return 0.0
        return -0.5 * math.pi if self.side == "right" else 0.5 * math.pi

    def validate(self) -> None:
        if self.mode not in ("back", "side", "front"):
            raise ValueError(f"follow mode must be one of back, side, front; got {self.mode!r}")
        if self.side not in ("left", "right", "adaptive"):
            raise ValueError(f"follow side must be one of left, right, adaptive; got {self.side!r}")
        if not (math.isfinite(self.distance_m) and 0.0 < self.distance_m <= 10.0):
            raise ValueError(f"following distance must be in (0, 10] m; got {self.distance_m!r}")


# --------------------------------------------------------------------------- planner I/O


@dataclass(frozen=True, slots=True, kw_only=True)
class PlannerContext:
    """What a planner is told once, at ``reset``: its body, its sensor and its task.

    Never the map, the humans' routes or anything else a real robot would not know.
    """

    #: The robot's footprint and actuator limits (commands beyond them are clipped).
    robot: RobotSpec
    #: The LiDAR (beams, field of view, range; noise and dropout levels).
    lidar: LidarSpec
    #: When a person counts as visible (and so appears in observations).
    visibility: VisibilitySpec
    #: The following task: mode, distance, side.
    follow: FollowConfig
    #: Control period, s: ``plan`` is called once per ``dt_s`` of simulated time.
    dt_s: float = 0.1


@dataclass(frozen=True, slots=True, kw_only=True)
class Observation:
    """What the robot senses at one step: all a planner ever sees.

    ``target`` is ``None`` when the target is not visible; ``humans`` holds only the
    visible other people (ids are stable across steps, as from a tracker).
    """

    #: Step index ``k`` (0 at the first call after ``reset``).
    step: int
    #: Simulated time of the observation, s (``k * dt_s``).
    t_s: float
    #: Control period, s.
    dt_s: float
    #: The robot's own pose (world frame) and executed velocity (odometry).
    robot: RobotState
    #: The LiDAR scan taken at this step, robot frame.
    scan: LidarScan
    #: The target, or ``None`` when it is not visible (occluded, out of range or out of view).
    target: Person | None
    #: The visible other people only (world frame); ids are stable across steps.
    humans: People
    #: The following task (the same as ``PlannerContext.follow``).
    follow: FollowConfig


@dataclass(frozen=True, slots=True, kw_only=True)
class PlanDebug:
    """Optional planner introspection, recorded in the episode log and drawn by
    ``fb render``.

    ``mode`` is the planner's own state label (``follow``, ``search``, ...);
    ``path`` its planned robot path in the world frame, shape (K, 2);
    ``goal`` the point it aims at; ``obstacles`` the polygons it avoided (world frame).
    """

    #: The planner's own state label, recorded per step (``planner_mode`` in the log).
    mode: str = "follow"
    #: Planned robot path, m (world frame), shape (K, 2); recorded and drawn by ``fb render``.
    path: FloatArray | None = None
    #: The point the planner aims at, m (world frame).
    goal: tuple[float, float] | None = None
    #: Obstacle polygons the planner avoided, each (M, 2), m (world frame).
    obstacles: tuple[FloatArray, ...] = ()
    #: Named numbers about this step, e.g. solver iterations or a count of solver failures.
    info: dict[str, float] = field(default_factory=dict)


@dataclass(frozen=True, slots=True, kw_only=True)
class Command:
    """Velocity command for the differential-drive base, applied over the next ``dt_s``.

    Keyword-only: ``Command(v=0.8, w=0.1)``. A command beyond the robot's limits is clipped
    by the base (and counted); a non-finite one ends the episode as ``planner_error``.
    """

    #: Linear velocity, m/s (forward positive).
    v: float
    #: Angular velocity, rad/s (counter-clockwise positive).
    w: float
    #: Optional introspection, recorded in the episode log and drawn by ``fb render``.
    debug: PlanDebug | None = None


# --------------------------------------------------------------------------- world spec


@dataclass(frozen=True, slots=True, kw_only=True)
class PolygonObstacle:
    """A static polygon; ``vertices`` counter-clockwise or clockwise, not closed."""

    vertices: tuple[tuple[float, float], ...]
    name: str = ""


@dataclass(frozen=True, slots=True, kw_only=True)
class CircleObstacle:
    """A static disk (pillar)."""

    center: tuple[float, float]
    radius: float
    name: str = ""


Obstacle = PolygonObstacle | CircleObstacle

AfterLastWaypoint = Literal["stop", "loop", "reverse", "new_goal"]


@dataclass(frozen=True, slots=True, kw_only=True)
class AgentSpec:
    """A simulated person: where it starts and where it wants to go.

    ``waypoints`` are visited in order. With ``plan_path`` the simulator plans an
    8-connected A* route on the inflated grid through them and follows it as ~1 m
    sub-goals; without, it walks straight between waypoints.
    ``after_last`` says what happens at the last waypoint: ``stop`` (stand still, as the
    released code), ``loop`` (start over), ``reverse`` (walk the route back), or
    ``new_goal`` (draw a new free goal from the crowd stream).
    """

    id: int
    start: tuple[float, float]
    waypoints: tuple[tuple[float, float], ...]
    radius: float = 0.3
    v_pref_mps: float = 1.5
    v_max_mps: float = 1.5
    a_max_mps2: float = 1.0
    waypoint_threshold_m: float = 0.1
    goal_threshold_m: float = 0.1
    plan_path: bool = True
    after_last: AfterLastWaypoint = "stop"
    #: Start moving only after this many seconds (e.g. rotate-then-walk, join a crowd).
    start_delay_s: float = 0.0
    #: Whether this agent reacts to the robot (humans do; the target does not, by default).
    yields_to_robot: bool = True
    #: Crowd-model parameters that differ from the world's (e.g. ``{"safe_dist": 0.4}``).
    overrides: tuple[tuple[str, float], ...] = ()


@dataclass(frozen=True, slots=True, kw_only=True)
class CrowdSpec:
    """Which crowd model moves the people, and its parameters (name -> value)."""

    model: str = "orca"
    params: tuple[tuple[str, float | str], ...] = ()

    def param_dict(self) -> dict[str, float | str]:
        return dict(self.params)


@dataclass(frozen=True, slots=True, kw_only=True)
class WorldSpec:
    """An immutable, hashable scenario instance: everything the simulator needs.

    ``bounds`` is (xmin, ymin, xmax, ymax); the world edge is not an obstacle unless a
    scenario adds walls. ``route_inflation_m`` is how far the A* grid is inflated around
    obstacles for people's routes. ``time_limit_steps`` is N_max when the scenario knows
    it (the protocol computes it from N_min otherwise). ``meta`` records the scenario
    name, version, parameters and seed.
    """

    bounds: tuple[float, float, float, float]
    obstacles: tuple[Obstacle, ...]
    robot_start: RobotState
    target: AgentSpec
    humans: tuple[AgentSpec, ...]
    follow: FollowConfig = FollowConfig()
    crowd: CrowdSpec = CrowdSpec()
    robot: RobotSpec = RobotSpec()
    lidar: LidarSpec = LidarSpec()
    visibility: VisibilitySpec = VisibilitySpec()
    dt_s: float = 0.1
    grid_resolution_m: float = 0.1
    route_inflation_m: float = 0.8
    time_limit_steps: int | None = None
    n_min_steps: int | None = None
    #: End the episode at the first robot collision (the paper); else count and go on.
    stop_on_collision: bool = True
    meta: tuple[tuple[str, Any], ...] = ()

    def meta_dict(self) -> dict[str, Any]:
        return dict(self.meta)


# --------------------------------------------------------------------------- simulator output


@dataclass(frozen=True, slots=True, kw_only=True)
class Collision:
    """What the robot's footprint touched: ``kind`` obstacle | human | target, ``index``
    into the world's obstacles or humans (``-1`` for the target), ``id`` the person id."""

    kind: Literal["obstacle", "human", "target"]
    index: int
    id: int = -1


@dataclass(frozen=True, slots=True, kw_only=True)
class WorldState:
    """Ground truth after a step. Kept by the simulator and the log; never given to a
    planner."""

    step: int
    t_s: float
    robot: RobotState
    target: Person
    humans: People
    target_visible: bool
    target_visible_fraction: float
    humans_visible: BoolArray
    collisions: tuple[Collision, ...] = ()
    target_done: bool = False


@dataclass(frozen=True, slots=True, kw_only=True)
class StepResult:
    """What ``Simulator.step`` returns: the planner's next observation, the ground truth,
    and whether the command had to be clipped to the robot's limits."""

    observation: Observation
    state: WorldState
    clipped: bool = False
    executed_v: float = 0.0
    executed_w: float = 0.0
