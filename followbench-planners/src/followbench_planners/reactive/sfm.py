"""SFM planner: social-force person following (Ferrer et al. 2017; paper Alg. sfm).

Per step, with the goal ``p_G`` (following pose, or the search goal)::

    u_des = v_max * unit(p_G - p_R)          if |p_G - p_R| > reach_dist, else 0
    F_a   = eta_trk * (u_des - v_R)                                  (CalAttractive)
    F_i   = sum_h eta_ha * exp((eta_safe - d_h) / eta_hb) * n_h      (CalInteraction)
    F_r   = sum_o eta_sa * exp((eta_safe - d_o) / eta_sb) * n_o,  d_o < eta_cut  (CalRepulsive)
    u     = v_R + (eta_wa F_a + eta_wr (F_i + F_r)) * dt,  clipped to |u| <= v_max

``v_R`` is the robot's current velocity as a vector (m/s), ``d`` a distance (m) and ``n``
the unit vector from the human/obstacle to the robot. Humans are their centres; obstacles
are the DBSCAN rectangles of the scan (eps 0.5, min_samples 3 as released), and ``d_o``
is the distance to the rectangle's boundary (the paper's "EDT readout"; the released code
used the rectangle centre: ``obstacle_distance=centre``).

The holonomic ``u`` is turned into (v, w) for the differential drive by a heading
controller (:func:`~followbench_planners.common.base.omni_to_diff`, like the released
``omni_to_diff(theta, u, w_max=2.0)``): ``w = clip(dtheta / 0.2 s, +-w_max)``,
``v = |u| cos(dtheta)`` clipped at 0.

Released defect fixed: the obstacle directions were divided by the Frobenius norm of the
whole (K, 2) matrix, so with several obstacles every repulsion was shrunk by about
sqrt(K); here each direction is normalised on its own (``released_normalisation=true``
restores the released behaviour).
"""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np

from followbench.params import ParamSpec
from followbench.types import FloatArray, Observation
from followbench_planners.common.base import (
    CLUSTER_PARAMS,
    COMMON_PARAMS,
    ControlOutput,
    FollowingPlanner,
    Perception,
    omni_to_diff,
)
from followbench_planners.common.perception import rectangle_distances

__all__ = ["SFMPlanner", "social_forces"]

_T = "paper Tab. appendixHyperparams (SFM)"


