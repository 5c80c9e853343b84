"""DWA planner (Van Dang et al. 2022; paper Alg. dwa) and the vectorised dynamic-window
machinery shared with DWA w/ Traj. (:mod:`followbench_planners.reactive.dwa_traj`).

Algorithm (released ``socialRPF/DWA_planner/dwa.py``, MedlarTea/follow-bench):

1. Dynamic window from the executed velocity ``(v, w)`` and the robot's limits:
   ``v in [v - a_dec dt, v + a dt] & [v_min, v_max]``, ``w in [w - alpha dt, w + alpha dt] &
   [-w_max, w_max]``, sampled at ``resolution_scale`` (0.01) of the maximum speed
   (1.5 m/s -> 0.015 m/s; pi rad/s -> 0.031 rad/s): ~27 x 21 samples.
2. Forward-simulate every sample for ``horizon_s`` (released 0.1 s: one step).
3. Costs of the final state: heading = |angle between the robot heading and the bearing
   to the goal|; obstacle = 1 / clearance, where clearance = distance to the nearest
   obstacle - robot radius (0.445 m circumradius) - inflation (0.6 m); velocity =
   ``v_max - v``. Samples with clearance <= 0 (at any simulated state) are infeasible;
   if the robot is already inside the inflated margin, samples that do not get closer
   stay admissible (:func:`feasible`), so that it can drive out instead of spinning.
4. Min-max normalise each cost over the feasible samples; minimise
   ``3.0 heading + 0.1 obstacle + 1.0 velocity`` (weights: paper Tab. appendixHyperparams /
   released script). Ties go to the first sample (ascending v, then w): deterministic.
5. No feasible sample: rotate in place toward the goal (the released code drove
   (0.1, +-w_max) with ``random.random()`` picking the direction).
6. Deadlock (chosen |v| and current |v| < 0.01 m/s): ``w = -w_max`` (released), within
   the window.

Obstacles are the scan points (the target's and humans' points removed) plus the visible
humans as disks of their radius (the released code used the raw points plus the human
centres, which with the 0.6 m inflation is the same clearance around a 0.3 m human).

Moving goal (``goal_motion=pursue``, ours; ``static`` = before this fix): the heading and arrival
costs aim at the desired velocity ``u = v_target + min(v_max, sqrt(2 a_dec d)) unit(goal - state)``
(the paper's bearing to the goal when the goal stands still), and the arrival speed is ``u``
projected on the current heading, so that a goal beside or behind the robot slows it down to turn
instead of orbiting it at full speed (:meth:`DWAPlanner._pursuit`); reversing costs its speed
twice. While giving way to the target the static costs apply (escape at speed).

Differences from the released code, all selectable: the released window was clamped to
always contain 0 (``window_includes_zero=true``): a stop from any speed was "admissible",
which the 2 m/s^2 robot cannot execute; the released collision test only looked at the
last state (identical for the one-step horizon).
"""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np

from followbench.params import ParamSpec
from followbench.types import BoolArray, FloatArray, Observation, RobotSpec
from followbench_planners.common.base import COMMON_PARAMS, ControlOutput, FollowingPlanner, Perception, avoid_people

__all__ = [
    "DWAPlanner",
    "braking_clearance",
    "clearances",
    "dynamic_window",
    "feasible",
    "heading_error",
    "minmax",
    "obstacle_set",
    "rollouts",
    "rotate_in_place",
    "sample_window",
    "waypoint",
    "window_counts",
    "window_decelerations",
]

_T = "paper Tab. appendixHyperparams (DWA)"

#: DWA ``no_feasible=escape``: clearance (m) kept beyond the stopping distance once inside the inflated margin.
ESCAPE_MARGIN_M = 0.1
#: Shared by DWA and DWA w/ Traj.: how fast the window may slow down.
WINDOW_BRAKING = ParamSpec(
    name="window_braking",
    type="str",
    default="robot",
    choices=("robot", "accel"),
    help="deceleration of the dynamic window: the robot's braking limit (ours: what the base can do) or its "
    "acceleration limit both ways (released dwa.py / dwa_improve.py use acce for both); equal for the "
    "default robot, different for robot=released (50x braking)",
    released="accel",
)
#: Shared by DWA and DWA w/ Traj.: what is admissible when the robot is already inside the inflated margin.
ESCAPE_INSIDE_MARGIN = ParamSpec(
    name="escape_inside_margin",
    type="bool",
    default=True,
    help="inside the inflated obstacle margin, rollouts that do not get closer stay admissible, so the robot "
    "can drive out (ours); false = released: every such rollout is infeasible and the robot only rotates",
    released=False,
)


