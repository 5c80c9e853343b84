"""BSO-HFC (paper Alg. bsohfc; Lyu & Wu 2025): Hybrid A* + B-spline optimisation + an MPC
tracker, with an incremental-PID time allocation.

Per step (robot frame, rebuilt every step; released MedlarTea/follow-bench
``socialRPF/BSO_HFC_planner/bso_hfc_planner.py`` and
``socialRPF/example/robot_person_following/bso_hfc_planner_diff.py``):

1. **Mode** (lost / search state machine): ``track`` while the target is visible; when it is
   lost, ``lost`` for ``lost_confirm_steps`` (3) steps, then ``search``; when it is seen again
   after a search, ``reacquire`` for ``reacquire_confirm_steps`` (2) steps (planned like
   ``track``), then ``track``. The PID and the tracker are reset on entering and on leaving
   the search (released).
2. **Planning target** p^G: back following: the target itself (the paper's
   ``p^G_t = p^T_t``: the robot approaches along its own path and the PID stops it at the
   following distance); side following: a virtual target ``d`` ahead of the side pose, so that
   side following is back following of the virtual target (released); front following (ours)
   likewise, ``d`` ahead of the front pose. Search: the shared search goal (CVKF prediction).
   **Guidance path**: the (virtual) target's visible history, from the robot's projection onto
   it (which only moves forward) to p^G (released ``GuidanceBuilder``); search: last sighting
   -> search goal.
3. **Hold**: target visible, slower than ``hold_speed_mps`` (0.05) and the robot within
   ``hold_distance_m`` (0.15) of its following distance (back) or of its side pose: stand
   still (released).
4. **Local map** (:mod:`followbench_planners.common.occupancy`): the scan with the target's
   points cleared (radius + 0.1 m, back following) and the distance transform.
5. **Front-end goal**: p^G, or where the robot -> p^G ray leaves the window (shrunk by the
   robot radius); then walked back along the ray to the first point with clearance >= the
   robot's circumradius. **Hybrid A*** from the robot to it (:mod:`.hybrid_astar`), or the
   released straight fallback.
6. **Timing**: v_ref from the incremental PID on ``|robot - p^G| - d``; knot spacing
   ``dt = d_j / v_ref`` (:mod:`.timing`). **B-spline optimisation** (:mod:`.bspline`).
7. **MPC tracker** (:mod:`.tracker`): the command.

``PlanDebug.path`` is the optimised spline (world frame); ``info`` holds the front end's
expansions, the optimiser's iterations and the per-stage times (ms).
"""

from __future__ import annotations

import math
import time
from collections import deque
from typing import Any, ClassVar

import numpy as np

from followbench.errors import ParamError
from followbench.params import ParamSpec
from followbench.types import FloatArray, Observation
from followbench_planners.bso_hfc.bspline import SplineOptimizer, SplineParams
from followbench_planners.bso_hfc.hybrid_astar import HybridAStarParams, fallback_path, hybrid_astar
from followbench_planners.bso_hfc.timing import AdaptiveTiming, TimingParams
from followbench_planners.bso_hfc.tracker import MPCTracker, TrackerParams
from followbench_planners.common.base import COMMON_PARAMS, ControlOutput, FollowingPlanner, Perception
from followbench_planners.common.occupancy import OccupancyGrid, OccupancyMapper, OccupancyParams

__all__ = ["MODES", "BSOHFCPlanner"]

_T = "paper Tab. appendixHyperparams"
_Y = "released bso_hfc_params.yaml"
_D = "released bso_hfc_planner_diff.py"

#: ``info["bso_mode"]`` codes.
MODES = {"track": 0.0, "lost": 1.0, "search": 2.0, "reacquire": 3.0, "hold": 4.0, "idle": 5.0, "give_way": 6.0}
_ASTAR_STATUS = {
    "direct": 0.0,
    "found": 1.0,
    "start_blocked": 2.0,
    "goal_blocked": 3.0,
    "exhausted": 4.0,
    "budget": 5.0,
}


def _f(name: str, default: float, low: float, high: float, help: str, **kw: Any) -> ParamSpec:
    return ParamSpec(name=name, type="float", default=default, low=low, high=high, help=help, **kw)


def _i(name: str, default: int, low: int, high: int, help: str, **kw: Any) -> ParamSpec:
    return ParamSpec(name=name, type="int", default=default, low=low, high=high, help=help, **kw)


