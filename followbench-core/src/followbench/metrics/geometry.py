"""Geometry and kinematics helpers shared by the metrics (all vectorised over samples).

Distances are *gaps* in metres: centre distance minus radii (``circumradius`` mode, the
paper's ``d_k = ||p_R - p_T|| - (r_R + r_T)``), or the exact distance from the robot's
rectangular footprint to the person's disk (``footprint`` mode); negative when
overlapping.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:  # pragma: no cover
    from followbench.episode import EpisodeLog

FloatArray = NDArray[np.float64]

DEFAULT_ROBOT_LENGTH_M = 0.70
DEFAULT_ROBOT_WIDTH_M = 0.55
DEFAULT_PERSON_RADIUS_M = 0.3
#: Half window (s) of the central difference that estimates the target's velocity when the
#: log does not record it (real-robot logs).
HEADING_HALF_WINDOW_S = 0.5


def robot_dims(log: EpisodeLog) -> tuple[float, float]:
    """(length, width) of the robot footprint in m: ``header["robot"]``, else
    ``header["world"]["robot"]``, else the paper's 0.70 x 0.55 m."""
    for spec in (log.header.get("robot"), (log.header.get("world") or {}).get("robot")):
        if isinstance(spec, dict) and "length_m" in spec and "width_m" in spec:
            return float(spec["length_m"]), float(spec["width_m"])
    return DEFAULT_ROBOT_LENGTH_M, DEFAULT_ROBOT_WIDTH_M


def circumradius(log: EpisodeLog) -> float:
    """Half the footprint diagonal, m (0.445 m for the paper's robot)."""
    length, width = robot_dims(log)
    return 0.5 * math.hypot(length, width)


def target_radius(log: EpisodeLog, override: float | None = None) -> float:
    """Target radius in m: ``override``, else ``header["target_radius_m"]``,
    ``header["target"]["radius"]``, ``header["world"]["target"]["radius"]``, else 0.3."""
    if override is not None:
        return float(override)
    h = log.header
    if h.get("target_radius_m") is not None:
        return float(h["target_radius_m"])
    for spec in (h.get("target"), (h.get("world") or {}).get("target")):
        if isinstance(spec, dict) and spec.get("radius") is not None:
            return float(spec["radius"])
    return DEFAULT_PERSON_RADIUS_M


def robot_disk_gap(
    pose: FloatArray, centres: FloatArray, radii: FloatArray | float, *, mode: str, length_m: float, width_m: float
) -> FloatArray:
    """Gap (m) between the robot and disks.

    ``pose`` (T, 3); ``centres`` (T, 2) or (T, H, 2); ``radii`` broadcastable to the
    result, shape (T,) or (T, H). NaN centres give NaN.
    """
    pose = np.asarray(pose, dtype=float)
    c = np.asarray(centres, dtype=float)
    extra = c.ndim - 2
    p = pose.reshape(pose.shape[:1] + (1,) * extra + (3,))
    dx = c[..., 0] - p[..., 0]
    dy = c[..., 1] - p[..., 1]
    if mode == "circumradius":
        return np.hypot(dx, dy) - (0.5 * math.hypot(length_m, width_m) + radii)
    if mode != "footprint":
        raise ValueError(f"unknown robot radius mode {mode!r}")
    cth, sth = np.cos(p[..., 2]), np.sin(p[..., 2])
    bx = cth * dx + sth * dy  # body frame
    by = -sth * dx + cth * dy
    qx = np.abs(bx) - 0.5 * length_m
    qy = np.abs(by) - 0.5 * width_m
    outside = np.hypot(np.maximum(qx, 0.0), np.maximum(qy, 0.0))
    inside = np.minimum(np.maximum(qx, qy), 0.0)
    return outside + inside - radii


def step_lengths(positions: FloatArray) -> FloatArray:
    """||p_k - p_{k-1}|| for k = 1 .. n, shape (n,), m."""
    return np.linalg.norm(np.diff(np.asarray(positions, dtype=float)[:, :2], axis=0), axis=1)