def window_decelerations(robot: RobotSpec, braking: str = "robot") -> tuple[float, float]:
    """(linear, angular) deceleration of the dynamic window: the robot's braking limits
    (``robot``; default the acceleration limits) or its acceleration limits (``accel``, as the
    released dwa.py / dwa_improve.py, which use ``acce`` both ways)."""
    if braking == "accel":
        return robot.a_max_mps2, robot.alpha_max_radps2
    dec = robot.decel_max_mps2 if robot.decel_max_mps2 is not None else robot.a_max_mps2
    adec = robot.alpha_decel_max_radps2 if robot.alpha_decel_max_radps2 is not None else robot.alpha_max_radps2
    return dec, adec


def dynamic_window(
    v: float, w: float, robot: RobotSpec, dt: float, include_zero: bool = False, braking: str = "robot"
) -> tuple[float, float, float, float]:
    """(v_lo, v_hi, w_lo, w_hi) reachable within ``dt`` from (v, w) (m/s, rad/s); ``braking``
    as :func:`window_decelerations`."""
    dec, adec = window_decelerations(robot, braking)
    acc, alpha = robot.a_max_mps2, robot.alpha_max_radps2
    # speeding up in either direction is limited by the acceleration, slowing down by the deceleration
    up, down = (acc, dec) if v >= 0 else (dec, acc)
    v_lo = max(robot.v_min_mps, v - down * dt)
    v_hi = min(robot.v_max_mps, v + up * dt)
    w_up, w_down = (alpha, adec) if w >= 0 else (adec, alpha)
    w_lo = max(-robot.w_max_radps, w - w_down * dt)
    w_hi = min(robot.w_max_radps, w + w_up * dt)
    if include_zero:
        v_lo, v_hi, w_lo, w_hi = min(v_lo, 0.0), max(v_hi, 0.0), min(w_lo, 0.0), max(w_hi, 0.0)
    if v_lo > v_hi:  # executed speed outside the limits: nearest admissible value
        v_lo = v_hi = min(max(v, robot.v_min_mps), robot.v_max_mps)
    if w_lo > w_hi:
        w_lo = w_hi = min(max(w, -robot.w_max_radps), robot.w_max_radps)
    return v_lo, v_hi, w_lo, w_hi


def window_counts(win: tuple[float, float, float, float], res_v: float, res_w: float) -> tuple[int, int]:
    """Number of v and w values :func:`sample_window` takes (``int(width / res) + 1`` each)."""
    return int((win[1] - win[0]) / res_v + 1e-9) + 1, int((win[3] - win[2]) / res_w + 1e-9) + 1


def sample_window(win: tuple[float, float, float, float], res_v: float, res_w: float) -> tuple[FloatArray, FloatArray]:
    """All (v, w) samples of the window, flattened (S,) each, v-major (released sampling:
    ``int(width / res) + 1`` evenly spaced values per axis)."""
    nv, nw = window_counts(win, res_v, res_w)
    vs = np.linspace(win[0], win[1], nv)
    ws = np.linspace(win[2], win[3], nw)
    return np.repeat(vs, nw), np.tile(ws, nv)


def rollouts(x: float, y: float, theta: float, V: FloatArray, W: FloatArray, dt: float, steps: int) -> FloatArray:
    """Euler rollouts of constant (v, w) samples, as the released code: shape
    (S, steps + 1, 3) of (x, y, theta), state 0 the current pose."""
    k = np.arange(steps + 1) * dt
    th = theta + W[:, None] * k[None, :]  # (S, T+1)
    step = V[:, None] * dt
    out = np.empty((V.shape[0], steps + 1, 3))
    out[:, 0, 0] = x
    out[:, 0, 1] = y
    np.cumsum(step * np.cos(th[:, :-1]), axis=1, out=out[:, 1:, 0])
    np.cumsum(step * np.sin(th[:, :-1]), axis=1, out=out[:, 1:, 1])
    out[:, 1:, 0] += x
    out[:, 1:, 1] += y
    out[:, :, 2] = th
    return out


