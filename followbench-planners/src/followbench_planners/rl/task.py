"""The follow task of the RL-based planner, in numpy (batched over states).

A state is the robot pose and the target's pose, ``(..., 6)`` arrays ``[rx, ry, rθ, hx,
hy, hψ]`` (m, m, rad). The task is defined in the target's (the human's) local frame, as
the paper's Appendix says ("we reformulate the follow task in a human-centered local frame
and define mode-dependent desired relative poses"): x along the target's heading ψ, y to
its left. The desired robot position in that frame is ``(-d, 0)`` for back following,
``(0, +d)`` for the left side, ``(0, -d)`` for the right side and ``(d, 0)`` in front.

:func:`follow_reward` is the per-step reward of the released follow task
(MedlarTea/follow-bench, ``socialRPF/follow_ahead_reaction/mcts/follow_task_utils.py``:
distance term, bearing term and the lon/lat/yaw shaping), the immediate reward of every
MCTS node and the reward the value networks are trained on. :func:`value_features` is the
value networks' input: the human-frame errors (``human_frame``, the paper's formulation,
the release's ``--rl_obs_mode task_error``) or the world-frame relative vector
(``world_frame``, the release's default ``relative_pose``). :func:`zone_margin` is the
released safety-zone test (``mcts/nodes.py``, ``close_to_human``): a circle of radius ``r``
whose centre is ``a`` ahead of the target.

Right-side following uses the left-side value networks on the mirrored state
(:func:`mirror_right`): the task is symmetric about the target's heading.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np

from followbench.types import FloatArray

__all__ = [
    "MODES",
    "MODE_OFFSET",
    "TaskMode",
    "ValueInput",
    "desired_local_point",
    "facing_penalty",
    "follow_reward",
    "local_errors",
    "mirror_right",
    "reward_of_errors",
    "task_mode",
    "value_features",
    "wrap",
    "zone_margin",
]

TaskMode = Literal["back", "left_side", "right_side", "front"]
ValueInput = Literal["human_frame", "world_frame"]
MODES: tuple[str, ...] = ("back", "left_side", "right_side", "front")
#: bearing of the desired robot position seen from the target, relative to its heading
MODE_OFFSET = {"front": 0.0, "back": math.pi, "left_side": 0.5 * math.pi, "right_side": -0.5 * math.pi}


def task_mode(mode: str, side: str | None) -> str:
    """The task mode of a followbench follow mode (``back``/``side``/``front``) and side."""
    if mode == "side":
        return "right_side" if side == "right" else "left_side"
    if mode not in ("back", "front"):
        raise ValueError(f"unknown follow mode {mode!r}")
    return mode


def wrap(a: FloatArray) -> FloatArray:
    """Angles wrapped to [-pi, pi)."""
    return (a + np.pi) % (2.0 * np.pi) - np.pi


def desired_local_point(mode: str, distance_m: float) -> tuple[float, float]:
    """The desired robot position in the target's frame (x ahead, y left), m."""
    d = float(distance_m)
    if mode == "back":
        return -d, 0.0
    if mode == "left_side":
        return 0.0, d
    if mode == "right_side":
        return 0.0, -d
    return d, 0.0


def local_errors(state: FloatArray, mode: str, distance_m: float) -> tuple[FloatArray, ...]:
    """``(distance, bearing error deg, lon_err, lat_err, yaw_err)`` of states ``(..., 6)``.

    ``distance``: robot-target centre distance (m); bearing error: |desired bearing - bearing
    of the robot seen from the target| (deg, [0, 180]); ``lon_err``/``lat_err``: the robot's
    position in the target frame minus the desired one (m); ``yaw_err``: robot heading minus
    target heading, wrapped (rad)."""
    rx, ry = state[..., 0] - state[..., 3], state[..., 1] - state[..., 4]
    psi = state[..., 5]
    c, s = np.cos(psi), np.sin(psi)
    lon = rx * c + ry * s
    lat = -rx * s + ry * c
    dlon, dlat = desired_local_point(mode, distance_m)
    dist = np.hypot(rx, ry)
    beta = np.arctan2(ry, rx)
    diff = np.abs(wrap(psi + MODE_OFFSET[mode] - beta)) * (180.0 / math.pi)
    yaw_err = wrap(state[..., 2] - psi)
    return dist, diff, lon - dlon, lat - dlat, yaw_err


def _distance_reward(dist: FloatArray, d: float) -> FloatArray:
    """The released distance term (``distance_reward``): 0.5 (0.5 - |dist - d|) in the band
    d +- 0.5 m, a linear fall-off outside it and -1 beyond [max(0.25, d - 1.25), d + 3.5]."""
    min_safe = max(0.25, d - 1.25)
    near_low = max(0.25, d - 0.5)
    near_high = d + 0.5
    far = d + 3.5
    out = np.zeros_like(dist)
    band = (dist >= near_low) & (dist <= near_high)
    out = np.where(band, 0.5 * (0.5 - np.abs(dist - d)), out)
    out = np.where((dist > min_safe) & (dist < near_low), dist - near_low, out)
    out = np.where((dist > near_high) & (dist <= far), -0.25 * (dist - near_low), out)
    return np.where((dist > far) | (dist < min_safe), -1.0, out)