def executed_velocity_xy(log: EpisodeLog, heading: str = "chord") -> FloatArray:
    """Executed velocity vectors v_k (T, 2), m/s: ``robot_vel[k, 0]`` (the speed the robot
    drove over the step ending at sample k, after its limits) along

    * ``chord``: the chord heading of step k, ``theta_{k-1} + wrap(theta_k - theta_{k-1}) / 2``
      (the exact chord direction of a constant-(v, w) arc); for the initial sample, whose
      velocity is that of the step ending at it, ``theta_0 - w_0 dt / 2``;
    * ``post_step``: the heading after the step, ``theta_k`` (the released recorder:
      ``diff_to_omni(theta, velocity)`` of the object after ``ObjectBase.step``).
    """
    theta = np.asarray(log.robot_pose[:, 2], dtype=float)
    v = np.asarray(log.robot_vel[:, 0], dtype=float)
    if heading == "post_step":
        return np.column_stack((v * np.cos(theta), v * np.sin(theta)))
    if heading != "chord":
        raise ValueError(f"unknown velocity heading {heading!r}")
    head = theta.copy()
    head[:1] = theta[:1] - 0.5 * float(log.robot_vel[0, 1]) * log.dt_s
    if theta.shape[0] > 1:
        dth = (np.diff(theta) + np.pi) % (2.0 * np.pi) - np.pi
        head[1:] = theta[:-1] + 0.5 * dth
    return np.column_stack((v * np.cos(head), v * np.sin(head)))


def command_velocity_xy(log: EpisodeLog) -> FloatArray | None:
    """The planner's commands as omni velocities (n, 2), m/s, as the released code
    records them: ``cmd[k, 0]`` along the heading after step k (``theta_{k+1}``)."""
    if log.cmd is None:
        return None
    v = np.asarray(log.cmd[:, 0], dtype=float)
    theta = np.asarray(log.robot_pose[1:, 2], dtype=float)
    return np.column_stack((v * np.cos(theta), v * np.sin(theta)))


def target_heading(log: EpisodeLog, threshold_mps: float) -> FloatArray | None:
    """Target heading (T,), rad: ``atan2`` of its velocity, held while its speed is below
    ``threshold_mps`` (before it first moves: its first moving heading). The velocity is
    ``target_vel`` or, when not recorded, :func:`smoothed_velocity` of ``target_pos``.
    ``None`` when the target never moves."""
    pos = np.asarray(log.target_pos, dtype=float)
    if log.target_vel is not None:
        vel = np.asarray(log.target_vel, dtype=float)
    elif pos.shape[0] >= 2:
        vel = smoothed_velocity(pos, np.asarray(log.t_s, dtype=float))
    else:
        return None
    speed = np.hypot(vel[:, 0], vel[:, 1])
    moving = speed >= threshold_mps
    if not moving.any():
        return None
    raw = np.arctan2(vel[:, 1], vel[:, 0])
    idx = np.arange(raw.shape[0])
    last = np.maximum.accumulate(np.where(moving, idx, -1))
    last[last < 0] = int(np.argmax(moving))
    return raw[last]


def smoothed_velocity(pos: FloatArray, t: FloatArray, half_window_s: float = HEADING_HALF_WINDOW_S) -> FloatArray:
    """Velocity (T, 2) by the central difference ``(p_{k+m} - p_{k-m}) / (t_{k+m} - t_{k-m})``
    over about ``+- half_window_s`` (indices clipped at the ends): robust to tracker noise
    of a few centimetres, which a one-step difference turns into heading noise."""
    T = pos.shape[0]
    dt = float(np.median(np.diff(t)))
    m = max(1, round(half_window_s / dt))
    k = np.arange(T)
    hi, lo = np.minimum(k + m, T - 1), np.maximum(k - m, 0)
    return (pos[hi] - pos[lo]) / (t[hi] - t[lo])[:, None]


def wrap(a: Any) -> Any:
    """Wrap angles to [-pi, pi)."""
    return (np.asarray(a) + np.pi) % (2.0 * np.pi) - np.pi
