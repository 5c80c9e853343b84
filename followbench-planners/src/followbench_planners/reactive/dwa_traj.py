"""DWA w/ Traj. (paper Alg. dwaTraj): a dynamic window whose 2 s rollouts track the
predicted target trajectory offset to the following pose.

Algorithm (released ``DWA_planner/dwa_improve.py`` + ``dwa_improved_planner_diff.py``,
MedlarTea/follow-bench):

* Reference path ``P_t`` (20 poses): the CVKF-predicted target positions
  ``p_T(t + k dt)``, k = 1..20, each offset to the following pose at distance
  ``d + 0.3`` m (released ``args.distance + 0.3``). While the target is lost:
  the search goal repeated 20 times.
* Dynamic window at ``resolution_scale`` 0.02 of the max speed, every sample rolled out for
  ``horizon_s`` = 2 s (21 states incl. the current one) with constant (v, w).
* Costs: heading = 0.4 |heading error of state 1 toward P_t[0]| + 0.6 |heading error of
  the last state toward P_t[-1]|; distance = |state 1 - P_t[0]| (released;
  ``distance_cost=mean`` uses the time-aligned mean distance to the path); obstacle =
  time-weighted (0.5 -> 1.0) mean of 1 / clearance over states 1..20, clearance =
  surface distance - robot radius - inflation (0.3 m); velocity = ``v_max - v``.
* Min-max normalise each cost; minimise
  ``3.0 heading + 2.0 distance + 1.0 obstacle + 0.5 velocity``.

Released defect fixed: a rollout that hits an obstacle after its first state was not
excluded; its 1/1e-6 obstacle cost (1e6) then dominated the min-max normalisation, which
squashed the obstacle cost of every other sample to ~0. Here colliding rollouts are
infeasible (``exclude_colliding=false`` restores the released scoring); with no feasible
rollout the robot rotates in place toward the goal.

Avoiding the target (ours, docs/planners.md): the target disk moves over the rollouts at its
velocity and its measured turn rate (``target_motion=turning``; ``predicted`` = the straight CVKF
rollout), and while its predicted path closes on the robot the rollouts track the escape point,
reversing ones scored by their direction of travel (``give_way_reverse``, default true).
"""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np

from followbench.params import ParamSpec
from followbench.types import BoolArray, FloatArray, Observation
from followbench_planners.common.base import COMMON_PARAMS, ControlOutput, FollowingPlanner, Perception
from followbench_planners.reactive.dwa import (
    ESCAPE_INSIDE_MARGIN,
    WINDOW_BRAKING,
    clearances,
    dynamic_window,
    feasible,
    heading_error,
    minmax,
    obstacle_set,
    rollouts,
    rotate_in_place,
    sample_window,
)

__all__ = ["DWATrajPlanner", "longest_clear"]

_T = "paper Tab. appendixHyperparams (DWA w/ Traj.)"


def longest_clear(clear_future: FloatArray, clear_now: float, escape: bool = True) -> BoolArray:
    """The rollouts that stay admissible longest (S,) when none stays admissible to the end of
    the horizon (:func:`~followbench_planners.reactive.dwa.feasible`'s rule per state): a target or a
    person walking at the robot makes every rollout collide within 2 s, and standing still is then
    the worst choice. Empty when even the first state of every rollout is inadmissible."""
    bad = ~feasible_states(clear_future, clear_now, escape)
    first = np.where(bad.any(axis=1), bad.argmax(axis=1), bad.shape[1])  # states before the first collision
    longest = int(first.max(initial=0))
    if longest == 0:
        return np.zeros(clear_future.shape[0], bool)
    return first == longest


def feasible_states(clear_future: FloatArray, clear_now: float, escape: bool = True) -> BoolArray:
    """Per state (S, T): admissible under :func:`~followbench_planners.reactive.dwa.feasible`'s rule."""
    if clear_now > 0.0 or not escape:
        return clear_future > 0.0
    return clear_future >= clear_now - 1e-9


