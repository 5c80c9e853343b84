"""MPC w/ Traj. (paper Alg. mpcTraj; Sekiguchi et al. 2021): the RDA MPC tracking the target's
predicted trajectory, and braking when that prediction is uncertain.

Released: MedlarTea/follow-bench ``socialRPF/example/robot_person_following/rda_traj_planner_diff.py``
+ ``RDA_planner/mpc_chasing_traj.py``. Per step, while the target is visible:

* the target's CVKF rollout (the shared track, 2 s = 20 steps) offset to the following pose at
  distance d + 0.3 m (released ``args.distance + 0.3``) is the goal trajectory, the target's
  heading at each point being the direction of its predicted step (released ``getRobotGoalTraj``);
  ours keeps the heading before a step slower than the shared heading hold's 0.01 m/s
  (``prediction_heading=held``), because a stopped target's CVKF velocity decays through zero and
  reverses, which turns the heading round and puts the following pose on the target's far side;
* before the track's history fills (fewer than ``curve_history`` measurements), a Dubins curve
  from the robot to that pose instead (released ``gctl`` curve, radius 5 m, step 0.1 m). The
  released CVKF history is 1 measurement and the check comes after the update, so the released
  curve is never drawn; ``curve_history`` >= 2 draws it at the first sightings;
* the reference is that path resampled by arc length at ``ref_speed * dt`` per step from its
  first pose (released ``MPC.inter_point``), with ``ref_speed = max(0.1, |v_target| - 0.3)``,
  which is also the speed reference of the wu term (released ``control(..., max(0.1,
  |v| - 0.3), ...)``);
* if the track's NIS exceeds ``nis_threshold`` (paper gamma = 4) the command is zero (the braking
  of Sekiguchi et al.; released: ``if nis > nis_threshold: u = 0``), mode ``brake``; the MPC is
  still solved so that its warm start follows.

While the target is lost: the shared search goal repeated (released: the constant goal
trajectory at the predicted pose). Horizon 20, ws 10, wu 2 (released ``MPC(..., receding=20, ws=10.0,
wu=2.0, wo=1.0, sigma_o=0.5, slack_gain=10)``).

The released solver accepts ``wo`` and ``sigma_o`` ("target obstruction cost") and never uses
them (``C0_cost`` ignores both). Here the term is implemented as the paper describes the
method (following "without obstructing the target", Sekiguchi et al.): ``wo sum_t exp(-|p_t -
tau_t|^2 / (2 sigma_o^2))`` with ``tau_t`` the target's predicted position, linearised about the
nominal (a linear term in the QP); ``wo = 0`` by default, which is the released behaviour.

``PlanDebug``: mode ``follow``/``brake``/``search``, ``path`` the plan, the reference trajectory
in ``info`` (``ref_x_k``, ``ref_y_k``, k = 0..T), ``nis``.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import ClassVar

import numpy as np

from followbench.params import ParamSpec
from followbench.types import FloatArray, Observation
from followbench_planners.common.base import COMMON_PARAMS, ControlOutput, Perception
from followbench_planners.mpc.base import RDA_PARAMS, RDAPlannerBase, cluster_params, detours
from followbench_planners.mpc.dubins import dubins_path

__all__ = ["MPCTrajPlanner", "held_prediction_headings", "prediction_headings", "resample_path"]

_SCRIPT = "rda_traj_planner_diff.py"


def _override(specs: tuple[ParamSpec, ...], **defaults: tuple[object, str]) -> tuple[ParamSpec, ...]:
    """``specs`` with new defaults (and their help) for some names; ``ref_speed_mps`` dropped
    (MPC w/ Traj. derives its speed reference from the target)."""
    out = []
    for sp in specs:
        if sp.name == "ref_speed_mps":
            continue
        if sp.name in defaults:
            default, text = defaults[sp.name]
            sp = replace(sp, default=default, help=text)
        out.append(sp)
    return tuple(out)


def resample_path(path: FloatArray, spacing: float, n: int) -> FloatArray:
    """``n`` poses (n, 3) along the polyline of poses ``path`` (K, 3), ``spacing`` metres of arc
    length apart from its first pose, held at its end (released ``MPC.inter_point``: the
    reference advances along the path by ref_speed dt per step). Headings are interpolated on
    the circle."""
    p = np.asarray(path, float)
    if p.shape[0] == 1:
        return np.repeat(p, n, axis=0)
    seg = np.hypot(*np.diff(p[:, :2], axis=0).T)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    q = np.minimum(np.arange(n) * spacing, s[-1])
    x = np.interp(q, s, p[:, 0])
    y = np.interp(q, s, p[:, 1])
    th = np.unwrap(p[:, 2])
    return np.column_stack((x, y, np.interp(q, s, th)))


def prediction_headings(tau: FloatArray, heading: float) -> FloatArray:
    """Released getRobotGoalTraj: the heading (n,) at each point of the predicted trajectory
    ``tau`` (n, 2) is atan2 of its step to the next point, the last one repeated. Where the
    trajectory does not move at all (every step under 1e-9 m) or has one point, ``heading`` (ours:
    the release takes atan2(0, 0) = 0)."""
    d = np.diff(tau, axis=0)
    if not d.shape[0]:
        return np.full(tau.shape[0], heading)
    yaw = np.arctan2(d[:, 1], d[:, 0])
    yaw = np.append(yaw, yaw[-1])
    if (np.hypot(d[:, 0], d[:, 1]) < 1e-9).all():
        yaw[:] = heading
    return yaw


def held_prediction_headings(tau: FloatArray, heading: float, min_step_m: float) -> FloatArray:
    """Ours: as :func:`prediction_headings`, but a step shorter than ``min_step_m`` (the heading
    hold's speed times dt) keeps the heading of the step before it, and ``heading`` (the shared
    target heading, itself held below that speed) precedes the first step. A stopped target's
    CVKF velocity decays through zero and reverses; atan2 of those sub-millimetre steps turns the
    target round, and with it a theta-based following pose."""
    d = np.diff(tau, axis=0)
    if not d.shape[0]:
        return np.full(tau.shape[0], heading)
    moving = np.hypot(d[:, 0], d[:, 1]) >= min_step_m
    seg = np.arctan2(d[:, 1], d[:, 0])
    last = np.maximum.accumulate(np.where(moving, np.arange(d.shape[0]), -1))
    yaw = np.where(last >= 0, seg[np.maximum(last, 0)], heading)
    return np.append(yaw, yaw[-1])


class MPCTrajPlanner(RDAPlannerBase):
    """RDA MPC tracking the target's predicted trajectory, braking on uncertainty (Alg. mpcTraj)."""

    name: ClassVar[str] = "mpc-traj"
    version: ClassVar[int] = 1
    summary: ClassVar[str] = "MPC w/ Traj.: RDA tracking the CVKF-predicted target trajectory, braking when NIS > 4"
    horizon_steps: ClassVar[int] = 20
    params: ClassVar[tuple[ParamSpec, ...]] = (
        *COMMON_PARAMS,
        *_override(
            RDA_PARAMS,
            horizon=(20, "steps of dt; N_hor (paper Tab. appendixHyperparams (MPC w/ Traj.): 20 = 2 s; released 20)"),
            wu=(2.0, f"weight of (v - ref_speed)^2 (released wu=2.0, {_SCRIPT})"),
        ),
        *cluster_params(0.5, 2.0, 3, 6, _SCRIPT),
        ParamSpec(
            name="nis_threshold",
            type="float",
            default=4.0,
            low=0.0,
            high=1e6,
            help="zero command while the target track's NIS exceeds this, gamma (paper Tab. appendixHyperparams: 4.0; "
            f"released nis_threshold = 4.0, {_SCRIPT})",
        ),
        ParamSpec(
            name="reference_extra_distance_m",
            type="float",
            default=0.3,
            low=-5.0,
            high=5.0,
            help=f"m; the goal trajectory at following distance + this (released args.distance + 0.3, {_SCRIPT})",
        ),
        ParamSpec(
            name="ref_speed_offset_mps",
            type="float",
            default=0.3,
            low=0.0,
            high=5.0,
            help=f"m/s; reference speed = max(min_ref_speed, |v_target| - this) (released 0.3, {_SCRIPT})",
        ),
        ParamSpec(
            name="min_ref_speed_mps",
            type="float",
            default=0.1,
            low=0.0,
            high=5.0,
            help=f"m/s; lower bound of the reference speed (released 0.1, {_SCRIPT})",
        ),
        ParamSpec(
            name="prediction_heading",
            type="str",
            default="held",
            choices=("held", "differences"),
            help="target heading along its predicted trajectory, which places the following poses: held = the "
            "direction of each predicted step, kept from the step before (from the shared target heading) while the "
            "step is slower than the heading hold's 0.01 m/s (ours; a stopped target's CVKF velocity decays through "
            "zero and its direction flips, which moves a theta-based pose to the target's far side); differences = "
            f"atan2 of every step, however short (released getRobotGoalTraj, {_SCRIPT})",
            released="differences",
            keyed_at_released=False,  # added after the released stores: the released rows ran it
        ),
        ParamSpec(
            name="target_detour",
            type="str",
            default="none",
            choices=("via", "none"),
            help="with avoid_target: via = while the way to the following pose passes through the target, or the "
            "robot gives way to it, track the shared detour's via point (or escape point) as MPC does, not the "
            "trajectory (ours); none = the trajectory always (the released planner has no target avoidance)",
            released="none",
            keyed_at_default=False,  # added after stored rows, which ran none
        ),
        ParamSpec(
            name="curve_history",
            type="int",
            default=1,
            low=0,
            high=100,
            help="a Dubins curve to the following pose while the target has fewer measurements than this (released "
            "history_length 1, so never; mpc_chasing_traj.py)",
        ),
        ParamSpec(
            name="curve_radius_m",
            type="float",
            default=5.0,
            low=0.1,
            high=100.0,
            help=f"m; the curve's minimum turning radius (released gctl dubins radius 5, {_SCRIPT})",
        ),
        ParamSpec(
            name="curve_step_m",
            type="float",
            default=0.1,
            low=0.01,
            high=5.0,
            help=f"m; the curve's sampling step (released 0.1, {_SCRIPT})",
        ),
        ParamSpec(
            name="wo",
            type="float",
            default=0.0,
            low=0.0,
            high=1e4,
            help="weight of the target-obstruction cost wo exp(-|p - tau|^2 / 2 sigma_o^2) (ours, as the paper "
            "describes the method; released wo=1.0 is accepted and unused, i.e. 0)",
        ),
        ParamSpec(
            name="sigma_o",
            type="float",
            default=0.5,
            low=0.01,
            high=10.0,
            help=f"m; width of the target-obstruction cost (released sigma_o=0.5, unused, {_SCRIPT})",
        ),
    )

    def on_reset(self) -> None:
        super().on_reset()
        self._sightings = 0
        self._last_speed = 0.0

    def reference(self, obs: Observation, per: Perception) -> tuple[FloatArray, float | None]:
        p = self.p
        assert self.context is not None and per.goal is not None
        T = int(p["horizon"])
        dt = self.context.dt_s
        if per.target_visible:
            self._sightings += 1
            assert per.target_velocity is not None
            self._last_speed = float(math.hypot(*per.target_velocity))
        speed = max(p["min_ref_speed_mps"], self._last_speed - p["ref_speed_offset_mps"])
        robot = per.robot
        rpos = np.array([robot.x, robot.y])
        dist = self.context.follow.distance_m + p["reference_extra_distance_m"]
        if per.mode != "follow" or per.target_prediction is None or per.target_position is None:
            g = per.goal
            self._tau = None
            return np.array([g.x, g.y, g.theta]), speed
        if p["target_detour"] == "via" and (per.give_way or detours(per)):
            # round the target, or out of its way: MPC's reference (the via or escape point)
            self._tau = None
            ref, ref_speed = super().reference(obs, per)
            return ref, (speed if ref_speed is None else ref_speed)
        assert per.target_heading is not None
        if self._sightings < p["curve_history"]:
            # before the history fills: a smooth curve to the desired pose
            goal = self.selector.goal(per.target_position, per.target_heading, rpos, distance=dist)
            path = dubins_path(
                np.array([robot.x, robot.y, robot.theta]),
                np.array([goal.x, goal.y, goal.theta]),
                p["curve_radius_m"],
                p["curve_step_m"],
            )
            self._tau = None
        else:
            tau = np.asarray(per.target_prediction.means[0, :T], float)  # steps 1..T after the sighting
            if p["prediction_heading"] == "held":
                yaw = held_prediction_headings(tau, per.target_heading, self.heading.min_speed_mps * dt)
            else:
                yaw = prediction_headings(tau, per.target_heading)
            path = self.selector.goal_trajectory(tau, yaw, rpos, distance=dist)
            self._tau = tau
        ref = resample_path(path, speed * dt, T + 1)
        return ref, speed

    def control(self, obs: Observation, per: Perception) -> ControlOutput:
        ref, speed = self.reference(obs, per)
        self.solver.extra_cost = self._obstruction_cost if (self.p["wo"] > 0.0 and self._tau is not None) else None
        out = self.solve(obs, per, ref, speed)
        info = dict(out.info or {})
        r = np.atleast_2d(ref)
        for k in range(r.shape[0]):
            info[f"ref_x_{k}"] = float(r[k, 0])
            info[f"ref_y_{k}"] = float(r[k, 1])
        nis = self.target_track.nis
        if per.target_visible and nis > self.p["nis_threshold"]:
            self._mode = "brake"  # the prediction is uncertain: stop (Sekiguchi et al. 2021)
            return ControlOutput(0.0, 0.0, path=out.path, info=info)
        return ControlOutput(out.v, out.w, path=out.path, info=info)

    def _obstruction_cost(self, states: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Gradient (T, 2) of wo sum_t exp(-|p_t - tau_t|^2 / 2 sigma^2) at the nominal positions
        (T, 2), and a zero curvature: the linear term of the QP (the bump is concave at its top)."""
        assert self._tau is not None
        tau = self._tau[: states.shape[0]]
        diff = states[: tau.shape[0]] - tau
        s2 = self.p["sigma_o"] ** 2
        g = -self.p["wo"] * np.exp(-(diff * diff).sum(1) / (2.0 * s2))[:, None] * diff / s2
        return g, np.zeros(tau.shape[0])
