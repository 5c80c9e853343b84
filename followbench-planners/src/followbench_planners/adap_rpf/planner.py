"""``adap-rpf``: the authors' Adap-RPF follower (adaptive following point + prediction-aware MPPI).

Released (MedlarTea/follow-bench, commit d8f17d3: ``socialRPF/Adap_RPF/adaptive_goal_generation.py``,
``socialRPF/Adap_RPF/mppi_local_control.py``, driver
``socialRPF/example/robot_person_following/adap_rpf_diff.py``), per step:

1. while fewer than 8 steps of history exist: the goal path is a straight line from the
   robot to the following pose (``getRobotGoal``; ``_generate_linear_fallback``, 11 points);
2. afterwards the target and the humans are predicted (constant velocity, 2.5 s), and every
   3 steps (or when the robot is more than 2.5 x the following distance from its goal) a new
   following point is chosen among 50 Sobol candidates (:mod:`.candidates`); the goal path
   is the target's predicted path shifted by (point - target);
3. MPPI (:mod:`.mppi`) tracks the goal path among the humans moving along their predictions;
4. the driver stops the robot (zero command) while the target stands (< 0.05 m/s) within
   1.5 m.

Here the target and humans come from the shared CV Kalman tracks (the tracks of the people in
view, dropped after 1 s unseen; the release kept every person ever seen, at a stale
extrapolation), the obstacles from the shared perception's scan points, and a lost target is
searched for with the shared search (``search=released`` keeps tracking the goal path of the
last sighting, as the release does). Every deliberate difference from the release has a
``released`` value: ``compat=released`` restores them all (docs/planners-adap-rpf.md,
docs/fidelity.md).
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

import numpy as np
import torch

from followbench.params import ParamSpec
from followbench.types import FloatArray, Observation
from followbench_planners.adap_rpf.candidates import (
    CandidateScores,
    SobolStream,
    free_ranges,
    linked_segments,
    obstacle_ranges,
    score_candidates,
    zone_points,
)
from followbench_planners.adap_rpf.mppi import BatchedMPPI, MPPIConfig, MPPIProblem, MPPIResult
from followbench_planners.common.base import COMMON_PARAMS, ControlOutput, FollowingPlanner, Perception
from followbench_planners.common.following import FollowGoal

__all__ = ["AdapRPFPlanner"]

_M = "released socialRPF/Adap_RPF/mppi_local_control.py"
_G = "released socialRPF/Adap_RPF/adaptive_goal_generation.py"
_D = "released socialRPF/example/robot_person_following/adap_rpf_diff.py"

#: ``PlanDebug.info`` phase codes.
PHASE_FALLBACK, PHASE_ADAPTIVE, PHASE_SEARCH, PHASE_STOPPED, PHASE_GIVE_WAY = 0.0, 1.0, 2.0, 3.0, 4.0


def _p(name: str, type_: Any, default: Any, help: str, **kw: Any) -> ParamSpec:
    return ParamSpec(name=name, type=type_, default=default, help=help, **kw)


ADAP_PARAMS: tuple[ParamSpec, ...] = (
    # ---------------------------------------------------------------- MPPI
    _p("samples", "int", 500, f"MPPI rollouts K ({_M}: mppi_settings samples 500)", low=1, high=20000),
    _p(
        "horizon_steps",
        "int",
        20,
        f"MPPI horizon and prediction length in steps of dt ({_M}: prediction_horizon 2.0 s / 0.1 s = 20; "
        "the released driver passes the predictor's 2.5 s = 25)",
        low=1,
        high=100,
        released=25,
    ),
    _p(
        "noise_var_v",
        "float",
        2.0,
        f"(m/s)^2; variance of the speed noise ({_M}: noise_sigma diag 2.0)",
        low=1e-6,
        high=100.0,
    ),
    _p("noise_var_w", "float", 0.8, f"(rad/s)^2; variance of the turn-rate noise ({_M}: 0.8)", low=1e-6, high=100.0),
    _p(
        "v_max_mps",
        "float",
        2.0,
        f"m/s; MPPI speed bound ({_M}: v_pref 2.0), capped by the robot's",
        low=0.0,
        high=10.0,
    ),
    _p("v_min_mps", "float", 0.0, f"m/s; MPPI lowest speed ({_M}: u_min 0, no reversing)", low=-10.0, high=0.0),
    _p(
        "reverse",
        "str",
        "give_way",
        "when MPPI may reverse (down to the robot's v_min): give_way = while the shared give-way check fires or "
        "the robot is inside the target's clearance (ours: the target does not yield); never = released v >= 0; "
        "always",
        choices=("give_way", "never", "always"),
        released="never",
    ),
    _p("w_max_radps", "float", 0.5 * math.pi, f"rad/s; MPPI |w| bound ({_M}: pi/2)", low=0.0, high=20.0),
    _p(
        "lambda_base",
        "float",
        1.0,
        f"temperature lambda = base + per_human * N ({_M} create_mppi: 1.0)",
        low=1e-3,
        high=1e3,
    ),
    _p(
        "lambda_per_human", "float", 0.1, f"temperature increase per human in the cost ({_M}: 0.1)", low=0.0, high=100.0
    ),
    _p(
        "adaptive_lambda",
        "bool",
        True,
        "recompute lambda from the humans in the cost every call (ours); false = released: create_mppi runs once, "
        "before any prediction exists, so lambda stays lambda_base",
        released=False,
    ),
    _p(
        "safe_dist_m",
        "float",
        0.8,
        f"m; encroachment cost relu(safe^2 - d^2) below this distance ({_M} mppi_default_config 0.8; {_D} "
        "passes its --safe_dist 1.2)",
        low=0.0,
        high=10.0,
        released=1.2,
    ),
    _p(
        "w_goal",
        "float",
        0.5,
        f"goal-path cost weight ({_M} 0.5; {_D} --goal_cost 1.0)",
        low=0.0,
        high=1e3,
        released=1.0,
    ),
    _p(
        "w_obstacle",
        "float",
        1.5,
        f"encroachment cost weight ({_M} 1.5; {_D} --obstacle_cost 4.0)",
        low=0.0,
        high=1e3,
        released=4.0,
    ),
    _p(
        "w_control",
        "float",
        0.05,
        f"|u| cost weight ({_M} 0.05; {_D} --control_cost 0.1)",
        low=0.0,
        high=1e3,
        released=0.1,
    ),
    _p(
        "distance_measure",
        "str",
        "surface",
        "people's encroachment distance: surface = clearance between the robot's circumcircle and the person's "
        "disk (ours); centre = centre distance (released; with 0.8 m it starts 5 cm before contact)",
        choices=("surface", "centre"),
        released="centre",
    ),
    _p(
        "static_obstacles",
        "bool",
        True,
        "the scan's obstacle points enter the MPPI cost (ours); false = released: only the predicted humans do",
        released=False,
    ),
    _p(
        "collision_cost",
        "float",
        100.0,
        "cost per rollout step and contact (robot circumcircle on a person, the target or an obstacle point) "
        "(ours); 0 = released: no contact term",
        low=0.0,
        high=1e6,
        released=0.0,
    ),
    _p(
        "accel_limited_rollouts",
        "bool",
        True,
        "rollouts start at the executed velocity and reach each command within the robot's acceleration "
        "limits (ours); false = released: commands act at once",
        released=False,
    ),
    # ---------------------------------------------------------------- following point
    _p(
        "candidates",
        "int",
        50,
        f"candidate following points per selection ({_G}: n_sample_points 50)",
        low=1,
        high=4096,
    ),
    _p(
        "zone_inner_m",
        "float",
        0.8,
        f"m; inner radius of the candidate half annulus ({_G}: in_radius 0.8)",
        low=0.0,
        high=10.0,
    ),
    _p("zone_outer_m", "float", 3.0, f"m; outer radius ({_G}: out_radius 3.0)", low=0.1, high=20.0),
    _p(
        "scramble",
        "bool",
        True,
        "scrambled Sobol points, a fresh seeded set per selection (ours, scipy.stats.qmc); false = released: "
        "sobol_seq's fixed unscrambled points",
        released=False,
    ),
    _p(
        "zone_center",
        "str",
        "follow",
        "the half annulus faces the configured following bearing (follow, ours: back, left or right) or always "
        "the back (released generateSamplePoints_sobol)",
        choices=("follow", "back"),
        released="back",
    ),
    _p(
        "follow_distance_m",
        "float",
        0.0,
        f"m; candidates' desired distance to the target; 0 = the following distance of the episode (ours); "
        f"released desired_follow_distance 1.5 whatever the episode's ({_G})",
        low=0.0,
        high=10.0,
        released=1.5,
    ),
    _p(
        "w_target_distance",
        "float",
        10.0,
        f"weight of (|c - target| - d)^2 ({_G}: w_dist_to_target 10)",
        low=0.0,
        high=1e3,
    ),
    _p("w_visibility", "float", 10.0, f"weight of the occlusion cost ({_G}: w_observability 10)", low=0.0, high=1e3),
    _p("w_social", "float", 1.0, f"weight of the social cost ({_G}: w_to_person 1.0)", low=0.0, high=1e3),
    _p("w_travel", "float", 0.5, f"weight of |c - robot| ({_G}: w_travel_dist 0.5)", low=0.0, high=1e3),
    _p("w_stickiness", "float", 1.0, f"weight of |c - current goal| ({_G}: w_stickiness 1.0)", low=0.0, high=1e3),
    _p("social_max_dist_m", "float", 2.5, f"m; social cost range ({_G}: max_dist 2.5)", low=0.01, high=20.0),
    _p(
        "robot_avg_speed_mps",
        "float",
        1.0,
        f"m/s; arrival-time speed of the candidates ({_G}: 1.0)",
        low=0.01,
        high=10.0,
    ),
    _p(
        "visibility",
        "str",
        "rays",
        "occlusion model: rays = unblocked fraction of rays across the target's disk, people and obstacle edges "
        "as occluders (ours); iou = released bounding-box IoU in a 360-degree image, people only, depth ignored",
        choices=("rays", "iou"),
        released="iou",
    ),
    _p("visibility_rays", "int", 9, "rays across the target's disk in the rays model (ours)", low=1, high=64),
    _p(
        "candidate_clearance_m",
        "float",
        0.545,
        "m; a candidate needs this distance to every obstacle point (ours: circumradius 0.445 + 0.1); released "
        "0.05: only its own 0.1 m local-map cell is tested",
        low=0.0,
        high=5.0,
        released=0.05,
    ),
    _p(
        "reachability",
        "bool",
        True,
        "drop candidates outside the free space the LiDAR saw from the robot (behind or inside an obstacle) and, "
        "with avoid_target, those whose straight way passes through the target's clearance (ours); false = released",
        released=False,
    ),
    _p(
        "occluder_link_m",
        "float",
        0.5,
        "m; consecutive scan points closer than this form an obstacle edge (ours; the DBSCAN eps 0.5)",
        low=0.0,
        high=5.0,
    ),
    _p(
        "goal_update_interval",
        "int",
        3,
        f"steps between candidate selections ({_G}: goal_update_interval 3)",
        low=1,
        high=1000,
    ),
    _p(
        "goal_far_factor",
        "float",
        2.5,
        f"re-select when the robot is farther than this x the following distance from its goal ({_G}: 2.5)",
        low=0.0,
        high=100.0,
    ),
    _p(
        "history_steps",
        "int",
        8,
        f"steps after the first sighting that use the straight fallback path ({_G}: history_length 8)",
        low=0,
        high=1000,
    ),
    _p(
        "fallback_points",
        "int",
        11,
        f"points of the fallback path ({_G} _generate_linear_fallback: 10 steps)",
        low=2,
        high=100,
    ),
    _p(
        "stop_distance_m",
        "float",
        1.5,
        f"m; stop while the target stands within this distance ({_D}: 1.5)",
        low=0.0,
        high=10.0,
    ),
    _p("stop_speed_mps", "float", 0.05, f"m/s; the target stands below this speed ({_D}: 0.05)", low=0.0, high=5.0),
    _p(
        "search",
        "str",
        "shared",
        "lost target: shared = the shared search goal (ours); released = keep choosing points round the last "
        "sighting and tracking its predicted path",
        choices=("shared", "released"),
        released="released",
    ),
    _p(
        "predictor",
        "str",
        "cvkf",
        "people's and the target's predicted paths: cvkf = the shared constant-velocity Kalman tracks (ours; the "
        f"driver's -t cvkf); cv = the last observed position and velocity ({_D} default -t cv)",
        choices=("cvkf", "cv"),
        released="cv",
    ),
    _p(
        "target_motion",
        "str",
        "measured",
        "with avoid_target, the target disk in the MPPI contact term moves at its measured velocity and turn rate "
        "(measured, ours) or along its Kalman prediction (predicted)",
        choices=("measured", "predicted"),
    ),
    _p(
        "give_way_escape",
        "bool",
        True,
        "while the target walks at the robot (the shared give-way check), track the shared escape point (aside "
        "and back along its path) instead of the following point (ours; the target does not yield); false = released",
        released=False,
    ),
    _p(
        "torch_threads",
        "int",
        1,
        "torch intra-op threads set at reset (ours; the benchmark workers use 1); 0 = leave torch's setting",
        low=0,
        high=256,
    ),
)


class AdapRPFPlanner(FollowingPlanner):
    """Adap-RPF: Sobol candidate following points + prediction-aware MPPI (torch)."""

    name: ClassVar[str] = "adap-rpf"
    version: ClassVar[int] = 1
    summary: ClassVar[str] = "Adap-RPF: Sobol following-point candidates + prediction-aware MPPI (torch)"
    uses_clusters: ClassVar[bool] = False
    uses_human_tracks: ClassVar[bool] = True
    params: ClassVar[tuple[ParamSpec, ...]] = (*COMMON_PARAMS, *ADAP_PARAMS)

    def on_reset(self) -> None:
        assert self.context is not None and self.rng is not None
        p = self.p
        rs = self.context.robot
        if p["torch_threads"] > 0 and torch.get_num_threads() != p["torch_threads"]:
            torch.set_num_threads(int(p["torch_threads"]))
        self._gen = torch.Generator().manual_seed(int(self.rng.integers(0, 2**63 - 1)))
        self._H = int(p["horizon_steps"])
        v_hi = min(float(p["v_max_mps"]), rs.v_max_mps)
        v_lo = min(max(float(p["v_min_mps"]), rs.v_min_mps), v_hi)
        w_hi = min(float(p["w_max_radps"]), rs.w_max_radps)
        decel = rs.decel_max_mps2 if rs.decel_max_mps2 is not None else rs.a_max_mps2
        self.mppi_config = MPPIConfig(
            samples=int(p["samples"]),
            horizon=self._H,
            dt_s=self.context.dt_s,
            noise_var=(float(p["noise_var_v"]), float(p["noise_var_w"])),
            u_min=(v_lo, -w_hi),
            u_max=(v_hi, w_hi),
            # the rollouts' velocity steps: the slower of accelerating and braking, so a plan stays executable
            accel_max=(min(rs.a_max_mps2, decel), rs.alpha_max_radps2) if p["accel_limited_rollouts"] else None,
            robot_radius_m=rs.circumradius_m,
            safe_dist_m=float(p["safe_dist_m"]),
            w_goal=float(p["w_goal"]),
            w_obstacle=float(p["w_obstacle"]),
            w_control=float(p["w_control"]),
            surface_distance=p["distance_measure"] == "surface",
            static_obstacles=bool(p["static_obstacles"]),
            collision_cost=float(p["collision_cost"]),
            target_clearance_m=float(p["target_margin_m"]),
        )
        self.mppi = BatchedMPPI(self.mppi_config, self._gen)
        self._goal: FloatArray | None = None  # the chosen following point (x, y)
        self._goal_yaw = 0.0
        self._since_update = 0
        self._tracked_steps = 0
        self._last_target: FloatArray | None = None
        self._failures = 0
        self._scores: CandidateScores | None = None
        self._cv_target: tuple[FloatArray, FloatArray] | None = None
        self._sobol = SobolStream(int(p["candidates"]), self.rng, scramble=bool(p["scramble"]))

    # ------------------------------------------------------------------ following point

    def _zone_bearing(self, per: Perception, target: FloatArray, heading: float) -> float:
        if self.p["zone_center"] == "follow" and per.goal is not None and per.mode == "follow":
            gx, gy = per.goal.x - float(target[0]), per.goal.y - float(target[1])
            if math.hypot(gx, gy) > 1e-9:
                return math.atan2(gy, gx)
        if self.p["zone_center"] == "follow" and self.context is not None:
            return heading + self.context.follow.angle_rad
        return heading + math.pi

    def select_point(
        self,
        obs: Observation,
        per: Perception,
        target: FloatArray,
        target_pred: FloatArray,
        humans_pred: FloatArray,
        human_radii: FloatArray,
        segments: FloatArray,
    ) -> CandidateScores:
        """Draw and score the candidates round ``target``; update the chosen point."""
        assert self.context is not None
        p = self.p
        heading = per.target_heading if per.target_heading is not None else 0.0
        unit = self._sobol.draw()
        bearing = self._zone_bearing(per, target, heading)
        cands = zone_points(unit, target, bearing, p["zone_inner_m"], p["zone_outer_m"])
        d = float(p["follow_distance_m"]) or self.context.follow.distance_m
        robot = np.array([per.robot.x, per.robot.y])
        free = None
        if p["reachability"]:
            rng_ = obstacle_ranges(obs.scan, obs.robot, obs.target, obs.humans, float(p["people_margin_m"]))
            free = free_ranges(cands, obs.robot, np.asarray(obs.scan.angles, float), rng_)
        sc = score_candidates(
            cands,
            robot=robot,
            target_now=target,
            target_pred=target_pred,
            humans_pred=humans_pred,
            human_radii=human_radii,
            target_radius=per.target_radius,
            points=per.points,
            segments=segments,
            current_goal=self._goal,
            follow_distance=d,
            dt_s=self.context.dt_s,
            avg_speed=float(p["robot_avg_speed_mps"]),
            clearance_m=float(p["candidate_clearance_m"]),
            free_range=free,
            avoid_radius=self._target_radius_m(per) if p["reachability"] and per.avoid_target else 0.0,
            visibility=str(p["visibility"]),
            rays=int(p["visibility_rays"]),
            social_max_dist=float(p["social_max_dist_m"]),
            w_target_distance=float(p["w_target_distance"]),
            w_social=float(p["w_social"]),
            w_visibility=float(p["w_visibility"]),
            w_travel=float(p["w_travel"]),
            w_stickiness=float(p["w_stickiness"]),
        )
        if sc.best >= 0:
            g = sc.points[sc.best]
            k = int(min(sc.arrival_index[sc.best], target_pred.shape[0] - 1))
            tk = target_pred[k]
            self._goal = g.copy()
            self._goal_yaw = math.atan2(float(tk[1] - g[1]), float(tk[0] - g[0]))
        elif self._goal is None and per.goal is not None:
            # nothing feasible and no earlier choice: the shared following pose (the release holds position)
            self._goal = per.goal.position
            self._goal_yaw = per.goal.theta
        self._since_update = 0
        self._scores = sc
        return sc

    # ------------------------------------------------------------------ control

    def _predictions(self, obs: Observation, per: Perception) -> tuple[FloatArray, FloatArray, FloatArray | None]:
        """Humans' predicted positions (N, H, 2), their radii, and the target's (H, 2) or None."""
        H = self._H
        if self.p["predictor"] == "cv":
            # released -t cv: the last observed position walked on at the last observed velocity
            assert self.context is not None
            ts = (np.arange(H) + 1.0) * self.context.dt_s
            h = obs.humans
            humans = (
                np.asarray(h.positions, float)[:, None, :]
                + ts[None, :, None] * np.asarray(h.velocities, float)[:, None, :]
            )
            if obs.target is not None:
                self._cv_target = (np.array([obs.target.x, obs.target.y]), np.array([obs.target.vx, obs.target.vy]))
            target = None
            if self._cv_target is not None:
                p0, v0 = self._cv_target
                target = p0[None, :] + ts[:, None] * v0[None, :]
            return humans, np.asarray(h.radii, float), target
        hp = per.human_prediction
        if hp is not None and hp.means.shape[1] < H:
            hp = self.human_tracks.predict(H, ids=obs.humans.ids, t_s=obs.t_s)
        humans = hp.means[:, :H] if hp is not None else np.zeros((0, H, 2))
        radii = np.asarray(obs.humans.radii, float)
        if hp is not None and len(hp) != radii.shape[0]:
            radii = np.full(len(hp), 0.3)
        tp = per.target_prediction
        if tp is not None and tp.means.shape[1] < H:
            tp = self.target_track.predict(H)
        target = tp.means[0, :H] if tp is not None else None
        return humans, radii, target

    def control(self, obs: Observation, per: Perception) -> ControlOutput:
        assert per.goal is not None and self.context is not None
        p = self.p
        r = obs.robot
        rpos = np.array([r.x, r.y])
        info: dict[str, float] = {}
        tgt = obs.target
        if tgt is not None:
            self._last_target = np.array([tgt.x, tgt.y])
            if (
                math.hypot(tgt.vx, tgt.vy) < p["stop_speed_mps"]
                and math.hypot(tgt.x - r.x, tgt.y - r.y) < p["stop_distance_m"]
            ):
                # released driver: the target stands close by, so the robot stands still
                info["phase"] = PHASE_STOPPED
                return ControlOutput(0.0, 0.0, rpos[None, :].copy(), self._info(info, None))
        humans, radii, target_pred = self._predictions(obs, per)
        self._tracked_steps += 1
        goal_updated = 0.0
        searching = per.mode != "follow"
        if not searching and p["give_way_escape"] and per.give_way and per.waypoint is not None:
            # the target walks at the robot: get out of its way (the shared TargetDetour's escape point)
            phase = PHASE_GIVE_WAY
            goal_path = np.asarray(per.waypoint, float).reshape(1, 2)
            self._since_update = int(p["goal_update_interval"])  # choose afresh afterwards
        elif searching and (p["search"] == "shared" or self._last_target is None or target_pred is None):
            phase = PHASE_SEARCH
            goal_path = np.array([[per.goal.x, per.goal.y]])
            self._since_update = int(p["goal_update_interval"])  # choose afresh when it is seen again
        elif self._tracked_steps <= p["history_steps"] or target_pred is None:
            phase = PHASE_FALLBACK
            n = int(p["fallback_points"])
            a = np.linspace(0.0, 1.0, n)[:, None]
            goal_path = (1.0 - a) * rpos + a * per.goal.position
        else:
            phase = PHASE_SEARCH if searching else PHASE_ADAPTIVE
            tnow = per.target_position if not searching else self._last_target
            assert tnow is not None
            self._since_update += 1
            far = self._goal is not None and float(np.hypot(*(rpos - self._goal))) > p["goal_far_factor"] * (
                float(p["follow_distance_m"]) or self.context.follow.distance_m
            )
            if self._goal is None or self._since_update >= p["goal_update_interval"] or far:
                segs = linked_segments(per.points, float(p["occluder_link_m"]))
                self.select_point(obs, per, tnow, target_pred, humans, radii, segs)
                goal_updated = 1.0
            chosen = self._goal
            assert chosen is not None
            goal_path = target_pred + (chosen - tnow)
            per.goal = FollowGoal(float(chosen[0]), float(chosen[1]), self._goal_yaw)  # what PlanDebug.goal shows
        n_h = int(humans.shape[0])
        lam = float(p["lambda_base"]) + (float(p["lambda_per_human"]) * n_h if p["adaptive_lambda"] else 0.0)
        prob = MPPIProblem(
            v_min=self._reverse_limit(per),
            pose=(r.x, r.y, r.theta),
            velocity=(r.v, r.w),
            goal_path=goal_path,
            people=humans,
            people_radii=radii,
            target=self._target_motion(per, target_pred) if (per.avoid_target and not searching) else None,
            target_radius=per.target_radius,
            points=per.points,
            lambda_=lam,
        )
        res = self.mppi.solve(prob)
        info.update(phase=phase, goal_updated=goal_updated, n_humans=float(n_h), n_points=float(per.points.shape[0]))
        if not (math.isfinite(res.v) and math.isfinite(res.w) and math.isfinite(res.cost_min)):
            self._failures += 1
            self.mppi.reset()
            return ControlOutput(0.0, 0.0, rpos[None, :].copy(), self._info(info, None))
        return ControlOutput(res.v, res.w, res.path, self._info(info, res))

    def _target_motion(self, per: Perception, target_pred: FloatArray | None) -> FloatArray | None:
        """Where the target disk moves over the horizon (H, 2) for the contact term: at its measured
        velocity and turn rate (the shared TargetDetour's prediction; ``target_motion=measured``, ours:
        the Kalman velocity lags a target that starts walking at the robot) or along its Kalman
        prediction (``predicted``)."""
        if self.p["target_motion"] == "predicted" or per.target_position is None or per.target_velocity is None:
            return target_pred
        assert self.context is not None
        times = (np.arange(self._H) + 1.0) * self.context.dt_s
        return self.detour.predict(per.target_position, per.target_velocity, times)

    def _target_radius_m(self, per: Perception) -> float:
        """Clearance kept from the target's centre (m): robot circumradius + its radius + ``target_margin_m``."""
        assert self.context is not None
        return self.context.robot.circumradius_m + per.target_radius + float(self.p["target_margin_m"])

    def _reverse_limit(self, per: Perception) -> float | None:
        """The MPPI's lowest speed for this call when it may reverse, else ``None`` (its configured one)."""
        assert self.context is not None
        mode = self.p["reverse"]
        if mode == "never":
            return None
        v_rev = max(self.context.robot.v_min_mps, -float(self.p["v_max_mps"]))
        if mode == "always" or per.give_way:
            return v_rev
        if per.target_position is not None and per.avoid_target:
            rho = self._target_radius_m(per)
            d = math.hypot(per.target_position[0] - per.robot.x, per.target_position[1] - per.robot.y)
            if d < rho + 0.1:
                return v_rev
        return None

    def _info(self, info: dict[str, float], res: MPPIResult | None) -> dict[str, float]:
        info["mppi_failures"] = float(self._failures)
        if res is not None:
            info.update(
                mppi_cost_min=res.cost_min,
                mppi_cost_mean=res.cost_mean,
                mppi_cost_max=res.cost_max,
                mppi_cost_weighted=res.cost_weighted,
                mppi_ess=res.ess,
                mppi_collision_free=res.collision_free,
                mppi_lambda=res.lambda_,
            )
        sc = self._scores
        if sc is not None and sc.best >= 0:
            b = sc.best
            info.update(
                cand_feasible=float(sc.feasible.sum()),
                cand_total=float(sc.total[b]),
                cand_target_distance=float(sc.target_distance[b]),
                cand_social=float(sc.social[b]),
                cand_visibility=float(sc.visibility[b]),
                cand_occlusion=float(sc.occlusion[b]),
                cand_travel=float(sc.travel[b]),
                cand_stickiness=float(sc.stickiness[b]),
                cand_clearance=float(min(sc.clearance[b], 1e3)),
            )
        elif sc is not None:
            info["cand_feasible"] = float(sc.feasible.sum())
        return info