class DWATrajPlanner(FollowingPlanner):
    """DWA tracking the predicted target trajectory (paper Alg. dwaTraj)."""

    name: ClassVar[str] = "dwa-traj"
    version: ClassVar[int] = 1
    summary: ClassVar[str] = "DWA w/ Traj.: 2 s rollouts tracking the CVKF-predicted target path"
    params: ClassVar[tuple[ParamSpec, ...]] = (
        *COMMON_PARAMS,
        ParamSpec(
            name="horizon_s",
            type="float",
            default=2.0,
            low=0.1,
            high=10.0,
            help=f"s; rollout horizon, 20 steps at 0.1 s ({_T})",
        ),
        ParamSpec(
            name="resolution_scale",
            type="float",
            default=0.02,
            low=0.001,
            high=0.5,
            help=f"velocity sampling step as a fraction of the max speed ({_T}: 0.02)",
        ),
        ParamSpec(
            name="obstacle_inflation_m",
            type="float",
            default=0.3,
            low=0.0,
            high=5.0,
            help=f"m; obstacle inflation radius ({_T}: 0.3)",
        ),
        ParamSpec(
            name="reference_extra_distance_m",
            type="float",
            default=0.3,
            low=-5.0,
            high=5.0,
            help="m; reference path at following distance + this (released dwa_improved_planner_diff.py: 0.3)",
        ),
        ParamSpec(
            name="w_heading", type="float", default=3.0, low=0.0, high=100.0, help="heading cost weight (released: 3.0)"
        ),
        ParamSpec(
            name="heading_short_fraction",
            type="float",
            default=0.4,
            low=0.0,
            high=1.0,
            help="share of the short-term heading term; long-term gets the rest (released alpha 0.4)",
        ),
        ParamSpec(
            name="w_distance",
            type="float",
            default=2.0,
            low=0.0,
            high=100.0,
            help="distance cost weight (released: 2.0)",
        ),
        ParamSpec(
            name="w_obstacle",
            type="float",
            default=1.0,
            low=0.0,
            high=100.0,
            help="obstacle cost weight (released: 1.0)",
        ),
        ParamSpec(
            name="w_velocity",
            type="float",
            default=0.5,
            low=0.0,
            high=100.0,
            help="velocity cost weight (released: 0.5)",
        ),
        ParamSpec(
            name="distance_cost",
            type="str",
            default="first",
            choices=("first", "mean"),
            help="distance of state 1 to the first reference pose (released) or time-aligned mean distance",
        ),
        ParamSpec(
            name="exclude_colliding",
            type="bool",
            default=True,
            help="drop rollouts that collide at any state (ours); false = released 1e6-cost scoring",
            released=False,
        ),
        ParamSpec(
            name="target_motion",
            type="str",
            default="turning",
            choices=("turning", "predicted", "static"),
            help="with avoid_target: the target disk moves over the rollout at its velocity and its measured turn "
            "rate (turning, ours: a target curving toward the robot), along its CVKF prediction (predicted, a "
            "straight line), or stays where it is now (static, as humans are held)",
        ),
        ParamSpec(
            name="deadlock_recovery",
            type="bool",
            default=True,
            help="turn at -w_max when chosen and current speed < 0.01 m/s (released dwa_improve.py)",
        ),
        ParamSpec(
            name="give_way_reverse",
            type="bool",
            default=True,
            help="while the target's predicted path closes on the robot, track the escape point (aside and back "
            "along its path) instead of the following path, and score reversing rollouts by their direction of "
            "travel (theta + pi, |v|) (ours); false = always track the following path, by the nose",
            released=False,
        ),
        ParamSpec(
            name="no_feasible",
            type="str",
            default="escape",
            choices=("escape", "rotate"),
            help="when every rollout collides within the horizon (a target or a person walking at the robot): "
            "escape = score only the rollouts that stay clear longest (ours: keep moving away); rotate = stop and "
            "rotate in place toward the goal (before this fix: the target then walks into the standing robot)",
        ),
        WINDOW_BRAKING,
        ESCAPE_INSIDE_MARGIN,
    )

    def on_reset(self) -> None:
        assert self.context is not None
        rs = self.context.robot
        self._radius = rs.circumradius_m
        self._res_v = self.p["resolution_scale"] * rs.v_max_mps
        self._res_w = self.p["resolution_scale"] * rs.w_max_radps
        self._weights = np.linspace(0.5, 1.0, max(1, self._steps(self.context.dt_s)))

    def _steps(self, dt: float) -> int:
        return max(1, round(self.p["horizon_s"] / dt))

    def reference_path(self, per: Perception, steps: int) -> FloatArray:
        """The reference poses (steps, 3) the rollouts track (world frame)."""
        assert per.goal is not None
        if per.mode == "follow" and per.target_prediction is not None:
            pred = per.target_prediction
            means = pred.means[0, :steps]
            if means.shape[0] < steps:  # pad with the last pose
                means = np.concatenate([means, np.repeat(means[-1:], steps - means.shape[0], axis=0)])
            v = pred.velocities[0]
            heading = math.atan2(v[1], v[0]) if math.hypot(v[0], v[1]) >= 0.01 else (per.target_heading or 0.0)
            d = self.selector.config.distance_m + self.p["reference_extra_distance_m"]
            return self.selector.goal_trajectory(means, heading, np.array([per.robot.x, per.robot.y]), distance=d)
        g = per.goal
        return np.repeat(np.array([[g.x, g.y, g.theta]]), steps, axis=0)

    def control(self, obs: Observation, per: Perception) -> ControlOutput:
        assert per.goal is not None and self.context is not None
        p = self.p
        r = obs.robot
        dt = obs.dt_s
        steps = self._steps(dt)
        rev = p["give_way_reverse"] and per.target_closing and per.waypoint is not None
        if rev:
            assert per.waypoint is not None
            ref = np.repeat(np.array([[per.waypoint[0], per.waypoint[1], per.goal.theta]]), steps, axis=0)
        else:
            ref = self.reference_path(per, steps)
        win = dynamic_window(r.v, r.w, self.context.robot, dt, braking=p["window_braking"])
        V, W = sample_window(win, self._res_v, self._res_w)
        traj = rollouts(r.x, r.y, r.theta, V, W, dt, steps)  # (S, steps + 1, 3)
        margin = self._radius + p["obstacle_inflation_m"]
        moving = per.avoid_target and p["target_motion"] != "static" and per.target_prediction is not None
        centres, radii = obstacle_set(per, p["target_margin_m"] - p["obstacle_inflation_m"])
        if moving:  # the target (last row) becomes a moving disk along its CVKF prediction, below
            centres, radii = centres[:-1], radii[:-1]
        if centres.shape[0]:
            clear = clearances(traj[:, :, :2], centres, radii) - margin  # (S, steps + 1)
        else:
            clear = np.full(traj.shape[:2], np.inf)
        if moving:
            assert per.target_position is not None and per.target_prediction is not None
            if p["target_motion"] == "turning":
                assert per.target_velocity is not None
                times = np.arange(1, steps + 1) * dt
                tp = self.detour.predict(per.target_position, per.target_velocity, times)
            else:
                tp = per.target_prediction.means[0, :steps]
            tp = np.concatenate([per.target_position[None, :], tp, np.repeat(tp[-1:], steps - tp.shape[0], axis=0)])
            dt_ = np.hypot(traj[:, :, 0] - tp[None, :, 0], traj[:, :, 1] - tp[None, :, 1])
            clear = np.minimum(clear, dt_ - per.target_radius - self._radius - p["target_margin_m"])
        weights = self._weights if self._weights.shape[0] == steps else np.linspace(0.5, 1.0, steps)
        inv = 1.0 / np.maximum(clear[:, 1:], 1e-6)
        c_obs = (inv * weights).sum(axis=1) / weights.sum()
        escaped = 0.0
        if p["exclude_colliding"]:
            ok = feasible(clear[:, 1:], float(clear[0, 0]), p["escape_inside_margin"])
            if not ok.any() and p["no_feasible"] == "escape":
                ok = longest_clear(clear[:, 1:], float(clear[0, 0]), p["escape_inside_margin"])
                escaped = 1.0
            if not ok.any():
                v, w = rotate_in_place(per, win, r.theta)
                return ControlOutput(v, w, np.array([[r.x, r.y]]), {"feasible": 0.0, "escape": 0.0})
            idx = np.flatnonzero(ok)
        else:
            c_obs[clear[:, 0] <= 0.0] = 1e6
            idx = np.arange(V.shape[0])
        t = traj[idx]
        a = p["heading_short_fraction"]
        vs = V[idx] if rev else None
        c_head = a * heading_error(t[:, 1], ref[0, :2], vs) + (1.0 - a) * heading_error(t[:, -1], ref[-1, :2], vs)
        if p["distance_cost"] == "first":
            c_dist = np.hypot(t[:, 1, 0] - ref[0, 0], t[:, 1, 1] - ref[0, 1])
        else:
            c_dist = np.hypot(t[:, 1:, 0] - ref[None, :, 0], t[:, 1:, 1] - ref[None, :, 1]).mean(axis=1)
        c_vel = self.context.robot.v_max_mps - (np.abs(V[idx]) if rev else V[idx])
        total = (
            p["w_heading"] * minmax(c_head)
            + p["w_distance"] * minmax(c_dist)
            + p["w_obstacle"] * minmax(c_obs[idx])
            + p["w_velocity"] * minmax(c_vel)
        )
        best = int(idx[int(np.argmin(total))])
        v, w = float(V[best]), float(W[best])
        if p["deadlock_recovery"] and abs(v) < 0.01 and abs(r.v) < 0.01:
            w = min(max(-self.context.robot.w_max_radps, win[2]), win[3])
        info = {"feasible": 0.0 if escaped else float(idx.size), "escape": escaped}
        return ControlOutput(v, w, traj[best, :, :2].copy(), info)