def follow_reward(state: FloatArray, mode: str, distance_m: float) -> FloatArray:
    """The released follow-task reward of states ``(..., 6)`` (see the module docstring).

    ``r_d / 2 + 0.5 + (25 - bearing error deg) / 25`` plus the shaping: -0.2 min(|lon_err| /
    s, 2), -0.2 min(|lat_err| / s, 2), +0.08 (1 - min(|yaw_err| / (pi/2), 2)) with s = max(d,
    1); -0.55 min((n - dist) / n, 1.5) closer than n = max(0.5, d - 0.7); +0.25 inside the
    success box (|lon_err|, |lat_err| < 0.35 s, |dist - d| < 0.5, bearing error < 25 deg)."""
    return reward_of_errors(local_errors(state, mode, distance_m), distance_m)


def reward_of_errors(errors: tuple[FloatArray, ...], distance_m: float) -> FloatArray:
    """:func:`follow_reward` of :func:`local_errors` already computed."""
    d = float(distance_m)
    dist, diff, lon_err, lat_err, yaw_err = errors
    r_d = _distance_reward(dist, d) / 2.0 + 0.500000001
    r_o = (25.0 - diff) / 25.0
    scale = max(d, 1.0)
    shaping = -0.20 * np.minimum(np.abs(lon_err) / scale, 2.0)
    shaping -= 0.20 * np.minimum(np.abs(lat_err) / scale, 2.0)
    shaping += 0.08 * (1.0 - np.minimum(np.abs(yaw_err) / (0.5 * math.pi), 2.0))
    near = max(0.5, d - 0.7)
    shaping -= np.where(dist < near, 0.55 * np.minimum((near - dist) / near, 1.5), 0.0)
    ok = (np.abs(lon_err) < 0.35 * scale) & (np.abs(lat_err) < 0.35 * scale)
    ok &= (np.abs(dist - d) < 0.5) & (diff < 25.0)
    shaping += np.where(ok, 0.25, 0.0)
    out: FloatArray = r_d + r_o + shaping
    return out


def facing_penalty(
    rel_x: FloatArray,
    rel_y: FloatArray,
    theta: FloatArray,
    lon_err: FloatArray,
    lat_err: FloatArray,
    weight: float,
    range_m: float,
) -> FloatArray:
    """The heading term of the search (ours; the release has none): ``weight · |e| / π ·
    min(1, g / range_m)``, with ``e`` the bearing of the target seen from the robot (heading
    ``theta``, rad; ``rel_x``/``rel_y`` = robot minus target position, m) and ``g`` the robot's
    distance to its desired pose (the target-frame errors ``lon_err``/``lat_err``, m).

    The follow reward depends on the robot's heading only through its 0.08 yaw shaping, and the
    value networks (trained on a task whose robot steps in any direction) hardly at all, so a
    robot facing away from a target that walks off scores about the same whether it stands
    still or turns round: this term scores the turn the unicycle has to make before it can
    close the gap (and keeps the target ahead of a sensor with a limited field of view). It
    vanishes at the desired pose, where the yaw shaping aligns the robot with the target."""
    e = np.arctan2(-rel_y, -rel_x) - theta
    e = np.abs((e + np.pi) % (2.0 * np.pi) - np.pi)
    g = np.hypot(lon_err, lat_err)
    out: FloatArray = (weight / math.pi) * e * np.minimum(g / range_m, 1.0)
    return out


def mirror_right(state: FloatArray) -> FloatArray:
    """States ``(..., 6)`` reflected about the target's heading axis: right-side following
    becomes left-side following (same errors with the lateral sign flipped)."""
    psi = state[..., 5]
    c2, s2 = np.cos(2.0 * psi), np.sin(2.0 * psi)
    rx, ry = state[..., 0] - state[..., 3], state[..., 1] - state[..., 4]
    out = np.array(state, dtype=float, copy=True)
    out[..., 0] = state[..., 3] + c2 * rx + s2 * ry
    out[..., 1] = state[..., 4] + s2 * rx - c2 * ry
    out[..., 2] = 2.0 * psi - state[..., 2]
    return out


def value_features(state: FloatArray, mode: str, distance_m: float, kind: str) -> FloatArray:
    """The value networks' input ``(..., 3)`` (float64).

    ``human_frame``: ``[lon_err, lat_err, yaw_err]`` (the paper's human-centred frame, the
    release's ``task_error``); ``world_frame``: ``[rx - hx, ry - hy, yaw_err]`` (the
    release's default ``relative_pose``, which is not invariant to the target's heading).
    """
    yaw_err = wrap(state[..., 2] - state[..., 5])
    if kind == "world_frame":
        return np.stack((state[..., 0] - state[..., 3], state[..., 1] - state[..., 4], yaw_err), axis=-1)
    _, _, lon_err, lat_err, _ = local_errors(state, mode, distance_m)
    return np.stack((lon_err, lat_err, yaw_err), axis=-1)


def zone_margin(state: FloatArray, r_m: float, a_m: float) -> FloatArray:
    """Distance (m) of the robot outside the zone around the target: a circle of radius
    ``r_m`` centred ``a_m`` ahead of the target (released ``close_to_human``: the robot is
    inside when its distance is at most the circle's boundary distance along its bearing).
    Negative inside. ``r_m > a_m`` (the target is inside its own zone)."""
    rx, ry = state[..., 0] - state[..., 3], state[..., 1] - state[..., 4]
    alpha = np.arctan2(ry, rx) - state[..., 5]
    c, s = np.cos(alpha), np.sin(alpha)
    boundary = a_m * c + np.sqrt(r_m * r_m - (a_m * s) ** 2)
    out: FloatArray = np.hypot(rx, ry) - boundary
    return out
