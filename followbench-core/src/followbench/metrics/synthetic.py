"""Build small synthetic :class:`~followbench.episode.EpisodeLog` objects (tests, docs).

:func:`straight_following_log` is the canonical case: a target walking along +x at a
constant speed and a robot holding ``gap_m`` behind it (centre to centre).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from followbench.episode import EpisodeLog


def make_log(
    robot_xy: ArrayLike,
    target_xy: ArrayLike,
    *,
    dt_s: float = 0.1,
    robot_theta: ArrayLike | None = None,
    robot_v: ArrayLike | None = None,
    robot_w: ArrayLike | None = None,
    target_vel: ArrayLike | None = None,
    visible: ArrayLike | None = None,
    collision_kind: ArrayLike | None = None,
    humans_xy: ArrayLike | None = None,
    humans_radii: ArrayLike | None = None,
    cmd: ArrayLike | None = None,
    plan_time_s: ArrayLike | None = None,
    n_min_steps: int | None = None,
    max_steps: int | None = None,
    termination: str = "completed",
    follow: dict[str, Any] | None = None,
    record_collisions: bool = True,
    **header: Any,
) -> EpisodeLog:
    """An episode log from sample arrays (``T`` rows each).

    ``robot_theta`` defaults to the direction of motion (0 when still); ``robot_v`` to the
    speed from position differences; ``robot_w`` to 0; ``target_vel`` to the position
    difference. ``collision_kind`` (T,) ints 0 none / 1 obstacle / 2 human / 3 target sets
    ``collision``; ``humans_xy`` is (T, H, 2).
    """
    r = np.asarray(robot_xy, dtype=float)
    tp = np.asarray(target_xy, dtype=float)
    T = r.shape[0]
    t = dt_s * np.arange(T, dtype=np.float64)
    d = np.diff(r, axis=0, prepend=r[:1])
    if robot_theta is None:
        th = np.arctan2(d[:, 1], d[:, 0])
        th[0] = th[1] if T > 1 else 0.0
        still = np.hypot(d[:, 0], d[:, 1]) < 1e-12
        th[still & (np.arange(T) > 0)] = th[0]
    else:
        th = np.asarray(robot_theta, dtype=float)
    v = np.hypot(d[:, 0], d[:, 1]) / dt_s if robot_v is None else np.asarray(robot_v, dtype=float)
    if robot_v is None and T > 1:
        v[0] = v[1]
    w = np.zeros(T) if robot_w is None else np.asarray(robot_w, dtype=float)
    if target_vel is None:
        tv = np.diff(tp, axis=0, prepend=tp[:1]) / dt_s
        if T > 1:
            tv[0] = tv[1]
    else:
        tv = np.asarray(target_vel, dtype=float)
    hdr: dict[str, Any] = {
        "format": "followbench.episode",
        "version": 1,
        "dt_s": dt_s,
        "termination": termination,
        "error": None,
        "seed": 0,
        "follow": follow or {"mode": "back", "distance_m": 1.5, "side": "left"},
        "robot": {"length_m": 0.70, "width_m": 0.55},
        "n_min_steps": n_min_steps,
        "max_steps": max_steps,
        "source": "sim",
    }
    hdr.update(header)
    kw: dict[str, Any] = {}
    if visible is not None:
        kw["target_visible"] = np.asarray(visible, dtype=bool)
    if record_collisions:
        kind = np.zeros(T, np.int8) if collision_kind is None else np.asarray(collision_kind, np.int8)
        kw["collision"] = kind > 0
        kw["collision_kind"] = kind
        kw["collision_index"] = np.where(kind > 0, 0, -1).astype(np.int64)
    if humans_xy is not None:
        hx = np.asarray(humans_xy, dtype=float)
        H = hx.shape[1]
        kw["humans_pos"] = hx
        kw["humans_ids"] = np.arange(1, H + 1, dtype=np.int64)
        kw["humans_radii"] = np.full(H, 0.3) if humans_radii is None else np.asarray(humans_radii, dtype=float)
    if cmd is not None:
        kw["cmd"] = np.asarray(cmd, dtype=float)
    if plan_time_s is not None:
        kw["plan_time_s"] = np.asarray(plan_time_s, dtype=float)
    log = EpisodeLog(
        header=hdr,
        t_s=t,
        robot_pose=np.column_stack((r, th)),
        robot_vel=np.column_stack((v, w)),
        target_pos=tp,
        target_vel=tv,
        **kw,
    )
    log.validate("synthetic log")
    return log


def straight_following_log(
    n_steps: int = 100, *, gap_m: float = 1.5, speed_mps: float = 1.0, dt_s: float = 0.1, **kwargs: Any
) -> EpisodeLog:
    """A target walking along +x at ``speed_mps`` from (5, 10) and a robot ``gap_m`` behind
    it (centre to centre), facing it, for ``n_steps`` steps. ``kwargs`` go to :func:`make_log`."""
    T = n_steps + 1
    x = 5.0 + speed_mps * dt_s * np.arange(T)
    target = np.column_stack((x, np.full(T, 10.0)))
    robot = target - np.array([gap_m, 0.0])
    kwargs.setdefault("robot_theta", np.zeros(T))
    kwargs.setdefault("robot_v", np.full(T, speed_mps))
    kwargs.setdefault("visible", np.ones(T, bool))
    kwargs.setdefault("cmd", np.column_stack((np.full(n_steps, speed_mps), np.zeros(n_steps))))
    return make_log(robot, target, dt_s=dt_s, **kwargs)