def obstacle_set(per: Perception, target_extra_m: float = 0.0) -> tuple[FloatArray, FloatArray]:
    """Obstacle centres (M, 2) and radii (M,): scan points (radius 0), visible humans and,
    with ``per.avoid_target``, the target as a disk of its radius + ``target_extra_m``
    (its inflation minus the planner's common one, which :func:`clearances`' callers
    subtract from every obstacle)."""
    pts = np.asarray(per.points, float)
    pos, rad = avoid_people(per)
    if per.avoid_target and rad.shape[0]:
        rad = rad.copy()
        rad[-1] += target_extra_m
    if rad.shape[0]:
        return np.concatenate([pts, pos]), np.concatenate([np.zeros(pts.shape[0]), rad])
    return pts, np.zeros(pts.shape[0])


def waypoint(per: Perception) -> FloatArray:
    """Where to steer now: ``per.waypoint`` (a via point round the target) or the goal."""
    assert per.goal is not None
    return per.waypoint if per.waypoint is not None else per.goal.position


def clearances(pos: FloatArray, centres: FloatArray, radii: FloatArray) -> FloatArray:
    """Surface clearance of each position to the nearest obstacle, min_m(|p - c_m| - r_m),
    for positions (S, T, 2) -> (S, T). ``inf`` without obstacles.

    Exact pruning: for each time index the positions of all samples lie within ``r_t`` of
    their centroid ``c_t``; an obstacle whose lower bound ``|c_t - o| - r_t - r_o``
    exceeds the best upper bound ``min(|c_t - o| + r_t - r_o)`` cannot be the nearest one
    for any sample at that time, so only the union of the survivors is evaluated (with a
    1e-9 m slack, so that rounding never prunes the nearest obstacle: the result is the
    unpruned minimum, bit for bit).
    """
    S, T, _ = pos.shape
    if centres.shape[0] == 0:
        return np.full((S, T), np.inf)
    oc, orad = centres, radii
    if S * T > _PRUNE_MIN:  # (a handful of positions: pruning costs more than it saves)
        c = pos.sum(axis=0) * (1.0 / S)  # (T, 2); any point works, the centroid keeps r_t small
        d = pos - c
        r = np.sqrt((d * d).sum(-1).max(axis=0))  # (T,)
        ex = c[:, 0, None] - centres[None, :, 0]
        ey = c[:, 1, None] - centres[None, :, 1]
        dc = np.sqrt(ex * ex + ey * ey) - radii  # (T, M)
        upper = (dc + r[:, None]).min(axis=1)
        keep = ((dc - r[:, None]) <= upper[:, None] + 1e-9).any(axis=0)
        oc, orad = centres[keep], radii[keep]
    dx = pos[:, :, None, 0] - oc[None, None, :, 0]
    dy = pos[:, :, None, 1] - oc[None, None, :, 1]
    return (np.sqrt(dx * dx + dy * dy) - orad).min(axis=2)


#: :func:`clearances` evaluates up to this many positions against every obstacle unpruned.
_PRUNE_MIN = 16


