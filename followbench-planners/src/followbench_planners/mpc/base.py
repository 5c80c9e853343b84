"""What the three MPC planners share: the RDA solver's parameters, the obstacles handed to
it, the solve and its fall-back, and the planner introspection.

Obstacles (world frame) given to :class:`~followbench_planners.mpc.rda.RDASolver`:

* the scan's obstacle rectangles: by default the shared perception's (points on the target
  and on every visible human removed, then DBSCAN and minimum-area rectangles,
  :class:`~followbench_planners.common.perception.ObstacleExtractor`). ``released_clusters``
  restores the released ``scan_box`` (MedlarTea/follow-bench
  ``socialRPF/example/robot_person_following/rda_planner_diff.py``): DBSCAN of the *raw* scan
  (people included; MPC and MPC w/ Traj. eps 2.0 / min_samples 6, MPC w/ DS 0.5 / 3), minimum-
  area rectangles, the ones centred within r_target + 0.2 m of the target dropped. With eps
  2.0 people and walls merge into large boxes;
* the visible humans: disks of their radius moving at the constant velocity of their
  Kalman track over the horizon (``people_motion=cv``, ``people_shape=disk``); released:
  static axis-aligned 2r x 2r squares at their observed positions
  (``people_motion=static``, ``people_shape=square``, ``get_visible_humans``);
* the visible target (``avoid_target``, the shared option): a disk inflated by
  ``target_margin_m``, moving at its velocity and measured turn rate (``target_motion``); released:
  not an obstacle.

A rectangle that overlaps the robot's footprint at its current pose is dropped (a perception
artefact: a real one would already be a collision) and counted in ``info["dropped"]``; a
solver failure gives the zero command (``info["failures"]`` counts them, ``plan`` never
raises).
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any, ClassVar

import numpy as np

from followbench.params import ParamSpec
from followbench.types import Command, FloatArray, Observation, PlannerContext
from followbench_planners.common.base import CLUSTER_PARAMS, COMMON_PARAMS, ControlOutput, FollowingPlanner, Perception
from followbench_planners.common.perception import dbscan, min_area_rectangles, scan_points_world
from followbench_planners.mpc.geometry import box_polygon_distance, point_polygon_distance, to_body
from followbench_planners.mpc.rda import RDAConfig, RDAObstacles, RDAResult, RDASolver

__all__ = ["RDA_PARAMS", "RDAPlannerBase", "cluster_params", "detours", "rda_config"]

_RDA = "MedlarTea/follow-bench socialRPF/RDA_planner/rda_solver.py"
_SCRIPT = "socialRPF/example/robot_person_following/rda_planner_diff.py"
_TAB = "paper Tab. appendixHyperparams (MPC)"

#: Parameters of the RDA solver, shared by mpc, mpc-traj and mpc-ds (docs/planners-mpc.md).
RDA_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec(
        name="horizon",
        type="int",
        default=10,
        low=1,
        high=60,
        help=f"steps of dt; MPC horizon N_hor ({_TAB}: 10; released receding=10, {_SCRIPT})",
    ),
    ParamSpec(
        name="ws",
        type="float",
        default=10.0,
        low=0.0,
        high=1e4,
        help=f"weight of |s - s_ref|^2 (released ws=10, {_SCRIPT})",
    ),
    ParamSpec(
        name="wu",
        type="float",
        default=1.0,
        low=0.0,
        high=1e4,
        help=f"weight of (v - ref_speed)^2 (released wu=1, {_SCRIPT})",
    ),
    ParamSpec(
        name="ref_speed_mps",
        type="float",
        default=4.0,
        low=0.0,
        high=10.0,
        help=f"m/s; speed reference of the wu term (released mpc_opt.control(..., 4, ...), {_SCRIPT})",
    ),
    ParamSpec(
        name="slack_gain",
        type="float",
        default=10.0,
        low=0.0,
        high=1e4,
        help=f"reward per metre of safety distance d_t (released slack_gain=10, {_SCRIPT})",
    ),
    ParamSpec(
        name="ro1",
        type="float",
        default=200.0,
        low=1e-6,
        high=1e6,
        help=f"ADMM penalty of the distance term ({_RDA}: 200)",
    ),
    ParamSpec(
        name="ro2",
        type="float",
        default=1.0,
        low=1e-6,
        high=1e6,
        help=f"ADMM penalty of the alignment term ({_RDA}: 1)",
    ),
    ParamSpec(
        name="dual_step",
        type="str",
        default="certificate",
        choices=("certificate", "admm"),
        released="admm",
        help="dual step: the exact distance certificate per slot, alignment imposed exactly, robot support "
        f"linearised in the heading (ours); admm = RDA's penalised dual sub-problem with the alignment multiplier "
        f"xi ({_RDA}), solved exactly",
    ),
    ParamSpec(
        name="penetration_certificate",
        type="bool",
        default=True,
        released=False,
        help="where the nominal overlaps an obstacle, bound the distance by the signed-distance certificate "
        "(least-overlap axis), which points out of it (ours); released: the dual bound is 0 for every multiplier "
        "there and gives no way out",
    ),
    ParamSpec(
        name="dual_penalty",
        type="str",
        default="ro1",
        choices=("ro1", "one"),
        released="one",
        help=f"distance penalty inside the dual sub-problems: ro1 (a consistent ADMM, ours) or 1 ({_RDA} hard-codes 1)",
    ),
    ParamSpec(
        name="exact_penalty",
        type="float",
        default=1000.0,
        low=0.0,
        high=1e7,
        released=0.0,
        help="linear penalty per metre of distance violation on top of ro1's quadratic one (ours; released 0: "
        "ro1 alone lets a plan enter an obstacle when tracking pulls harder, docs/planners-mpc.md)",
    ),
    ParamSpec(
        name="min_sd_m",
        type="float",
        default=0.1,
        low=0.0,
        high=5.0,
        help=f"m; lower bound of the safety distance d_t ({_TAB}: 0.1; {_RDA} min_sd)",
    ),
    ParamSpec(
        name="max_sd_m",
        type="float",
        default=1.0,
        low=0.0,
        high=5.0,
        help=f"m; upper bound of the safety distance d_t ({_TAB}: 1.0; {_RDA} max_sd)",
    ),
    ParamSpec(
        name="max_iterations",
        type="int",
        default=4,
        low=1,
        high=100,
        help=f"ADMM iterations per call, K ({_TAB}: 4; released iter_num=4)",
    ),
    ParamSpec(
        name="tolerance",
        type="float",
        default=0.2,
        low=0.0,
        high=100.0,
        help=f"ADMM early stop: primal and dual residual below this, epsilon ({_TAB}: 0.2; {_RDA} iter_threshold)",
    ),
    ParamSpec(
        name="max_obstacles",
        type="int",
        default=5,
        low=0,
        high=50,
        help=f"obstacle slots, the nearest obstacles (released max_obs_num=5, {_SCRIPT})",
    ),
    ParamSpec(
        name="max_edges",
        type="int",
        default=4,
        low=4,
        high=16,
        help=f"edges per obstacle slot (released max_edge_num=4, {_SCRIPT})",
    ),
    ParamSpec(
        name="accelerated",
        type="bool",
        default=True,
        help=f"penalise only the distance violation (neg) in the ADMM, RDA's accelerated variant ({_RDA}: True)",
    ),
    ParamSpec(
        name="tie_first_control",
        type="bool",
        default=True,
        released=False,
        help="the first control is reachable from the executed velocity within one step (ours; the released "
        "solver bounds only the differences between planned controls)",
    ),
    ParamSpec(
        name="dynamics_model",
        type="str",
        default="exact",
        choices=("exact", "euler"),
        released="euler",
        help="prediction model: the exact unicycle arcs the simulator integrates (ours) or forward Euler "
        f"({_RDA} linear_diff_model)",
    ),
    ParamSpec(
        name="warm_start",
        type="str",
        default="matched",
        choices=("matched", "released"),
        released="released",
        help="warm start across calls: controls and multipliers shifted one step, multipliers follow their "
        "obstacle between slots, fresh slots start from the distance certificate (ours); released: slot m keeps "
        "slot m's multipliers, unshifted, fresh ones zero",
    ),
    ParamSpec(
        name="slot_padding",
        type="str",
        default="none",
        choices=("none", "repeat"),
        released="repeat",
        help="unused obstacle slots: inactive (ours) or filled with the last obstacle (released "
        "assign_obstacle_parameter)",
    ),
)


def cluster_params(
    eps_default: float, eps_released: float, min_default: int, min_released: int, script: str
) -> tuple[ParamSpec, ...]:
    """The obstacle-extraction parameters of one MPC planner (released values from ``script``)."""

    def rel(default: Any, released: Any) -> Any:
        from followbench.params import NOT_RELEASED

        return NOT_RELEASED if default == released else released

    shared = {spec.name: spec for spec in CLUSTER_PARAMS}
    return (
        shared["split_clusters"],
        ParamSpec(
            name="released_clusters",
            type="bool",
            default=False,
            released=True,
            help=f"cluster the raw scan, people included, and drop the boxes at the target (released scan_box, "
            f"{script}); false = the shared perception: people's points removed first (ours)",
        ),
        ParamSpec(
            name="dbscan_eps_m",
            type="float",
            default=eps_default,
            low=0.01,
            high=10.0,
            released=rel(eps_default, eps_released),
            help=f"m; DBSCAN eps of the scan clustering (ours {eps_default}; released {eps_released}, {script})",
        ),
        ParamSpec(
            name="dbscan_min_samples",
            type="int",
            default=min_default,
            low=1,
            high=100,
            released=rel(min_default, min_released),
            help=f"DBSCAN min_samples, the point itself included (ours {min_default}; released {min_released}, "
            f"{script})",
        ),
        shared["dbscan_backend"],
        ParamSpec(
            name="people_motion",
            type="str",
            default="cv",
            choices=("cv", "static"),
            released="static",
            help="visible humans (and the avoided target) move at their Kalman track's constant velocity over the "
            f"horizon (ours) or stand still (released: velocity 0, {script})",
        ),
        ParamSpec(
            name="target_motion",
            type="str",
            default="turning",
            choices=("turning", "predicted", "static"),
            help="with avoid_target: the target disk (inflated by target_margin_m) moves at its velocity and measured "
            "turn rate (turning, ours: a target that turns back on the robot), along its CVKF track (predicted), or "
            "stands still; released: the target is no obstacle (avoid_target=false)",
        ),
        ParamSpec(
            name="people_shape",
            type="str",
            default="disk",
            choices=("disk", "square"),
            released="square",
            help=f"visible humans as disks of their radius (ours) or axis-aligned 2r squares (released "
            f"get_visible_humans, {script})",
        ),
    )


def rda_config(p: dict[str, Any], context: PlannerContext) -> RDAConfig:
    """The solver configuration of a planner's resolved parameters."""
    return RDAConfig.from_robot(
        context.robot,
        dt_s=context.dt_s,
        horizon=int(p["horizon"]),
        ws=float(p["ws"]),
        wu=float(p["wu"]),
        ref_speed_mps=float(p.get("ref_speed_mps", 4.0)),
        slack_gain=float(p["slack_gain"]),
        ro1=float(p["ro1"]),
        ro2=float(p["ro2"]),
        exact_penalty=float(p["exact_penalty"]),
        min_sd_m=float(p["min_sd_m"]),
        max_sd_m=float(p["max_sd_m"]),
        max_iterations=int(p["max_iterations"]),
        tolerance=float(p["tolerance"]),
        max_obstacles=int(p["max_obstacles"]),
        max_edges=int(p["max_edges"]),
        accelerated=bool(p["accelerated"]),
        dual_step=p["dual_step"],
        penetration_certificate=bool(p["penetration_certificate"]),
        tie_first_control=bool(p["tie_first_control"]),
        dynamics=p["dynamics_model"],
        dual_penalty=p["dual_penalty"],
        warm_start=p["warm_start"],
        slot_padding=p["slot_padding"],
    )


