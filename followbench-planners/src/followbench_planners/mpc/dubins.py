"""Dubins curves: the shortest path of bounded curvature between two poses (Dubins 1957),
sampled at a fixed arc-length step.

The released MPC w/ Traj. (MedlarTea/follow-bench
``socialRPF/example/robot_person_following/rda_traj_planner_diff.py``) draws its reference
before the target's history fills with ``gctl.curve_generator().generate_curve('dubins',
[robot_pose, desired_pose], 0.1, 5)``: step 0.1 m, minimum turning radius 5 m. This is our
own: the six words (LSL, RSR, LSR, RSL, RLR, LRL) in the normalised form (radius 1, start at
the origin heading 0), the shortest feasible one, sampled analytically.
"""

from __future__ import annotations

import math

import numpy as np

from followbench.types import FloatArray

__all__ = ["dubins_length", "dubins_path"]

_WORDS = ("LSL", "RSR", "LSR", "RSL", "RLR", "LRL")


def _mod2pi(a: float) -> float:
    return a % (2.0 * math.pi)


def _words(alpha: float, beta: float, d: float) -> list[tuple[str, tuple[float, float, float]]]:
    """The feasible words and their three segment lengths (normalised: radius 1)."""
    sa, sb, ca, cb = math.sin(alpha), math.sin(beta), math.cos(alpha), math.cos(beta)
    cab = math.cos(alpha - beta)
    out: list[tuple[str, tuple[float, float, float]]] = []
    # LSL
    p2 = 2 + d * d - 2 * cab + 2 * d * (sa - sb)
    if p2 >= 0:
        tmp = math.atan2(cb - ca, d + sa - sb)
        out.append(("LSL", (_mod2pi(-alpha + tmp), math.sqrt(p2), _mod2pi(beta - tmp))))
    # RSR
    p2 = 2 + d * d - 2 * cab + 2 * d * (sb - sa)
    if p2 >= 0:
        tmp = math.atan2(ca - cb, d - sa + sb)
        out.append(("RSR", (_mod2pi(alpha - tmp), math.sqrt(p2), _mod2pi(-beta + tmp))))
    # LSR
    p2 = -2 + d * d + 2 * cab + 2 * d * (sa + sb)
    if p2 >= 0:
        p = math.sqrt(p2)
        tmp = math.atan2(-ca - cb, d + sa + sb) - math.atan2(-2.0, p)
        out.append(("LSR", (_mod2pi(-alpha + tmp), p, _mod2pi(-_mod2pi(beta) + tmp))))
    # RSL
    p2 = -2 + d * d + 2 * cab - 2 * d * (sa + sb)
    if p2 >= 0:
        p = math.sqrt(p2)
        tmp = math.atan2(ca + cb, d - sa - sb) - math.atan2(2.0, p)
        out.append(("RSL", (_mod2pi(alpha - tmp), p, _mod2pi(beta - tmp))))
    # RLR
    tmp = (6.0 - d * d + 2 * cab + 2 * d * (sa - sb)) / 8.0
    if abs(tmp) <= 1.0:
        p = _mod2pi(2 * math.pi - math.acos(tmp))
        t = _mod2pi(alpha - math.atan2(ca - cb, d - sa + sb) + p / 2.0)
        out.append(("RLR", (t, p, _mod2pi(alpha - beta - t + p))))
    # LRL
    tmp = (6.0 - d * d + 2 * cab + 2 * d * (sb - sa)) / 8.0
    if abs(tmp) <= 1.0:
        p = _mod2pi(2 * math.pi - math.acos(tmp))
        t = _mod2pi(-alpha - math.atan2(ca - cb, d + sa - sb) + p / 2.0)
        out.append(("LRL", (t, p, _mod2pi(_mod2pi(beta) - alpha - t + p))))
    return out


def _shortest(start: FloatArray, goal: FloatArray, radius: float) -> tuple[str, tuple[float, float, float]]:
    dx, dy = float(goal[0] - start[0]), float(goal[1] - start[1])
    D = math.hypot(dx, dy)
    d = D / radius
    theta = _mod2pi(math.atan2(dy, dx)) if D > 0 else 0.0
    alpha = _mod2pi(float(start[2]) - theta)
    beta = _mod2pi(float(goal[2]) - theta)
    words = _words(alpha, beta, d)
    return min(words, key=lambda w: sum(w[1]))


def dubins_length(start: FloatArray, goal: FloatArray, radius: float) -> float:
    """Length (m) of the shortest Dubins path from ``start`` to ``goal`` (x, y, theta)."""
    return radius * sum(_shortest(np.asarray(start, float), np.asarray(goal, float), radius)[1])


def dubins_path(start: FloatArray, goal: FloatArray, radius: float, step: float) -> FloatArray:
    """Poses (N, 3) along the shortest Dubins path from ``start`` to ``goal`` (x, y, theta),
    every ``step`` metres of arc length, both ends included (the goal last)."""
    s0 = np.asarray(start, float)
    g = np.asarray(goal, float)
    word, seg = _shortest(s0, g, radius)
    lengths = np.array(seg) * radius
    total = float(lengths.sum())
    n = max(math.floor(total / step), 0)
    s = np.append(np.arange(n + 1) * step, total) if total - n * step > 1e-9 else np.arange(n + 1) * step
    out = np.empty((s.shape[0], 3))
    # walk the three segments analytically; the poses at the segment ends are carried over
    x, y, th = float(s0[0]), float(s0[1]), float(s0[2])
    ends = np.concatenate([[0.0], np.cumsum(lengths)])
    for k, kind in enumerate(word):
        lo, hi = ends[k], ends[k + 1]
        sel = (s >= lo - 1e-12) & (s <= hi + 1e-12) if k == 2 else (s >= lo - 1e-12) & (s < hi)
        u = s[sel] - lo
        if kind == "S":
            out[sel, 0] = x + u * math.cos(th)
            out[sel, 1] = y + u * math.sin(th)
            out[sel, 2] = th
        else:
            sign = 1.0 if kind == "L" else -1.0
            phi = th + sign * u / radius
            out[sel, 0] = x + sign * radius * (np.sin(phi) - math.sin(th))
            out[sel, 1] = y - sign * radius * (np.cos(phi) - math.cos(th))
            out[sel, 2] = phi
        seg_len = hi - lo
        if kind == "S":
            x, y = x + seg_len * math.cos(th), y + seg_len * math.sin(th)
        else:
            sign = 1.0 if kind == "L" else -1.0
            th1 = th + sign * seg_len / radius
            x += sign * radius * (math.sin(th1) - math.sin(th))
            y -= sign * radius * (math.cos(th1) - math.cos(th))
            th = th1
    return out