def social_forces(
    p: FloatArray,
    v: FloatArray,
    goal: FloatArray,
    humans: FloatArray,
    obs_points: FloatArray,
    obs_dist: FloatArray,
    *,
    v_max: float,
    eta_trk: float,
    eta_sa: float,
    eta_sb: float,
    eta_ha: float,
    eta_hb: float,
    eta_cut: float,
    eta_safe: float,
    reach_dist: float,
    released_normalisation: bool = False,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The three forces (each (2,), m/s^2) at robot position ``p`` with velocity ``v``.

    ``humans`` (N, 2) centres; ``obs_points`` (K, 2) the obstacle point each repulsion
    comes from (closest boundary point or centre) at distances ``obs_dist`` (K,).
    """
    px, py = float(p[0]), float(p[1])
    gx, gy = float(goal[0]) - px, float(goal[1]) - py
    dist_g = math.hypot(gx, gy)
    if dist_g > reach_dist:
        ux, uy = gx * (v_max / dist_g), gy * (v_max / dist_g)
    else:
        ux = uy = 0.0
    f_a = np.array([eta_trk * (ux - float(v[0])), eta_trk * (uy - float(v[1]))])
    # each force: the relative vectors (M, 2), one exp of the distances, one (M,) @ (M, 2)
    # product; a dozen tiny-array numpy calls (~0.5-1 us each) in all
    if humans.shape[0]:
        rel = p - humans
        d = np.hypot(rel[:, 0], rel[:, 1])
        mag = np.exp((eta_safe - d) / eta_hb)
        mag *= eta_ha
        mag /= np.maximum(d, 1e-9)
        f_i = mag @ rel
    else:
        f_i = np.zeros(2)
    f_r = np.zeros(2)
    if 0 < obs_points.shape[0] <= _SCALAR_MAX_OBSTACLES and not released_normalisation:
        # a scan's handful of rectangles: plain floats beat ~10 numpy calls (measured 2.5 vs 7 us for 5)
        fx = fy = 0.0
        exp, hypot = math.exp, math.hypot
        for (ox, oy), d in zip(obs_points.tolist(), obs_dist.tolist()):
            if d < eta_cut:
                rx, ry = px - ox, py - oy
                m = eta_sa * exp((eta_safe - d) / eta_sb) / max(hypot(rx, ry), 1e-9)
                fx += m * rx
                fy += m * ry
        f_r = np.array([fx, fy])
    elif obs_points.shape[0]:
        if float(obs_dist.max()) >= eta_cut:
            near = obs_dist < eta_cut
            obs_points, obs_dist = obs_points[near], obs_dist[near]
        if obs_dist.shape[0]:
            rel = p - obs_points
            mag = np.exp((eta_safe - obs_dist) / eta_sb)
            mag *= eta_sa
            if released_normalisation:
                mag /= max(float(np.linalg.norm(rel)), 1e-9)
            else:
                mag /= np.maximum(np.hypot(rel[:, 0], rel[:, 1]), 1e-9)
            f_r = mag @ rel
    return f_a, f_i, f_r


class SFMPlanner(FollowingPlanner):
    """Social-force follower (Ferrer et al. 2017; paper Alg. sfm)."""

    name: ClassVar[str] = "sfm"
    version: ClassVar[int] = 1
    summary: ClassVar[str] = "Social-force follower (Ferrer et al. 2017)"
    uses_clusters: ClassVar[bool] = True
    params: ClassVar[tuple[ParamSpec, ...]] = (
        *COMMON_PARAMS,
        *CLUSTER_PARAMS,
        ParamSpec(
            name="v_max",
            type="float",
            default=3.0,
            low=0.0,
            high=10.0,
            help=f"m/s; desired speed and speed limit after normalisation ({_T}); the robot clips at 1.5",
        ),
        ParamSpec(
            name="eta_trk",
            type="float",
            default=1.3,
            low=0.0,
            high=100.0,
            help=f"goal-velocity coupling gain of CalAttractive ({_T})",
        ),
        ParamSpec(
            name="eta_sa",
            type="float",
            default=10.0,
            low=0.0,
            high=1000.0,
            help=f"m/s^2; obstacle repulsion amplitude ({_T})",
        ),
        ParamSpec(
            name="eta_sb", type="float", default=0.5, low=1e-3, high=100.0, help=f"m; obstacle repulsion decay ({_T})"
        ),
        ParamSpec(
            name="eta_ha",
            type="float",
            default=7.0,
            low=0.0,
            high=1000.0,
            help=f"m/s^2; human repulsion amplitude ({_T})",
        ),
        ParamSpec(
            name="eta_hb", type="float", default=0.5, low=1e-3, high=100.0, help=f"m; human repulsion decay ({_T})"
        ),
        ParamSpec(
            name="eta_cut",
            type="float",
            default=5.0,
            low=0.0,
            high=100.0,
            help=f"m; obstacles farther than this exert no force ({_T}; released avoid_dis)",
        ),
        ParamSpec(
            name="eta_safe",
            type="float",
            default=0.3,
            low=0.0,
            high=10.0,
            help=f"m; clearance scale in both repulsions ({_T})",
        ),
        ParamSpec(
            name="eta_wa", type="float", default=1.0, low=0.0, high=100.0, help=f"weight of the attractive force ({_T})"
        ),
        ParamSpec(
            name="eta_wr",
            type="float",
            default=1.0,
            low=0.0,
            high=100.0,
            help=f"weight of the interaction + repulsive forces ({_T})",
        ),
        ParamSpec(
            name="reach_dist_m",
            type="float",
            default=0.7,
            low=0.0,
            high=5.0,
            help="m; no attraction within this of the goal (released: 2 x robot radius, sfm.py reach_dis)",
        ),
        ParamSpec(
            name="obstacle_distance",
            type="str",
            default="surface",
            choices=("surface", "centre"),
            help="distance to an obstacle rectangle: boundary (paper's EDT readout) or centre (released)",
            released="centre",
        ),
        ParamSpec(
            name="released_normalisation",
            type="bool",
            default=False,
            help="divide obstacle directions by the norm of the whole matrix, as the released sfm.py (a bug)",
            released=True,
        ),
        ParamSpec(
            name="heading_w_max_radps",
            type="float",
            default=2.0,
            low=0.01,
            high=20.0,
            help="rad/s; turn-rate limit of the omni->diff heading controller (released omni_to_diff w_max=2)",
        ),
        ParamSpec(
            name="heading_time_constant_s",
            type="float",
            default=0.2,
            low=0.01,
            high=10.0,
            help="s; w = heading error / this (irsim omni_to_diff guarantee_time 0.2)",
        ),
        ParamSpec(
            name="reverse",
            type="str",
            default="give_way",
            choices=("never", "give_way", "always"),
            help="omni->diff drives backwards when u points behind the robot (|dtheta| > 90 deg): never (released "
            "omni_to_diff, turns in place), only while giving way to the approaching target (ours), or always",
            released="never",
        ),
    )

    def control(self, obs: Observation, per: Perception) -> ControlOutput:
        assert per.goal is not None and self.context is not None
        p = self.p
        r = obs.robot
        pos = np.array([r.x, r.y])
        vx, vy = r.v * math.cos(r.theta), r.v * math.sin(r.theta)
        ob = per.obstacles
        if ob is not None and len(ob):
            if p["obstacle_distance"] == "surface":
                od, opts = rectangle_distances(pos, ob.polygons)  # the extractor's obstacles are rectangles
                if float(od.min()) <= 0.0:  # inside a rectangle: push away from its centre
                    opts = np.where((od <= 0.0)[:, None], ob.centres, opts)
            else:
                opts = ob.centres
                od = np.hypot(opts[:, 0] - r.x, opts[:, 1] - r.y)
        else:
            opts, od = _NO_POINTS, _NO_DIST
        humans = per.humans.positions  # avoid_people(per)'s centres, without its radii
        if per.avoid_target and per.target_position is not None:
            humans = np.concatenate((humans, per.target_position[None, :]))  # the target is one of them
        goal = per.waypoint if per.waypoint is not None else per.goal.position
        f_a, f_i, f_r = social_forces(
            pos,
            np.array([vx, vy]),
            goal,
            humans,
            opts,
            od,
            v_max=p["v_max"],
            eta_trk=p["eta_trk"],
            eta_sa=p["eta_sa"],
            eta_sb=p["eta_sb"],
            eta_ha=p["eta_ha"],
            eta_hb=p["eta_hb"],
            eta_cut=p["eta_cut"],
            eta_safe=p["eta_safe"],
            reach_dist=p["reach_dist_m"],
            released_normalisation=p["released_normalisation"],
        )
        dt, wa, wr = obs.dt_s, p["eta_wa"], p["eta_wr"]
        ux = vx + (wa * float(f_a[0]) + wr * (float(f_i[0]) + float(f_r[0]))) * dt
        uy = vy + (wa * float(f_a[1]) + wr * (float(f_i[1]) + float(f_r[1]))) * dt
        s = math.hypot(ux, uy)
        if s > p["v_max"]:
            ux, uy = ux * (p["v_max"] / s), uy * (p["v_max"] / s)
        w_max = min(p["heading_w_max_radps"], self.context.robot.w_max_radps)
        rev = p["reverse"] == "always" or (p["reverse"] == "give_way" and per.give_way)
        v, w = omni_to_diff(r.theta, ux, uy, w_max, p["heading_time_constant_s"], reverse=rev)
        # planned path: 2 s straight-line extrapolation of u (as the released sfm.py)
        k = _steps_s(dt)
        path = np.empty((k.shape[0], 2))
        path[:, 0] = r.x + k * ux
        path[:, 1] = r.y + k * uy
        return ControlOutput(
            v,
            w,
            path,
            {
                "f_a": math.hypot(f_a[0], f_a[1]),
                "f_i": math.hypot(f_i[0], f_i[1]),
                "f_r": math.hypot(f_r[0], f_r[1]),
            },
        )


#: Up to this many obstacles the repulsion is summed in Python floats (see social_forces).
_SCALAR_MAX_OBSTACLES = 8
_NO_POINTS = np.zeros((0, 2))
_NO_DIST = np.zeros(0)
_STEPS_S: dict[float, FloatArray] = {}


def _steps_s(dt: float) -> FloatArray:
    """Times 0, dt, ..., 19 dt (s) of the 20-point planned path (cached per dt)."""
    k = _STEPS_S.get(dt)
    if k is None:
        k = _STEPS_S[dt] = np.arange(20, dtype=np.float64) * dt
    return k