class RDAPlannerBase(FollowingPlanner):
    """A :class:`FollowingPlanner` whose control law is the RDA MPC. Subclasses provide the
    reference (:meth:`reference`); this class builds the obstacles, solves, falls back to the
    zero command on a failure and fills ``PlanDebug``."""

    uses_clusters: ClassVar[bool] = True
    uses_human_tracks: ClassVar[bool] = True
    #: the released target mask of scan_box: boxes centred within r_target + this are dropped
    released_target_mask_m: ClassVar[float] = 0.2

    def on_reset(self) -> None:
        assert self.context is not None
        self.solver = RDASolver(rda_config(self.p, self.context))
        self.failures = 0
        self.solves = 0
        self._mode: str | None = None
        self._last: RDAResult | None = None

    # ------------------------------------------------------------------ obstacles

    def scan_rectangles(self, obs: Observation, per: Perception) -> FloatArray:
        """The scan's obstacle rectangles (K, 4, 2), counter-clockwise, world frame."""
        if not self.p["released_clusters"]:
            assert per.obstacles is not None
            return np.asarray(per.obstacles.polygons, float)
        # released scan_box: the raw scan (people included), DBSCAN, rectangles, target boxes dropped
        pts = scan_points_world(obs.scan, obs.robot)
        if pts.shape[0] < 4:  # released: fewer than 4 returns give no obstacle
            return np.zeros((0, 4, 2))
        labels = dbscan(pts, self.p["dbscan_eps_m"], self.p["dbscan_min_samples"], self.p["dbscan_backend"])
        rects = min_area_rectangles(pts, labels)
        if rects.shape[0] and obs.target is not None:
            centre = rects.mean(axis=1)
            far = np.hypot(centre[:, 0] - obs.target.x, centre[:, 1] - obs.target.y) > (
                obs.target.radius + self.released_target_mask_m
            )
            rects = rects[far]
        return rects

    def obstacles(self, obs: Observation, per: Perception) -> tuple[RDAObstacles, int]:
        """Everything the solver avoids, and how many rectangles were dropped for overlapping
        the robot's footprint now."""
        E = int(self.p["max_edges"])
        rects = self.scan_rectangles(obs, per)
        dropped = 0
        if rects.shape[0]:
            robot = obs.robot
            rpos = np.array([robot.x, robot.y])
            assert self.context is not None
            near = point_polygon_distance(rpos, rects) < self.context.robot.circumradius_m
            if near.any():
                pose = np.array([robot.x, robot.y, robot.theta])
                body = to_body(rects[near], np.broadcast_to(pose, (int(near.sum()), 3)))
                hit = box_polygon_distance(body, 0.5 * self.context.robot.length_m, 0.5 * self.context.robot.width_m)[0]
                bad = np.flatnonzero(near)[hit <= 0.0]
                if bad.size:
                    dropped = int(bad.size)
                    rects = np.delete(rects, bad, axis=0)
        parts = [RDAObstacles.from_polygons(rects, max_edges=E)] if rects.shape[0] else []
        cv = self.p["people_motion"] == "cv"
        h = per.humans
        if len(h):
            pos = np.asarray(h.positions, float)
            rad = np.asarray(h.radii, float)
            vel = np.zeros_like(pos)
            hp = per.human_prediction
            if cv and hp is not None and len(hp):
                # the track's filtered position and velocity (prediction k = 1 is one step ahead);
                # every visible human was just measured, so the prediction holds them in order
                if np.array_equal(hp.ids, h.ids):
                    vel = np.asarray(hp.velocities, float)
                    pos = hp.means[:, 0] - hp.dt_s * vel
                else:
                    row = {int(i): k for k, i in enumerate(hp.ids.tolist())}
                    for k, i in enumerate(h.ids.tolist()):
                        j = row.get(int(i))
                        if j is not None:
                            vel[k] = hp.velocities[j]
                            pos[k] = hp.means[j, 0] - hp.dt_s * hp.velocities[j]
            if self.p["people_shape"] == "square":
                sq = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])
                polys = pos[:, None, :] + rad[:, None, None] * sq[None]
                parts.append(RDAObstacles.from_polygons(polys, vel, max_edges=E))
            else:
                parts.append(RDAObstacles.from_disks(pos, rad, vel, max_edges=E))
        path = None
        if per.avoid_target and per.target_position is not None:
            # the target, inflated by target_margin_m (it does not yield)
            tv = np.zeros(2)
            motion = self.p["target_motion"]
            if motion != "static" and per.target_velocity is not None:
                tv = np.asarray(per.target_velocity, float)
                if motion == "turning":  # its velocity and turn rate (the shared give-way prediction)
                    assert self.context is not None
                    times = np.arange(1, int(self.p["horizon"]) + 1) * self.context.dt_s
                    path = self.detour.predict(np.zeros(2), tv, times)
                elif per.target_prediction is not None:  # the CVKF track
                    tv = np.asarray(per.target_prediction.velocities[0], float)
            radius = per.target_radius + self.p["target_margin_m"]
            assert self.context is not None
            rs = self.context.robot
            rel = to_body(per.target_position[None, None, :], np.array([[obs.robot.x, obs.robot.y, obs.robot.theta]]))
            gap = _point_box_distance(float(rel[0, 0, 0]), float(rel[0, 0, 1]), 0.5 * rs.length_m, 0.5 * rs.width_m)
            gap -= per.target_radius
            if gap < self.p["target_margin_m"] + 0.05:  # already inside the margin: shrink it to what is left
                radius = per.target_radius + max(0.0, gap - 0.05)
            parts.append(RDAObstacles.from_disks(per.target_position[None], radius, tv[None], max_edges=E))
        out = RDAObstacles.concat(*parts) if parts else RDAObstacles.empty(E)
        if path is not None:
            out = out.with_path(len(out) - 1, path)
        return out, dropped

    # ------------------------------------------------------------------ control

    def reference(self, obs: Observation, per: Perception) -> tuple[FloatArray, float | None]:
        """The reference for steps 0..T (T+1, 3) or one pose (3,), and the speed reference
        (None = ``ref_speed_mps``). Default (Alg. mpc): the goal pose repeated; while the way
        to it passes through the target, the via point beside it (facing along the way); while
        giving way to the target, the escape point with the present heading and a zero speed
        reference (ours: the shared give-way, docs/planners.md)."""
        assert per.goal is not None
        g = per.goal
        if detours(per):
            r = per.robot
            wp = per.waypoint
            assert wp is not None
            if per.give_way:
                # getting out of the target's way (it does not yield): keep the heading, no forward speed
                # reference, so that the robot backs or sidesteps to the escape point instead of turning round
                return np.array([wp[0], wp[1], r.theta]), 0.0
            return np.array([wp[0], wp[1], math.atan2(wp[1] - r.y, wp[0] - r.x)]), None
        return np.array([g.x, g.y, g.theta]), None

    def solve(self, obs: Observation, per: Perception, reference: FloatArray, ref_speed: float | None) -> ControlOutput:
        """Solve the MPC for ``reference``; the zero command on a failure."""
        robot = obs.robot
        obstacles, dropped = self.obstacles(obs, per)
        state = np.array([robot.x, robot.y, robot.theta])
        self.solves += 1
        try:
            res = self.solver.solve(state, reference, obstacles, velocity=(robot.v, robot.w), ref_speed=ref_speed)
        except (ValueError, FloatingPointError, np.linalg.LinAlgError):  # never out of plan()
            res = None
        info: dict[str, float] = {"dropped": float(dropped), "obstacles": float(len(obstacles))}
        if res is None or not res.ok:
            self.failures += 1
            self.solver.reset()
            info.update(
                failures=float(self.failures),
                status=float(-1 if res is None else (-2 if res.status == "infeasible_start" else -3)),
                iterations=0.0,
            )
            self._last = res
            return ControlOutput(0.0, 0.0, path=None, info=info)
        self._last = res
        v, w = res.first_control
        info.update(
            failures=float(self.failures),
            status=1.0 if res.status == "solved" else 0.0,
            iterations=float(res.iterations),
            primal_residual=res.primal_residual,
            dual_residual=res.dual_residual,
            min_safety_distance=float(res.safety_distances.min()),
            min_distance=float(res.distances.min()) if res.distances.size else math.inf,
            solve_ms=1e3 * res.solve_time_s,
            slots=float(res.slots),
            qp_iterations=float(res.qp_iterations),
            ipm_problems=float(res.ipm_problems),
        )
        return ControlOutput(v, w, path=res.states[:, :2].copy(), info=info)

    def control(self, obs: Observation, per: Perception) -> ControlOutput:
        ref, speed = self.reference(obs, per)
        return self.solve(obs, per, ref, speed)

    def plan(self, obs: Observation) -> Command:
        self._mode = None
        cmd = super().plan(obs)
        if self._mode is not None and cmd.debug is not None:
            cmd = replace(cmd, debug=replace(cmd.debug, mode=self._mode))
        return cmd


# the shared parameter list of an MPC planner (its cluster parameters come after)
BASE_PARAMS = (*COMMON_PARAMS, *RDA_PARAMS)


def detours(per: Perception) -> bool:
    """The shared detour steers to a via point beside the target (the way to the following pose
    passes through it), not to the following pose."""
    w, g = per.waypoint, per.goal
    return w is not None and g is not None and (w[0] != g.x or w[1] != g.y)


def _point_box_distance(px: float, py: float, hx: float, hy: float) -> float:
    """Signed distance from the body-frame point (px, py) to the box [-hx, hx] x [-hy, hy]
    (minus the penetration depth inside): :func:`~followbench_planners.mpc.geometry.box_polygon_distance`
    for one point, in scalar arithmetic."""
    ax = min(max(px, -hx), hx) - px
    ay = min(max(py, -hy), hy) - py
    dist = math.sqrt(ax * ax + ay * ay)
    depth = min(px + hx, hx - px, py + hy, hy - py)
    if depth <= 0.0 and dist > 0.0:
        return dist
    return -max(depth, 0.0)