BSO_PARAMS: tuple[ParamSpec, ...] = (
    # ---- local map
    _f("map_resolution_m", 0.1, 0.02, 1.0, "m; local grid cell (released: ir-sim LiDAR grid map, 0.1)"),
    _f(
        "target_clear_margin_m",
        0.1,
        0.0,
        2.0,
        f"m; the target's scan points within its radius + this are cleared from the map ({_Y}: 0.1)",
    ),
    _f("occupancy_threshold", 0.65, 0.0, 1.0, f"cells with occupancy probability >= this are obstacles ({_Y}: 0.65)"),
    ParamSpec(
        name="unknown_is_occupied", type="bool", default=False, help=f"unobserved cells are obstacles ({_Y}: false)"
    ),
    ParamSpec(
        name="human_discs",
        type="bool",
        default=True,
        help="the visible humans' full discs are obstacles in the map (ours); false = released: only the "
        "scan returns on them",
        released=False,
    ),
    _f(
        "protected_radius_m",
        0.1,
        0.0,
        2.0,
        f"m; with avoid_target=false, side following marks a disc of this radius at the target ({_D}: 0.1)",
    ),
    # ---- modes
    _i("lost_confirm_steps", 3, 1, 100, f"steps without the target before the search starts ({_D}: 3)"),
    _i("reacquire_confirm_steps", 2, 1, 100, f"steps with the target before a search counts as over ({_D}: 2)"),
    ParamSpec(
        name="lost_action",
        type="str",
        default="predict",
        choices=("predict", "stop"),
        help="while a loss is being confirmed: keep planning to the target's CVKF-predicted position (ours); "
        "stop = released: zero command",
        released="stop",
    ),
    _f("hold_speed_mps", 0.05, 0.0, 5.0, f"m/s; a visible target slower than this may be held at ({_D}: 0.05)"),
    _f(
        "hold_distance_m",
        0.15,
        0.0,
        5.0,
        f"m; stand still when that close to the following distance / side pose ({_D}: 0.15)",
    ),
    _i("history_length", 256, 2, 10000, f"visible target positions kept for the guidance path ({_D}: 256)"),
    _i("heading_window", 5, 1, 100, f"side following: the history headings are over this many positions ({_D}: 5)"),
    # ---- adaptive timing
    _f("v_ref_mps", 1.2, 0.0, 10.0, f"m/s; nominal reference speed the PID corrects ({_Y}: 1.2)"),
    _f("v_ref_min_mps", 0.0, 0.0, 10.0, f"m/s; lowest reference speed ({_Y}: 0.0)"),
    _f("v_ref_max_mps", 1.8, 0.0, 10.0, f"m/s; highest reference speed ({_Y}: 1.8)"),
    _f("kp", 16.0, 0.0, 1000.0, f"PID proportional gain on the distance error, (m/s)/m ({_Y}: 16)"),
    _f("ki", 8.0, 0.0, 1000.0, f"PID integral gain ({_Y}: 8)"),
    _f("kd", 2.0, 0.0, 1000.0, f"PID derivative gain ({_Y}: 2)"),
    _f("d_j_min_m", 0.15, 0.001, 5.0, f"m; minimum control-point spacing d_j ({_T}: 0.15)"),
    ParamSpec(
        name="pid_anti_windup",
        type="bool",
        default=True,
        help="keep the PID's integral within the reference-speed range (ours); false = released: unbounded, it "
        "winds up while the speed is saturated (16 m/s after 2 s 1 m behind)",
        released=False,
    ),
    # ---- hybrid A*
    _f("astar_step_m", 0.2, 0.01, 2.0, f"m; motion primitive length ({_T}: 0.2)"),
    _f("astar_heading_res_deg", 15.0, 1.0, 90.0, f"deg; heading bin of the closed set ({_T}: 15)"),
    ParamSpec(
        name="astar_steering_rad",
        type="str",
        default="-0.45,-0.2,0,0.2,0.45",
        help=f"rad; comma-separated heading increments per step ({_Y}: -0.45, -0.2, 0, 0.2, 0.45)",
    ),
    _f("astar_goal_tolerance_m", 0.2, 0.0, 5.0, f"m; the search ends this close to the goal ({_Y}: 0.2)"),
    _i("astar_max_expansions", 900, 1, 1_000_000, f"most states expanded per plan ({_T}: 900)"),
    ParamSpec(
        name="astar_escape",
        type="bool",
        default=True,
        help="a robot already within its radius of an obstacle may move while it comes no closer (ours); "
        "false = released: no path and a one-point fallback, it stands still for good",
        released=False,
    ),
    ParamSpec(
        name="astar_heuristic",
        type="str",
        default="obstacle",
        choices=("obstacle", "euclidean"),
        help="cost-to-go: max of straight-line and obstacle-aware grid distance (ours, Dolgov et al. 2008); "
        "euclidean = released: 900 expansions do not get round a 2 m wall",
        released="euclidean",
    ),
    # ---- B-spline
    _i("spline_degree", 3, 2, 5, f"B-spline degree p ({_T}: 3, cubic)"),
    _i("n_ctrl", 10, 7, 40, f"control points ({_T}: 10)"),
    _i("n_samples", 40, 2, 1000, f"samples of the optimised spline ({_Y}: 40)"),
    _i("spline_max_iter", 60, 1, 1000, f"L-BFGS-B iterations at most ({_T}: 60)"),
    _f(
        "spline_ftol",
        2.220446049250313e-07,
        0.0,
        1.0,
        "L-BFGS-B stops when an iteration lowers the cost by less than this fraction (ours: the control points "
        "move < 0.1 mm more at p95); released = scipy's default 2.2e-9",
        released=2.220446049250313e-09,
    ),
    _f("d_thr_m", 4.0, 0.0, 20.0, f"m; collision threshold: inner control points closer than this pay ({_T}: 4.0)"),
    _f("w_c", 40.0, 0.0, 1e6, f"collision weight omega_c ({_T}: 40)"),
    _f("w_g", 1.5, 0.0, 1e6, f"guidance weight omega_g ({_T}: 1.5)"),
    _f("w_s", 20.0, 0.0, 1e6, f"smoothness (jerk) weight omega_s ({_T}: 20)"),
    _f("w_d", 0.02, 0.0, 1e6, f"dynamic-feasibility weight omega_d ({_T}: 0.02)"),
    _f("spline_v_max_mps", 2.0, 0.01, 10.0, f"m/s; spline speed limit v_max, at most the robot's ({_T}: 2.0)"),
    _f(
        "spline_a_max_mps2", 1.0, 0.01, 20.0, f"m/s^2; spline acceleration limit a_max, at most the robot's ({_T}: 1.0)"
    ),
    ParamSpec(
        name="spline_timing",
        type="str",
        default="clamped",
        choices=("clamped", "released"),
        help="clamped = the clamped knots' own derivatives and a Greville-placed seed (ours: constant speed "
        "d_j / dt); released = equal-arc seed and uniform differences (the end spans run 3x faster)",
        released="released",
    ),
    ParamSpec(
        name="spline_smoothness",
        type="str",
        default="timed",
        choices=("timed", "polygon"),
        help="jerk over dt^3, so w_s counts 1/dt^6 (released; the weights are tuned to it); polygon = the "
        "control polygon's third differences (Fast-Planner / EGO-Planner), clearance then dominates",
    ),
    ParamSpec(
        name="spline_accept",
        type="str",
        default="best",
        choices=("best", "success"),
        help="keep the optimised points whenever they lower the cost (ours); success = released: only when "
        "scipy reports success (not when the iterations run out)",
        released="success",
    ),
    ParamSpec(
        name="spline_collision_check",
        type="bool",
        default=True,
        help="keep the seed when the optimised curve comes within the robot radius of an obstacle where the "
        "seed's did not (ours); false = released: the smoothing can cut the A* detour through the obstacle",
        released=False,
    ),
    ParamSpec(
        name="time_reallocation",
        type="bool",
        default=True,
        help="stretch dt until the sampled spline respects v_max and a_max (ours, Fast-Planner); false = "
        "released: the soft w_d terms only",
        released=False,
    ),
    ParamSpec(
        name="skip_parked",
        type="bool",
        default=True,
        help="when v_ref is at its 1 mm/s floor the spline is parked (knot spacing d_j / 1 mm/s): track the "
        "seed without optimising it (ours; the command is the same standstill); false = released",
        released=False,
    ),
    # ---- MPC tracker
    _i("mpc_horizon", 20, 2, 200, f"tracker horizon, steps of dt ({_T}: 20)"),
    _i("mpc_max_iter", 60, 1, 100000, f"OSQP iterations at most ({_Y}: 60)"),
    ParamSpec(name="mpc_warm_start", type="bool", default=True, help=f"warm-start OSQP ({_Y}: true)"),
    ParamSpec(name="allow_reverse", type="bool", default=False, help=f"the tracker may command v < 0 ({_Y}: false)"),
    _f("q_pos", 20.0, 0.0, 1e6, f"tracker position weight ({_Y}: 20)"),
    _f("q_yaw", 12.0, 0.0, 1e6, f"tracker heading weight ({_Y}: 12)"),
    _f("q_v", 2.0, 0.0, 1e6, f"tracker speed weight ({_Y}: 2)"),
    _f("q_w", 2.0, 0.0, 1e6, f"tracker turn-rate weight ({_Y}: 2)"),
    _f("qf_pos", 28.0, 0.0, 1e6, f"terminal position weight ({_Y}: 28)"),
    _f("qf_yaw", 16.0, 0.0, 1e6, f"terminal heading weight ({_Y}: 16)"),
    _f("qf_v", 0.8, 0.0, 1e6, f"terminal speed weight ({_Y}: 0.8)"),
    _f("qf_w", 1.0, 0.0, 1e6, f"terminal turn-rate weight ({_Y}: 1.0)"),
    _f("r_acc_v", 0.14, 0.0, 1e6, f"linear-acceleration effort weight ({_Y}: 0.14)"),
    _f("r_acc_w", 0.12, 0.0, 1e6, f"angular-acceleration effort weight ({_Y}: 0.12)"),
    _f("rd_acc_v", 0.03, 0.0, 1e6, f"linear-acceleration change weight ({_Y}: 0.03)"),
    _f("rd_acc_w", 0.02, 0.0, 1e6, f"angular-acceleration change weight ({_Y}: 0.02)"),
    ParamSpec(
        name="mpc_velocity_constraints",
        type="bool",
        default=True,
        help="keep the predicted v, w within the robot's limits in the QP (ours); false = released: only the "
        "command is clipped",
        released=False,
    ),
    ParamSpec(
        name="mpc_linearisation",
        type="str",
        default="rollout",
        choices=("rollout", "reference"),
        help="linearise the tracker about the robot's predicted motion (ours); reference = released: about the "
        "reference, wrong where it heads away from the robot (a path behind it)",
        released="reference",
    ),
    ParamSpec(
        name="mpc_accept_max_iter",
        type="bool",
        default=True,
        help="use OSQP's iterate when it stops at mpc_max_iter (ours); false = released: fall back to the "
        "reference's accelerations",
        released=False,
    ),
)


