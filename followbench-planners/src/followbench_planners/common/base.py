"""``FollowingPlanner``: the glue every built-in planner shares.

Per step (``plan``): fuse the target (and, if asked, the visible humans) into their
Kalman tracks; extract obstacles from the scan; pick the goal (the following pose while
the target is visible, the search goal from its prediction when it is not); then call
the subclass's :meth:`FollowingPlanner.control`, which implements only the control law.
The command is sanitised (finite, within the robot's velocity limits) and carries a
:class:`~followbench.types.PlanDebug` with the mode (``follow``/``search``), the planned
path (world frame), the goal and the obstacle polygons.

A third-party planner can subclass this (declare ``params = COMMON_PARAMS + (...)``,
implement ``control``) or use the modules (tracking, perception, following, search)
directly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from followbench.params import ParamSpec, resolve_params
from followbench.types import (
    Command,
    FloatArray,
    Observation,
    People,
    PlanDebug,
    PlannerContext,
    RobotState,
)
from followbench_planners.common.following import FollowGoal, FollowGoalSelector, TargetDetour, TargetHeading
from followbench_planners.common.perception import ObstacleExtractor, Obstacles, remove_people_points, scan_points_world
from followbench_planners.common.search import TargetSearch
from followbench_planners.common.tracking import BatchedCVKF, KFParams, TargetTracker, TrackPrediction

#: m; ``search_goal_motion=moving``: the held search goal starts to move once the robot is this close.
SEARCH_REACH_M = 1.0

__all__ = ["COMMON_PARAMS", "ControlOutput", "FollowingPlanner", "Perception", "avoid_people", "omni_to_diff"]

COMMON_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec(
        name="goal_variant",
        type="str",
        default="paper",
        choices=("paper", "released"),
        help="following pose: paper = theta-based back/side pose; released = robot->target line for back, "
        "nearest side (released getRobotGoal)",
        released="released",
    ),
    ParamSpec(
        name="heading_source",
        type="str",
        default="measured",
        choices=("measured", "filtered"),
        help="target heading from the observed velocity (released) or the CVKF-filtered one; held < 0.01 m/s",
    ),
    ParamSpec(
        name="people_margin_m",
        type="float",
        default=0.2,
        low=0.0,
        high=2.0,
        help="m; scan points within r + margin of the target or a visible human are removed "
        "(released target mask r + 0.2, rda_planner_diff.py)",
    ),
    ParamSpec(
        name="search_lookahead_s",
        type="float",
        default=2.0,
        low=0.0,
        high=10.0,
        help="s; search aims at the CVKF prediction this long after the last sighting (released 2.0)",
    ),
    ParamSpec(
        name="search_back_offset_m",
        type="float",
        default=0.2,
        low=0.0,
        high=5.0,
        help="m; search goal this far behind the predicted target (released 0.2, *_planner_diff.py)",
    ),
    ParamSpec(
        name="search_goal_motion",
        type="str",
        default="moving",
        choices=("fixed", "moving"),
        help="search goal: fixed = the CVKF prediction search_lookahead_s after the last sighting, held until "
        "the target is seen again (released *_planner_diff.py); moving = held until the robot gets within 1 m "
        "of it, then it walks on at the predicted velocity (ours: the search goes on the target's way instead "
        "of waiting at a stale point)",
        released="fixed",
    ),
    ParamSpec(
        name="track_drop_s",
        type="float",
        default=1.0,
        low=0.0,
        high=60.0,
        help="s; human tracks unseen this long are dropped (ours; the released CVKF never dropped: released = 60 s, "
        "longer than any episode's loss)",
        released=60.0,
    ),
    ParamSpec(
        name="side_hysteresis_m",
        type="float",
        default=0.5,
        low=0.0,
        high=5.0,
        help="m; adaptive side following switches when the other side is this much closer "
        "(Hu et al. 2013, Sekiguchi et al. 2021)",
    ),
    ParamSpec(
        name="avoid_target",
        type="bool",
        default=True,
        help="treat the visible target as a person to avoid (SFM repulsion, DWA obstacle disk) and detour "
        "round it to a pose on its far side (ours); false = released: its points removed, nothing added",
        released=False,
    ),
    ParamSpec(
        name="target_margin_m",
        type="float",
        default=0.2,
        low=0.0,
        high=2.0,
        help="m; with avoid_target, clearance kept from the target beyond robot circumradius + its radius "
        "(DWAs' target inflation, detour radius); <= 1 m following distance - 0.745 m keeps every pose reachable",
    ),
    ParamSpec(
        name="give_way_horizon_s",
        type="float",
        default=1.5,
        low=0.0,
        high=10.0,
        help="s; with avoid_target, give way (back away / sidestep, reversing allowed) when the target's "
        "straight-line path passes within the detour radius of the robot this soon (ours); 0 = off (released)",
        released=0.0,
    ),
    ParamSpec(
        name="detour_clearance_m",
        type="float",
        default=0.0,
        low=0.0,
        high=2.0,
        help="m; with avoid_target, the detour round the target takes the other side when an obstacle point is "
        "within this of its via point or of the way there and the other side is clear (ours, an option; the robot "
        "circumradius + 0.3 m = 0.745 m is the following pose's clearance); 0 = the robot's side, obstacles unseen",
        keyed_at_default=False,  # added after stored rows, which ran 0
    ),
    ParamSpec(
        name="give_way_turn_rate",
        type="bool",
        default=True,
        help="the give-way check also predicts the target along a constant-turn-rate arc (its heading change "
        "over the last step, at most 1.5 rad/s): a target curving toward the robot (ours); false = straight line",
    ),
)

CLUSTER_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec(
        name="dbscan_eps_m",
        type="float",
        default=0.5,
        low=0.01,
        high=10.0,
        help="m; DBSCAN eps of scan clustering (released SFM and MPC w/ DS 0.5, MPC 2.0; *_planner_diff.py)",
    ),
    ParamSpec(
        name="dbscan_min_samples",
        type="int",
        default=3,
        low=1,
        high=100,
        help="DBSCAN min_samples, point itself included (released SFM and MPC w/ DS 3, MPC 6; *_planner_diff.py)",
    ),
    ParamSpec(
        name="dbscan_backend",
        type="str",
        default="kdtree",
        choices=("kdtree", "sklearn"),
        help="exact cKDTree DBSCAN (fast) or scikit-learn's (the released one); identical clusters",
    ),
    ParamSpec(
        name="split_clusters",
        type="bool",
        default=True,
        help="split a cluster whose rectangle swallows free space (the robot, or scan beams passing through it: "
        "an L-shaped wall corner, a U-shaped room) at its corners until every rectangle is clear (ours); "
        "false = one minimum-area rectangle per DBSCAN cluster (released scan_box)",
        released=False,
    ),
)


@dataclass(slots=True)
class Perception:
    """What the shared modules made of one observation (world frame, SI units).

    ``mode``: ``follow`` (target visible), ``search`` (not visible, predicted), ``idle``
    (never seen). ``goal``: the following or search pose (``None`` when idle).
    ``points``: scan points without the target's and humans' points. ``obstacles``:
    clustered rectangles (only for planners with ``uses_clusters``).
    ``target_prediction``: the target's CVKF rollout from its last sighting
    (``horizon_steps``), ``None`` before the first sighting. ``human_prediction``: the
    visible humans' rollouts (only with ``uses_human_tracks``).
    ``avoid_target``: the visible target is to be avoided (``avoid_target`` parameter);
    ``target_radius``: its radius (m). ``waypoint``: the point the control law steers to
    now: the goal, or a via point beside the target when the straight way to the goal
    passes through it (:class:`~followbench_planners.common.following.TargetDetour`).
    """

    t_s: float
    robot: RobotState
    mode: str
    goal: FollowGoal | None
    target_visible: bool
    target_position: FloatArray | None
    target_velocity: FloatArray | None
    target_heading: float | None
    target_prediction: TrackPrediction | None
    humans: People
    points: FloatArray
    obstacles: Obstacles | None
    human_prediction: TrackPrediction | None = None
    avoid_target: bool = False
    target_radius: float = 0.3
    waypoint: FloatArray | None = None
    give_way: bool = False
    target_closing: bool = False


def avoid_people(per: Perception) -> tuple[FloatArray, FloatArray]:
    """Centres (N, 2) and radii (N,) of the people to avoid: the visible humans and, with
    ``per.avoid_target``, the target (last row)."""
    pos = np.asarray(per.humans.positions, float)
    rad = np.asarray(per.humans.radii, float)
    if per.avoid_target and per.target_position is not None:
        pos = np.concatenate([pos, per.target_position[None, :]])
        rad = np.concatenate([rad, [per.target_radius]])
    return pos, rad


@dataclass(slots=True)
class ControlOutput:
    """A control law's result: ``v`` (m/s), ``w`` (rad/s), the planned path (K, 2) and
    extra numbers for ``PlanDebug.info``."""

    v: float
    w: float
    path: FloatArray | None = None
    info: dict[str, float] | None = None


def omni_to_diff(
    theta: float,
    vx: float,
    vy: float,
    w_max: float,
    time_constant_s: float = 0.2,
    tolerance_rad: float = 0.01,
    min_speed_mps: float = 0.02,
    reverse: bool = False,
) -> tuple[float, float]:
    """Holonomic velocity (vx, vy) (m/s) -> differential-drive (v, w).

    A heading controller like the released ``irsim.util.omni_to_diff(theta, vel,
    w_max=2.0)``: turn toward the velocity direction with ``w = dtheta / time_constant``
    clipped to ``w_max``, and drive at the projected speed ``|u| cos(dtheta)`` (never
    backwards). Below ``min_speed_mps`` the robot stops.

    ``reverse``: when the velocity points backwards (|dtheta| > 90 deg), align the robot's
    *rear* with it instead (dtheta measured from theta + pi) and drive backwards at
    ``-|u| cos(dtheta)``: a bidirectional heading controller, which never turns by more than
    90 deg before it moves.
    """
    speed = math.hypot(vx, vy)
    if speed <= min_speed_mps:
        return 0.0, 0.0
    d = (math.atan2(vy, vx) - theta + math.pi) % (2.0 * math.pi) - math.pi
    sign = 1.0
    if reverse and abs(d) > 0.5 * math.pi:
        d = (d + 2.0 * math.pi) % (2.0 * math.pi) - math.pi
        sign = -1.0
    w = 0.0 if abs(d) < tolerance_rad else max(-w_max, min(w_max, d / time_constant_s))
    return sign * max(0.0, speed * math.cos(d)), w


class FollowingPlanner:
    """Base class of the built-in planners. Subclasses set ``name``, ``version``,
    ``summary``, ``params`` (``COMMON_PARAMS`` + their own) and implement
    :meth:`control`."""

    name: ClassVar[str] = "following"
    version: ClassVar[int] = 1
    summary: ClassVar[str] = ""
    params: ClassVar[tuple[ParamSpec, ...]] = COMMON_PARAMS
    #: Whether the planner needs DBSCAN rectangles (else only the filtered points).
    uses_clusters: ClassVar[bool] = False
    #: Whether the visible humans are tracked (BatchedCVKF) and predicted.
    uses_human_tracks: ClassVar[bool] = False
    #: Rollout length of the target prediction (released CVKF: 20 x 0.1 s).
    horizon_steps: ClassVar[int] = 20

    def __init__(self, **kwargs: Any) -> None:
        self.p: dict[str, Any] = resolve_params(type(self).params, kwargs, owner=type(self).name)
        self.context: PlannerContext | None = None
        self.rng: np.random.Generator | None = None

    # ------------------------------------------------------------------ lifecycle

    def reset(self, context: PlannerContext, rng: np.random.Generator) -> None:
        p = self.p
        self.context = context
        self.rng = rng
        kf = KFParams(dt_s=context.dt_s, drop_after_s=p["track_drop_s"])
        self.target_track = TargetTracker(kf)
        self.human_tracks = BatchedCVKF(kf)
        self.heading = TargetHeading()
        self.selector = FollowGoalSelector(
            context.follow,
            variant=p["goal_variant"],
            clearance_m=context.robot.circumradius_m + 0.3,
            hysteresis_m=p["side_hysteresis_m"],
        )
        self.searcher = TargetSearch(p["search_lookahead_s"], p["search_back_offset_m"], variant=p["goal_variant"])
        if self.uses_clusters:
            self.extractor: ObstacleExtractor | None = ObstacleExtractor(
                p["dbscan_eps_m"],
                p["dbscan_min_samples"],
                p["people_margin_m"],
                backend=p["dbscan_backend"],
                split=p["split_clusters"],
            )
        else:
            self.extractor = None
        self._search_cache: tuple[float, FollowGoal] | None = None
        self._search_reached_s: float | None = None
        self.detour = TargetDetour(
            give_way_horizon_s=p["give_way_horizon_s"],
            turn_rate=p["give_way_turn_rate"],
            step_s=context.dt_s,
            clearance_m=p["detour_clearance_m"],
        )
        self.on_reset()

    def on_reset(self) -> None:
        """Hook for subclasses (called at the end of :meth:`reset`)."""

    # ------------------------------------------------------------------ perception

    def perceive(self, obs: Observation) -> Perception:
        """Run the shared modules on ``obs``."""
        if self.context is None:
            raise RuntimeError(f"{type(self).__name__}.plan() called before reset()")
        robot = obs.robot
        rpos = np.array([robot.x, robot.y])
        t = obs.t_s
        if self.selector.config != obs.follow:
            self.selector.reset(obs.follow)
        self.target_track.update(t, obs.target)
        if self.uses_human_tracks:
            h = obs.humans
            self.human_tracks.update(t, h.ids, h.positions, h.velocities)
        pts = remove_people_points(
            scan_points_world(obs.scan, robot), obs.target, obs.humans, self.p["people_margin_m"]
        )
        obstacles = self.extractor.cluster(pts, origin=rpos) if self.extractor is not None else None
        pred = self.target_track.predict(max(self.horizon_steps, self.searcher.horizon_steps(obs.dt_s)))
        tgt = obs.target
        tpos: FloatArray | None
        tvel: FloatArray | None
        heading: float | None
        if tgt is not None:
            tpos = np.array([tgt.x, tgt.y])
            state = self.target_track.state
            tvel = np.array([tgt.vx, tgt.vy]) if self.p["heading_source"] == "measured" or state is None else state[2:]
            fallback = math.atan2(tgt.y - robot.y, tgt.x - robot.x)
            h_now = self.heading.update(tvel, fallback)
            heading = h_now
            follow_goal = self.selector.goal(tpos, h_now, rpos, points=pts, humans=obs.humans)
            goal: FollowGoal | None = follow_goal
            mode = "follow"
            self._search_cache = None
            avoid = bool(self.p["avoid_target"])
            waypoint = follow_goal.position
            give_way = closing = False
            if avoid:
                rho = self.context.robot.circumradius_m + tgt.radius + self.p["target_margin_m"]
                via = self.detour.waypoint(rpos, waypoint, tpos, tvel, rho, points=pts)
                if via is not None:
                    waypoint = via
                give_way, closing = self.detour.give_way, self.detour.closing
        elif pred is not None:
            tpos = pred.means[0, -1]
            tvel = pred.velocities[0]
            heading = self.heading.value
            # the released search goal is fixed after the last sighting: compute it once
            if self._search_cache is None or self._search_cache[0] != self.target_track.last_seen_s:
                sg = self.searcher.goal(pred, rpos, heading if heading is not None else 0.0)
                self._search_cache = (float(self.target_track.last_seen_s or 0.0), sg.goal)
                self._search_reached_s = None
            goal = self._search_cache[1]
            if self.p["search_goal_motion"] == "moving":
                # held until the robot gets there; then, the target still unseen, it walks on at the
                # predicted velocity from where it was (the prediction is all there is to go on)
                if self._search_reached_s is None and math.hypot(goal.x - robot.x, goal.y - robot.y) <= SEARCH_REACH_M:
                    self._search_reached_s = t
                if self._search_reached_s is not None:
                    age = t - self._search_reached_s
                    v = pred.velocities[0]
                    goal = FollowGoal(goal.x + float(v[0]) * age, goal.y + float(v[1]) * age, goal.theta)
            mode = "search"
            # lost: the target's own scan points (if any) are not removed, so they are obstacles
            avoid, waypoint, give_way, closing = False, goal.position, False, False
            self.detour.reset()
        else:
            tpos = tvel = None
            heading = None
            goal = None
            mode = "idle"
            avoid, waypoint, give_way, closing = False, None, False, False
        hp = (
            self.human_tracks.predict(self.horizon_steps, ids=obs.humans.ids, t_s=t) if self.uses_human_tracks else None
        )
        return Perception(
            t_s=t,
            robot=robot,
            mode=mode,
            goal=goal,
            target_visible=tgt is not None,
            target_position=tpos,
            target_velocity=tvel,
            target_heading=heading,
            target_prediction=pred,
            humans=obs.humans,
            points=pts,
            obstacles=obstacles,
            human_prediction=hp,
            avoid_target=avoid,
            target_radius=float(tgt.radius) if tgt is not None else 0.3,
            waypoint=waypoint,
            give_way=give_way,
            target_closing=closing,
        )

    # ------------------------------------------------------------------ control

    def control(self, obs: Observation, per: Perception) -> ControlOutput:
        """The control law. ``per.goal`` is never ``None`` here (idle is handled)."""
        raise NotImplementedError

    def idle(self, obs: Observation, per: Perception) -> ControlOutput:
        """Before the target was ever seen: stand still (the 360 deg LiDAR needs no turn)."""
        return ControlOutput(0.0, 0.0)

    def plan(self, obs: Observation) -> Command:
        per = self.perceive(obs)
        out = self.idle(obs, per) if per.goal is None else self.control(obs, per)
        assert self.context is not None
        rs = self.context.robot
        v = out.v if math.isfinite(out.v) else 0.0
        w = out.w if math.isfinite(out.w) else 0.0
        v = min(max(v, rs.v_min_mps), rs.v_max_mps)
        w = min(max(w, -rs.w_max_radps), rs.w_max_radps)
        info = dict(out.info or {})
        info["nis"] = self.target_track.nis
        polys = tuple(per.obstacles.polygons) if per.obstacles is not None else ()
        goal = (per.goal.x, per.goal.y) if per.goal is not None else None
        return Command(
            v=float(v),
            w=float(w),
            debug=PlanDebug(
                mode="search" if per.mode != "follow" else "follow",
                path=out.path,
                goal=goal,
                obstacles=polys,
                info=info,
            ),
        )