def braking_clearance(
    end: FloatArray,
    V: FloatArray,
    W: FloatArray,
    t0: float,
    dt: float,
    dec: float,
    target: FloatArray,
    velocity: FloatArray,
    radius: float,
    v_stop_mps: float | None = None,
) -> FloatArray:
    """Clearance (S, K) to a moving disk while each sample brakes to a stop after its rollout.

    The admissible-velocity test of the original DWA (Fox et al. 1997: a velocity is
    admissible if the robot can stop before it reaches the obstacle), against a disk of
    ``radius`` at ``target`` moving on at ``velocity``: from the rollout's last state
    ``end`` (S, 3), reached at ``t0``, the robot decelerates at ``dec`` on the same turn rate
    ``W``; the disk is where its straight-line prediction puts it at the same time.

    ``K`` steps cover the stop from ``v_stop_mps`` (default ``max |V|``; pass the whole
    window's when ``V`` is a subset of it, so that every sample gets the same columns)."""
    vmax = float(np.abs(V).max(initial=0.0)) if v_stop_mps is None else float(v_stop_mps)
    t_stop = vmax / dec
    k = max(1, math.ceil(t_stop / dt - 1e-9))
    tk = np.arange(1, k + 1) * dt  # (K,)
    sp = np.maximum(np.abs(V)[:, None] - dec * tk[None, :], 0.0) * np.sign(V)[:, None]  # (S, K)
    th = end[:, 2:3] + W[:, None] * (tk[None, :] - dt)
    x = end[:, 0:1] + np.cumsum(sp * dt * np.cos(th), axis=1)
    y = end[:, 1:2] + np.cumsum(sp * dt * np.sin(th), axis=1)
    tx = target[0] + velocity[0] * (t0 + tk)
    ty = target[1] + velocity[1] * (t0 + tk)
    return np.hypot(x - tx[None, :], y - ty[None, :]) - radius


def minmax(c: FloatArray) -> FloatArray:
    """Min-max normalisation to [0, 1] (all-equal -> zeros), as the released code."""
    lo, hi = float(c.min()), float(c.max())
    if not (hi > lo):
        return np.zeros_like(c)
    return (c - lo) / (hi - lo)


def feasible(clear_future: FloatArray, clear_now: float, escape: bool = True) -> BoolArray:
    """Which rollouts are collision-free: clearance > 0 at every future state (S, T).

    If the robot is already inside the inflated margin (``clear_now <= 0``, e.g. after a
    human stepped close), a rollout is admissible when it never gets closer than now;
    otherwise (``escape=False``, the released behaviour) every sample is infeasible and the
    robot can only spin (near walls with the 0.6 m inflation)."""
    worst = clear_future.min(axis=1)
    if clear_now > 0.0 or not escape:
        return worst > 0.0
    return worst >= clear_now - 1e-9


def heading_error(states: FloatArray, goal: FloatArray, v: FloatArray | None = None) -> FloatArray:
    """|wrap(bearing(state -> goal) - state heading)| for states (S, 3), goal (2,).

    With the sample speeds ``v`` (S,), the heading of a reversing sample (v < 0) is its
    direction of travel, theta + pi (give way: backing toward the goal costs no turn)."""
    a = np.arctan2(goal[1] - states[:, 1], goal[0] - states[:, 0]) - states[:, 2]
    if v is not None:
        a = a + np.where(v < 0.0, np.pi, 0.0)
    return np.abs((a + np.pi) % (2 * np.pi) - np.pi)


def rotate_in_place(per: Perception, win: tuple[float, float, float, float], theta: float) -> tuple[float, float]:
    """Stop (as far as the window allows) and turn toward the goal at the window's limit;
    deterministic direction (left when the goal is straight ahead or behind). The goal is
    :func:`waypoint` (the detour point while the way to the goal leads through the target)."""
    assert per.goal is not None
    r = per.robot
    g = waypoint(per)
    err = math.atan2(g[1] - r.y, g[0] - r.x) - theta
    err = (err + math.pi) % (2 * math.pi) - math.pi
    v = min(max(0.0, win[0]), win[1])
    w = win[2] if err < 0 else win[3]
    return v, w