def _steering(text: str, owner: str) -> tuple[float, ...]:
    try:
        out = tuple(float(s) for s in text.split(",") if s.strip())
    except ValueError:
        out = ()
    if not out or not all(math.isfinite(v) and abs(v) < math.pi for v in out):
        raise ParamError(
            f"{owner}: parameter 'astar_steering_rad' must be comma-separated numbers in (-pi, pi), got {text!r}"
        )
    return out


class BSOHFCPlanner(FollowingPlanner):
    """BSO-HFC: Hybrid A* + B-spline optimisation + an OSQP MPC tracker (paper Alg. bsohfc)."""

    name: ClassVar[str] = "bso-hfc"
    version: ClassVar[int] = 1
    summary: ClassVar[str] = "BSO-HFC: Hybrid A* + B-spline optimisation + OSQP MPC tracker (Lyu & Wu 2025)"
    params: ClassVar[tuple[ParamSpec, ...]] = (*COMMON_PARAMS, *BSO_PARAMS)

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        p = self.p
        self._steer = _steering(p["astar_steering_rad"], type(self).name)
        if p["v_ref_min_mps"] > p["v_ref_max_mps"]:
            raise ParamError(f"{type(self).name}: v_ref_min_mps must be <= v_ref_max_mps")
        if p["n_ctrl"] < 2 * p["spline_degree"] + 1:
            raise ParamError(f"{type(self).name}: n_ctrl must be >= 2 spline_degree + 1 (free inner points)")

    # ------------------------------------------------------------------ lifecycle

    def on_reset(self) -> None:
        p = self.p
        assert self.context is not None
        ctx = self.context
        rs = ctx.robot
        self.radius = rs.circumradius_m
        self.mapper = OccupancyMapper(
            OccupancyParams(
                resolution_m=p["map_resolution_m"],
                threshold=p["occupancy_threshold"],
                unknown_is_occupied=p["unknown_is_occupied"],
            ),
            range_max_m=ctx.lidar.range_max_m,
        )
        self.astar = HybridAStarParams(
            step_m=p["astar_step_m"],
            heading_resolution_rad=math.radians(p["astar_heading_res_deg"]),
            steering_rad=self._steer,
            goal_tolerance_m=p["astar_goal_tolerance_m"],
            max_expansions=p["astar_max_expansions"],
            clearance_m=self.radius,
            heuristic=p["astar_heuristic"],
            escape=p["astar_escape"],
        )
        v_hi = rs.v_max_mps
        self.spline = SplineOptimizer(
            SplineParams(
                degree=p["spline_degree"],
                n_ctrl=p["n_ctrl"],
                n_samples=p["n_samples"],
                max_iter=p["spline_max_iter"],
                ftol=p["spline_ftol"],
                d_thr_m=p["d_thr_m"],
                w_c=p["w_c"],
                w_g=p["w_g"],
                w_s=p["w_s"],
                w_d=p["w_d"],
                v_max_mps=min(p["spline_v_max_mps"], v_hi),
                a_max_mps2=min(p["spline_a_max_mps2"], rs.a_max_mps2),
                timing=p["spline_timing"],
                smoothness=p["spline_smoothness"],
                accept=p["spline_accept"],
                time_reallocation=p["time_reallocation"],
                collision_check=p["spline_collision_check"],
                clearance_m=self.radius,
            )
        )
        v_lo_ref = min(max(p["v_ref_min_mps"], 0.0), v_hi)
        v_hi_ref = min(max(p["v_ref_max_mps"], v_lo_ref), v_hi)
        self.timing = AdaptiveTiming(
            TimingParams(
                v_ref=min(max(p["v_ref_mps"], v_lo_ref), v_hi_ref),
                v_min=v_lo_ref,
                v_max=v_hi_ref,
                kp=p["kp"],
                ki=p["ki"],
                kd=p["kd"],
                d_j_min=p["d_j_min_m"],
                anti_windup=p["pid_anti_windup"],
            )
        )
        self.tracker = MPCTracker(
            TrackerParams(
                horizon=p["mpc_horizon"],
                dt_s=ctx.dt_s,
                max_iter=p["mpc_max_iter"],
                warm_start=p["mpc_warm_start"],
                allow_reverse=p["allow_reverse"],
                q_pos=p["q_pos"],
                q_yaw=p["q_yaw"],
                q_v=p["q_v"],
                q_w=p["q_w"],
                qf_pos=p["qf_pos"],
                qf_yaw=p["qf_yaw"],
                qf_v=p["qf_v"],
                qf_w=p["qf_w"],
                r_acc=(p["r_acc_v"], p["r_acc_w"]),
                rd_acc=(p["rd_acc_v"], p["rd_acc_w"]),
                v_min_mps=rs.v_min_mps,
                v_max_mps=v_hi,
                w_max_radps=rs.w_max_radps,
                a_max_mps2=max(0.2, rs.a_max_mps2),
                alpha_max_radps2=max(0.2, rs.alpha_max_radps2),
                velocity_constraints=p["mpc_velocity_constraints"],
                accept_max_iter=p["mpc_accept_max_iter"],
                linearisation=p["mpc_linearisation"],
            )
        )
        self.history: deque[tuple[float, float]] = deque(maxlen=p["history_length"])
        self.mode = "idle"
        self.lost_count = 0
        self.reacquire_count = 0
        self.anchor: FloatArray | None = None
        self.failures = 0
        self.give_way_sign = 0.0

    # ------------------------------------------------------------------ modes

    def _update_mode(self, visible: bool) -> str:
        """The released ``update_tracking_mode`` (track / lost / search / reacquire). A loss
        shorter than the confirmation goes straight back to ``track`` (the release passed
        through one ``reacquire`` step, planned the same way)."""
        p = self.p
        prev = self.mode
        if visible:
            self.lost_count = 0
            if prev in ("search", "reacquire"):
                self.reacquire_count += 1
                mode = "track" if self.reacquire_count >= p["reacquire_confirm_steps"] else "reacquire"
            else:
                self.reacquire_count = 0
                mode = "track"
        else:
            self.reacquire_count = 0
            self.lost_count += 1
            mode = "search" if self.lost_count >= p["lost_confirm_steps"] else "lost"
        if (prev != "search") != (mode != "search"):
            # entering or leaving the search: a fresh PID, tracker and guidance anchor (released)
            self.timing.reset()
            self.tracker.reset()
            self.anchor = None
        self.mode = mode
        return mode

    # ------------------------------------------------------------------ control

    def control(self, obs: Observation, per: Perception) -> ControlOutput:
        p = self.p
        assert self.context is not None
        d = obs.follow.distance_m
        visible = per.target_visible
        if visible:
            assert per.target_position is not None
            self.history.append((float(per.target_position[0]), float(per.target_position[1])))
        mode = self._update_mode(visible)
        rpos = np.array([obs.robot.x, obs.robot.y])
        tgt = obs.target
        clear = occupy = None
        hold = False
        if mode in ("track", "reacquire") and per.target_position is not None:
            goal_w, guide_w, desired = self._follow_target(obs, per)
            speed = math.hypot(tgt.vx, tgt.vy) if tgt is not None else 0.0
            dist = float(np.hypot(*(rpos - goal_w)))
            if obs.follow.mode == "back":
                hold = speed < p["hold_speed_mps"] and dist <= d + p["hold_distance_m"]
            else:
                hold = speed < p["hold_speed_mps"] and float(np.hypot(*(rpos - desired))) <= p["hold_distance_m"]
            rt = tgt.radius if tgt is not None else per.target_radius
            tpos = per.target_position[None, :]
            if p["avoid_target"]:
                occupy_c, occupy_r = [tpos], [np.array([rt])]
            elif obs.follow.mode == "back":
                clear = (tpos, np.array([rt + p["target_clear_margin_m"]]))
                occupy_c, occupy_r = [], []
            else:
                occupy_c, occupy_r = [tpos], [np.array([p["protected_radius_m"]])]
        elif mode == "lost":
            if p["lost_action"] == "stop" or per.target_prediction is None:
                return self._output(0.0, 0.0, "lost", None, {})
            goal_w, guide_w = self._predicted_target(obs, per)
            occupy_c, occupy_r = [], []
        else:  # search (the base's search goal)
            assert per.goal is not None
            goal_w = per.goal.position
            last = np.array(self.history[-1]) if self.history else rpos
            guide_w = np.vstack((last, goal_w))
            occupy_c, occupy_r = [], []
        if hold:
            return self._output(0.0, 0.0, "hold", None, {})
        if mode in ("track", "reacquire") and p["avoid_target"] and per.give_way:
            return self._give_way(obs, per, occupy_c, occupy_r)
        self.give_way_sign = 0.0
        if p["human_discs"] and len(obs.humans):
            occupy_c.append(np.asarray(obs.humans.positions, float))
            occupy_r.append(np.asarray(obs.humans.radii, float))
        if occupy_c:
            occupy = (np.vstack(occupy_c), np.concatenate(occupy_r))
        return self._plan(obs, mode, goal_w, guide_w, d, clear, occupy)

    def _give_way(
        self, obs: Observation, per: Perception, occupy_c: list[FloatArray], occupy_r: list[FloatArray]
    ) -> ControlOutput:
        """Get out of the target's way (ours; the release had no such mode): while the shared
        give-way test holds (the target, who does not yield, walks into the robot:
        :class:`~followbench_planners.common.following.TargetDetour`), drive straight along the
        robot's axis, forwards or backwards, whichever keeps farther from the target's
        predicted path (at its speed and turn rate) over the next 1.5 s at full speed, the
        choice kept while the two are within 0.1 m; the line is cut where it
        would come closer than the robot's radius to an obstacle (or than it is now). A
        differential drive cannot step sideways, and turning first costs the time it has not
        got."""
        assert self.context is not None and per.target_position is not None and per.target_velocity is not None
        robot = obs.robot
        t0 = time.perf_counter()
        if self.p["human_discs"] and len(obs.humans):
            occupy_c = [*occupy_c, np.asarray(obs.humans.positions, float)]
            occupy_r = [*occupy_r, np.asarray(obs.humans.radii, float)]
        occupy = (np.vstack(occupy_c), np.concatenate(occupy_r)) if occupy_c else None
        grid = self.mapper.build_from_scan(obs.scan, robot, occupy=occupy)
        vmax = self.context.robot.v_max_mps
        dt = obs.dt_s
        times = dt * np.arange(1, 16)
        tgt = self.detour.predict(per.target_position, per.target_velocity, times)
        tgt_l = grid.to_local(tgt)
        res = grid.resolution_m
        best: tuple[float, float, FloatArray] | None = None
        for sign in (1.0, -1.0):
            xs = sign * np.arange(0.0, vmax * times[-1] + 1e-9, res)
            line = np.column_stack((xs, np.zeros_like(xs)))
            clear = grid.clearance(line)
            ok = clear >= min(self.radius, float(clear[0]))
            stop = int(np.argmin(ok)) if not ok.all() else len(line)
            line = line[: max(stop, 1)]
            reach = float(abs(line[-1, 0]))
            x = sign * np.minimum(vmax * times, reach)
            score = float(np.hypot(tgt_l[:, 0] - x, tgt_l[:, 1]).min())
            if sign == self.give_way_sign:
                score += 0.1  # hysteresis: keep the direction chosen
            if best is None or score > best[0]:
                best = (score, sign, line)
        assert best is not None
        _, sign, line = best
        self.give_way_sign = sign
        if len(line) < 2:
            line = np.zeros((2, 2))
        seg = np.hypot(*np.diff(line, axis=0).T)
        tt = np.concatenate(([0.0], np.cumsum(seg) / vmax))
        if tt[-1] <= 0.0:
            tt = dt * np.arange(len(line))
        t1 = time.perf_counter()
        trk = self.tracker.track(line, np.zeros(len(line)), tt, robot.v, robot.w, reverse=sign < 0)
        t2 = time.perf_counter()
        if not trk.solved:
            self.failures += 1
        info = {
            "give_way_sign": sign,
            "mpc_iterations": float(trk.iterations),
            "mpc_solved": 1.0 if trk.solved else 0.0,
            "mpc_failures": float(self.failures),
            "map_ms": (t1 - t0) * 1e3,
            "mpc_ms": (t2 - t1) * 1e3,
        }
        return self._output(trk.v, trk.w, "give_way", grid.to_world(line), info)

    def _follow_target(self, obs: Observation, per: Perception) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(planning target, guidance path (world), desired pose) while the target is seen."""
        assert per.target_position is not None
        hist = np.array(self.history, float)
        tpos = per.target_position
        f = obs.follow
        d = f.distance_m
        if f.mode == "back":
            return tpos.copy(), hist, tpos.copy()
        # side / front: back-follow a virtual target d ahead of the desired pose (released for side)
        heads = self._smoothed_headings(hist, per.target_heading or 0.0)
        fwd = np.column_stack((np.cos(heads), np.sin(heads)))
        if f.mode == "side":
            side = per.goal.side if per.goal is not None and per.goal.side is not None else f.side
            sign = -1.0 if side == "right" else 1.0
            offset = sign * np.column_stack((-fwd[:, 1], fwd[:, 0])) * d
        else:
            offset = fwd * d
        desired = hist + offset
        virtual = desired + d * fwd
        return virtual[-1].copy(), virtual, desired[-1].copy()

    def _smoothed_headings(self, hist: FloatArray, fallback: float) -> FloatArray:
        """Heading of each history point: direction of its last ``heading_window`` displacements
        (released ``compute_smoothed_headings``), the fallback where they cancel."""
        w = max(int(self.p["heading_window"]), 1)
        n = hist.shape[0]
        start = np.maximum(np.arange(n) - w + 1, 0)
        disp = hist - hist[start]
        norm = np.hypot(disp[:, 0], disp[:, 1])
        heads = np.arctan2(disp[:, 1], disp[:, 0])
        ok = norm > 1e-6
        if not ok.all():
            # released: fall back to the last sample's heading
            heads = np.where(ok, heads, fallback)
        return heads

    def _predicted_target(self, obs: Observation, per: Perception) -> tuple[FloatArray, FloatArray]:
        """While a loss is confirmed (ours): the CVKF prediction of the target now, and the
        guidance history extended to it (side / front: its virtual target)."""
        pred = per.target_prediction
        assert pred is not None
        k = max(round((obs.t_s - pred.t0_s) / pred.dt_s), 1)
        now = pred.means[0, min(k, pred.means.shape[1]) - 1]
        hist = np.array(self.history, float) if self.history else now[None, :]
        hist = np.vstack((hist, now))
        if obs.follow.mode == "back":
            return now.copy(), hist
        v = pred.velocities[0]
        h = math.atan2(float(v[1]), float(v[0])) if math.hypot(*v) > 0.01 else (per.target_heading or 0.0)
        fwd = np.array([math.cos(h), math.sin(h)])
        d = obs.follow.distance_m
        if obs.follow.mode == "side":
            side = self.selector.side or obs.follow.side
            lat = np.array([-fwd[1], fwd[0]]) * (-1.0 if side == "right" else 1.0)
            virtual = now + d * lat + d * fwd
        else:
            virtual = now + 2.0 * d * fwd
        return virtual, np.vstack((hist + (virtual - now), virtual))

    # ------------------------------------------------------------------ the pipeline

    def _plan(
        self,
        obs: Observation,
        mode: str,
        goal_w: FloatArray,
        guide_w: FloatArray,
        desired_m: float,
        clear: tuple[FloatArray, FloatArray] | None,
        occupy: tuple[FloatArray, FloatArray] | None,
    ) -> ControlOutput:
        robot = obs.robot
        t0 = time.perf_counter()
        grid = self.mapper.build_from_scan(obs.scan, robot, clear=clear, occupy=occupy)
        t1 = time.perf_counter()
        goal_l = grid.to_local(goal_w[None, :])[0]
        fe_goal = self._frontend_goal(grid, goal_l)
        res = hybrid_astar(grid, (0.0, 0.0, 0.0), (float(fe_goal[0]), float(fe_goal[1])), self.astar)
        path = res.path if res.path is not None else fallback_path(grid, (fe_goal[0], fe_goal[1]), self.astar)
        t2 = time.perf_counter()
        sp = self.spline
        seed = sp.seed(path[:, :2])
        dist = float(math.hypot(robot.x - goal_w[0], robot.y - goal_w[1]))
        v_ref = self.timing.update(dist, desired_m, obs.dt_s)
        dt_knot = self.timing.knot_spacing(sp.spacing(seed), v_ref)
        guide = sp.guidance(self._guidance_local(grid, guide_w, goal_l))
        parked = v_ref <= 1e-3 and self.p["skip_parked"]
        spl = sp.evaluate(seed, dt_knot) if parked else sp.optimize(seed, guide, grid, dt_knot)
        t3 = time.perf_counter()
        trk = self.tracker.track(spl.samples, spl.headings, spl.times_s, robot.v, robot.w)
        t4 = time.perf_counter()
        if not trk.solved:
            self.failures += 1
        info = {
            "astar_expansions": float(res.expansions),
            "astar_status": _ASTAR_STATUS[res.status],
            "astar_found": 1.0 if res.path is not None else 0.0,
            "spline_iterations": float(spl.iterations),
            "spline_evaluations": float(spl.evaluations),
            "spline_cost": spl.cost,
            "spline_reallocation": spl.reallocation,
            "spline_parked": 1.0 if parked else 0.0,
            "spline_rejected": 1.0 if spl.rejected else 0.0,
            "v_ref": v_ref,
            "knot_dt_s": spl.dt_s,
            "mpc_iterations": float(trk.iterations),
            "mpc_solved": 1.0 if trk.solved else 0.0,
            "mpc_failures": float(self.failures),
            "map_ms": (t1 - t0) * 1e3,
            "astar_ms": (t2 - t1) * 1e3,
            "spline_ms": (t3 - t2) * 1e3,
            "mpc_ms": (t4 - t3) * 1e3,
        }
        return self._output(trk.v, trk.w, mode, grid.to_world(spl.samples), info)

    def _output(self, v: float, w: float, mode: str, path: FloatArray | None, info: dict[str, float]) -> ControlOutput:
        info["bso_mode"] = MODES[mode]
        return ControlOutput(v, w, path=path, info=info)

    def _frontend_goal(self, grid: OccupancyGrid, goal: FloatArray) -> FloatArray:
        """The released ``_compute_local_goal`` + clamp + ``_project_goal_to_free_space``."""
        hs = grid.half_size_m
        g = np.asarray(goal, float).copy()
        norm = float(np.hypot(*g))
        if norm > 1e-9 and (abs(g[0]) > hs or abs(g[1]) > hs):
            # where the ray leaves the window, pulled back by the robot radius
            scale = min(
                hs / abs(g[0]) if abs(g[0]) > 1e-9 else math.inf, hs / abs(g[1]) if abs(g[1]) > 1e-9 else math.inf
            )
            g = g * scale - max(self.radius, grid.resolution_m) * g / norm
        g = np.clip(g, -hs, hs)
        if grid.clearance(g[None, :])[0] >= self.radius:
            return g
        dist = float(np.hypot(*g))
        if dist <= 1e-9:
            return np.zeros(2)
        step = max(min(self.astar.step_m, grid.resolution_m), 1e-3)
        m = max(2, math.ceil(dist / step))
        alphas = np.linspace(1.0, 0.0, m + 1)[1:]
        cand = alphas[:, None] * g[None, :]
        ok = grid.clearance(cand) >= self.radius
        return cand[int(np.argmax(ok))] if ok.any() else np.zeros(2)

    def _guidance_local(self, grid: OccupancyGrid, path_w: FloatArray, goal_l: FloatArray) -> FloatArray:
        """The released ``GuidanceBuilder.build``: the part of ``path_w`` from the robot's
        projection on (monotone along the path) to its end, in the grid frame, inside the
        window, ending at the (window-clamped) planning target."""
        pts = np.asarray(path_w, float).reshape(-1, 2)
        robot = np.array(grid.pose[:2])
        if pts.shape[0] >= 2:
            lo = 0
            if self.anchor is not None:
                lo, _ = _project(pts, self.anchor, 0)
            idx, anchor = _project(pts, robot, lo)
            self.anchor = anchor
            pts = np.vstack((anchor[None, :], pts[idx + 1 :]))
        else:
            self.anchor = pts[0].copy() if pts.shape[0] else None
        loc = grid.to_local(pts)
        hs = grid.half_size_m
        loc = loc[(np.abs(loc) <= hs).all(axis=1)]
        end = np.clip(goal_l, -hs, hs)
        eps = 0.5 * grid.resolution_m
        if loc.shape[0] == 0:
            loc = end[None, :]
        elif float(np.hypot(*(loc[-1] - end))) > eps:
            loc = np.vstack((loc, end))
        else:
            loc[-1] = end
        if loc.shape[0] > 1:
            keep = np.ones(loc.shape[0], bool)
            keep[1:] = np.hypot(*np.diff(loc, axis=0).T) > eps
            loc = loc[keep]
        return loc


def _project(pts: FloatArray, q: FloatArray, lo: int) -> tuple[int, FloatArray]:
    """Index of the segment of ``pts`` (from segment ``lo`` on) nearest to ``q`` and the
    projection of ``q`` on it (first of equal ones)."""
    a = pts[lo:-1]
    b = pts[lo + 1 :]
    if a.shape[0] == 0:
        return lo, pts[-1].copy()
    ab = b - a
    ll = (ab * ab).sum(axis=1)
    t = np.where(ll > 1e-12, ((q - a) * ab).sum(axis=1) / np.where(ll > 1e-12, ll, 1.0), 0.0)
    proj = a + np.clip(t, 0.0, 1.0)[:, None] * ab
    d2 = ((proj - q) ** 2).sum(axis=1)
    i = int(np.argmin(d2))
    return lo + i, proj[i].copy()