class DWAPlanner(FollowingPlanner):
    """Dynamic-window follower (Van Dang et al. 2022; paper Alg. dwa)."""

    name: ClassVar[str] = "dwa"
    version: ClassVar[int] = 1
    summary: ClassVar[str] = "Dynamic-window follower (Van Dang et al. 2022)"
    params: ClassVar[tuple[ParamSpec, ...]] = (
        *COMMON_PARAMS,
        ParamSpec(
            name="horizon_s",
            type="float",
            default=0.1,
            low=0.01,
            high=5.0,
            help=f"s; forward-simulation horizon, released 0.1 = one step ({_T}; dwa_planner_diff.py)",
        ),
        ParamSpec(
            name="resolution_scale",
            type="float",
            default=0.01,
            low=0.001,
            high=0.5,
            help=f"velocity sampling step as a fraction of the max speed ({_T}: 0.01)",
        ),
        ParamSpec(
            name="obstacle_inflation_m",
            type="float",
            default=0.6,
            low=0.0,
            high=5.0,
            help=f"m; obstacle inflation radius ({_T}: 0.6)",
        ),
        ParamSpec(
            name="w_heading",
            type="float",
            default=3.0,
            low=0.0,
            high=100.0,
            help="heading cost weight (released dwa_planner_diff.py: 3.0)",
        ),
        ParamSpec(
            name="w_obstacle",
            type="float",
            default=0.1,
            low=0.0,
            high=100.0,
            help="obstacle cost weight (released dwa_planner_diff.py: 0.1)",
        ),
        ParamSpec(
            name="w_velocity",
            type="float",
            default=1.0,
            low=0.0,
            high=100.0,
            help="velocity cost weight (released dwa_planner_diff.py: 1.0)",
        ),
        ParamSpec(
            name="velocity_cost",
            type="str",
            default="arrival",
            choices=("max", "arrival"),
            help="max: v_max - v (released); arrival: |v - min(v_max, sqrt(2 a_dec d_goal))|, slows to stop "
            "at the goal (ours; the one-step DWA otherwise overshoots and circles)",
            released="max",
        ),
        ParamSpec(
            name="goal_motion",
            type="str",
            default="pursue",
            choices=("pursue", "static"),
            help="pursue: the heading and arrival costs aim at the desired velocity u = v_goal + "
            "min(v_max, sqrt(2 a_dec d_goal)) unit(goal - state), v_goal = the target's velocity while it is "
            "followed, and the arrival speed is u projected on the heading (ours: a moving goal, no orbiting); "
            "static: heading to the goal point, arrival speed along the distance alone (released heading cost)",
            released="static",
        ),
        ParamSpec(
            name="pursuit_time_constant_s",
            type="float",
            default=1.5,
            low=0.01,
            high=10.0,
            help="s; goal_motion=pursue: near the goal the approach speed is d_goal / this (linear) instead of "
            "sqrt(2 a_dec d_goal), whose infinite gain at the goal makes the one-step heading cost weave (ours)",
        ),
        ParamSpec(
            name="window_includes_zero",
            type="bool",
            default=False,
            help="clamp the window to contain v = w = 0, as the released dwa.py (admits impossible stops)",
            released=True,
        ),
        ParamSpec(
            name="deadlock_recovery",
            type="bool",
            default=True,
            help="turn at -w_max when chosen and current speed < 0.01 m/s (released dwa.py)",
        ),
        ParamSpec(
            name="give_way_reverse",
            type="bool",
            default=True,
            help="while giving way to the approaching target, score a reversing sample by its direction of travel "
            "(heading theta + pi, speed |v|), so that backing away can win (ours); false = always by the nose",
            released=False,
        ),
        ParamSpec(
            name="target_braking_check",
            type="bool",
            default=True,
            help="with avoid_target, a sample is admissible only if the robot can still brake to a stop after it "
            "without touching the target's straight-line-predicted disk (Fox et al. 1997 admissible velocities; "
            "ours: the one-step horizon cannot see a target closing at 3 m/s); false = one-step check only",
            released=False,
        ),
        ParamSpec(
            name="obstacle_braking_check",
            type="bool",
            default=True,
            help="a sample is admissible only if after its step the robot can still brake to a stop (at a_dec) "
            "0.1 m before contact with an obstacle point or a person (Fox et al. 1997 admissible velocities; ours: "
            "the one-step horizon and the 0.6 m inflation do not stop a 2 m/s robot, whose stopping distance is "
            "1 m); false = released one-step test",
            released=False,
        ),
        ParamSpec(
            name="no_feasible",
            type="str",
            default="escape",
            choices=("escape", "rotate"),
            help="when no sample keeps the inflated margin (a person stepped into it): escape = the samples that "
            "could still brake to a stop 0.1 m before contact, scored by the clearance without the inflation "
            "(ours: keeps moving); rotate = "
            "stop and rotate in place toward the goal (released dwa.py, deterministic: with physical braking "
            "the stop and restart leave the robot far behind the target)",
            released="rotate",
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

    def _pursuit(
        self,
        per: Perception,
        end: FloatArray,
        dx: FloatArray,
        dy: FloatArray,
        dist: FloatArray,
        k: FloatArray,
        v: FloatArray | None,
    ) -> tuple[FloatArray, FloatArray]:
        """Heading cost and arrival speed toward a moving goal (``goal_motion=pursue``).

        The desired velocity at each end state is ``u = v_goal + k unit(goal - state)``
        (``k`` the arrival speed of the distance, ``v_goal`` the target's velocity while it
        is followed, else 0), capped at v_max; the heading cost is the angle between the
        heading and ``u`` (the bearing to the goal when ``v_goal = 0``, as the paper), the
        arrival speed is ``u`` projected on the heading (>= 0): a goal beside or behind the
        robot slows it down to turn instead of orbiting. Reversing samples (``v`` < 0, while
        giving way) are measured by their direction of travel."""
        assert self.context is not None
        vmax = self.context.robot.v_max_mps
        k = np.minimum(k, dist / self.p["pursuit_time_constant_s"])
        inv = np.where(dist > 1e-9, k / np.maximum(dist, 1e-9), 0.0)
        ux, uy = dx * inv, dy * inv
        if per.mode == "follow" and per.target_velocity is not None:
            ux = ux + float(per.target_velocity[0])
            uy = uy + float(per.target_velocity[1])
        n = np.hypot(ux, uy)
        scale = np.where(n > vmax, vmax / np.maximum(n, 1e-12), 1.0)
        ux, uy, n = ux * scale, uy * scale, n * scale
        flip = np.where(v < 0.0, np.pi, 0.0) if v is not None else 0.0  # reversing: the rear leads
        th = end[:, 2] + flip
        a = np.arctan2(uy, ux) - th
        head = np.abs((a + np.pi) % (2 * np.pi) - np.pi)
        head = np.where(n > 1e-6, head, 0.0)
        # projection on the current heading (the same for every w: a misaligned end state earns no speed)
        r = per.robot
        th0 = r.theta + flip
        v_ref = np.maximum(ux * np.cos(th0) + uy * np.sin(th0), 0.0)
        return head, v_ref

    def control(self, obs: Observation, per: Perception) -> ControlOutput:
        assert per.goal is not None and self.context is not None
        p = self.p
        r = obs.robot
        dt = obs.dt_s
        win = dynamic_window(r.v, r.w, self.context.robot, dt, p["window_includes_zero"], p["window_braking"])
        nw = window_counts(win, self._res_v, self._res_w)[1]
        V, W = sample_window(win, self._res_v, self._res_w)
        steps = max(1, round(p["horizon_s"] / dt))
        traj = rollouts(r.x, r.y, r.theta, V, W, dt, steps)
        centres, radii = obstacle_set(per, p["target_margin_m"] - p["obstacle_inflation_m"])
        margin_r, margin_i = self._radius, p["obstacle_inflation_m"]
        # state 0 is the robot's pose for every sample; with the one-step horizon, state 1 depends on v
        # only (every sample leaves along the current heading): clearances once per distinct position
        clear_now = float(clearances(traj[:1, :1, :2], centres, radii)[0, 0]) - margin_r - margin_i
        if steps == 1:
            c_fut = np.repeat(clearances(traj[::nw, 1:, :2], centres, radii), nw, axis=0)
        else:
            c_fut = clearances(traj[:, 1:, :2], centres, radii)
        clear = c_fut - margin_r - margin_i  # (S, steps): future states only
        rs = self.context.robot
        dec = window_decelerations(rs, p["window_braking"])[0]
        ok = feasible(clear, clear_now, p["escape_inside_margin"])
        # admissible velocities (Fox et al. 1997): after the sample's step the robot must still be able to
        # brake to a stop (at a_dec) ESCAPE_MARGIN_M before contact, the inflation aside
        stop = V * V / (2.0 * dec) + ESCAPE_MARGIN_M
        can_stop = None
        if p["obstacle_braking_check"]:
            # static points and people, without the target (it walks on: target_braking_check below)
            tgt = per.avoid_target and per.target_position is not None and radii.shape[0] > 0
            sc, sr = (centres[:-1], radii[:-1]) if tgt else (centres, radii)
            if not tgt:
                c_stat = c_fut
            elif steps == 1:
                c_stat = np.repeat(clearances(traj[::nw, 1:, :2], sc, sr), nw, axis=0)
            else:
                c_stat = clearances(traj[:, 1:, :2], sc, sr)
            can_stop = (c_stat - margin_r > stop[:, None]).all(axis=1)
            ok &= can_stop
        if p["target_braking_check"] and per.avoid_target and per.target_position is not None and ok.any():
            assert per.target_velocity is not None
            rho = per.target_radius + self._radius + p["target_margin_m"]
            tpos, tvel = per.target_position, np.asarray(per.target_velocity, float)
            # only the samples still admissible (the braking horizon is the whole window's)
            sub = np.flatnonzero(ok)
            vstop = float(np.abs(V).max(initial=0.0))
            cb = braking_clearance(traj[sub, -1], V[sub], W[sub], steps * dt, dt, dec, tpos, tvel, rho, vstop)
            now = float(math.hypot(r.x - tpos[0], r.y - tpos[1])) - rho
            okb = feasible(cb, now)
            if not okb.any():  # the target walks into wherever the robot stops: escape, farthest from it
                worst = cb.min(axis=1)
                okb = worst >= float(worst.max()) - 1e-9
            ok = np.zeros_like(ok)
            ok[sub[okb]] = True
        escaped = False
        if not ok.any() and p["no_feasible"] == "escape":
            # nothing keeps the inflated margin (a person stepped into it): a sample stays admissible
            # when, without the inflation, it could still brake to a stop before contact (its
            # stopping distance v^2 / 2 a_dec plus ESCAPE_MARGIN_M), scored by that clearance
            ok = (clear + margin_i > stop[:, None]).all(axis=1)
            escaped = bool(ok.any())
        if not ok.any():
            v, w = rotate_in_place(per, win, r.theta)
            return ControlOutput(v, w, np.array([[r.x, r.y]]), {"feasible": 0.0, "escape": 0.0})
        idx = np.flatnonzero(ok)
        end = traj[idx, -1]
        wp = waypoint(per)
        rev = p["give_way_reverse"] and per.give_way
        pursue = p["goal_motion"] == "pursue" and not per.give_way
        # released: 1 / max(clearance at the last state, 1e-6)
        c_obs = 1.0 / np.maximum(clear[idx, -1] + (margin_i if escaped else 0.0), 1e-6)
        # distance still to go: via the detour point, if any
        via = math.hypot(per.goal.x - wp[0], per.goal.y - wp[1])
        dx, dy = wp[0] - end[:, 0], wp[1] - end[:, 1]
        dist = np.hypot(dx, dy)
        k = np.minimum(rs.v_max_mps, np.sqrt(2.0 * dec * (dist + via)))
        speed = np.abs(V[idx]) if rev else V[idx]
        if pursue:
            c_head, v_ref = self._pursuit(per, end, dx, dy, dist, k, V[idx] if rev else None)
        else:
            c_head = heading_error(end, wp, V[idx] if rev else None)
            v_ref = k
        if p["velocity_cost"] == "max":
            c_vel = rs.v_max_mps - V[idx]
        else:
            c_vel = np.abs(speed - v_ref)
            if pursue and not rev:  # forward preference: reversing costs its speed twice (released v_max - v)
                c_vel = c_vel + np.maximum(-speed, 0.0)
        total = p["w_heading"] * minmax(c_head) + p["w_obstacle"] * minmax(c_obs) + p["w_velocity"] * minmax(c_vel)
        best = int(idx[int(np.argmin(total))])
        v, w = float(V[best]), float(W[best])
        if p["deadlock_recovery"] and abs(v) < 0.01 and abs(r.v) < 0.01:
            w = min(max(-self.context.robot.w_max_radps, win[2]), win[3])
        info = {"feasible": 0.0 if escaped else float(idx.size), "escape": float(escaped)}
        return ControlOutput(v, w, traj[best, :, :2].copy(), info)
