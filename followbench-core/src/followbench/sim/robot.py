"""Differential-drive base: command clipping to the actuator limits and exact unicycle
integration.

Units: v in m/s, w in rad/s, accelerations in m/s^2 and rad/s^2, dt in s.
"""

from __future__ import annotations

import math

from followbench.types import RobotSpec

__all__ = ["clip_command", "integrate", "reachable_range", "released_range"]


def reachable_range(prev: float, accel: float, decel: float, dt: float) -> tuple[float, float]:
    """Velocities reachable in ``dt`` from ``prev``: speeding up (away from zero) at most
    at ``accel``, slowing down (towards zero) at most at ``decel``. Crossing zero brakes
    first (at ``decel``) and then speeds up the other way (at ``accel``) for the rest of
    the step. Returns (lowest, highest)."""
    if prev >= 0.0:
        hi = prev + accel * dt
        t_stop = prev / decel
        lo = prev - decel * dt if t_stop >= dt else -accel * (dt - t_stop)
    else:
        lo = prev - accel * dt
        t_stop = -prev / decel
        hi = prev + decel * dt if t_stop >= dt else accel * (dt - t_stop)
    return lo, hi


def released_range(prev: float, accel: float, decel: float, dt: float, lo: float, hi: float) -> tuple[float, float]:
    """The authors' ``ObjectBase.get_vel_range`` (MedlarTea/follow-bench,
    ``ir-sim/irsim/world/object_base.py``) for one velocity component with box [lo, hi]:
    moving forward (``prev > 0``) anything in ``[prev - decel dt, prev + accel dt]`` (so a
    strong ``decel`` reverses through zero in one step), backward the mirror image, and
    exactly at rest the whole box. Returns (lowest, highest) within the box."""
    if prev > 0.0:
        return max(prev - decel * dt, lo), min(prev + accel * dt, hi)
    if prev < 0.0:
        return max(prev - accel * dt, lo), min(prev + decel * dt, hi)
    return lo, hi


def clip_command(
    v_cmd: float, w_cmd: float, v_prev: float, w_prev: float, spec: RobotSpec, dt: float
) -> tuple[float, float, bool]:
    """Clip a velocity command to the robot's velocity and acceleration limits.

    ``v`` is limited to ``[v_min_mps, v_max_mps]`` and to what is reachable from
    ``v_prev`` in ``dt`` (``a_max_mps2`` when speeding up, ``decel_max_mps2`` when braking,
    default ``a_max_mps2``); ``w`` to ``[-w_max_radps, w_max_radps]`` and to
    ``alpha_max_radps2`` (braking at ``alpha_decel_max_radps2``, default the same). With
    ``spec.limit_rule == "released"`` the reachable interval is the released
    :func:`released_range` instead of the physical :func:`reachable_range`. A non-finite
    command component becomes 0 (then clipped to what is reachable). Returns ``(v, w, clipped)``
    where ``clipped`` is true when either component differs from the command.
    """
    v_t = v_cmd if math.isfinite(v_cmd) else 0.0
    w_t = w_cmd if math.isfinite(w_cmd) else 0.0
    # min(max(x, lo), hi) written as comparisons (once per step: about 1 us less than the
    # builtins): max(x, lo) is lo if lo > x else x, min(x, hi) is hi if hi < x else x,
    # exactly what the builtins return (NaN included)
    v_min, v_max, w_max = spec.v_min_mps, spec.v_max_mps, spec.w_max_radps
    w_lo = -w_max
    if v_min > v_t:
        v_t = v_min
    if v_max < v_t:
        v_t = v_max
    if w_lo > w_t:
        w_t = w_lo
    if w_max < w_t:
        w_t = w_max
    a_max = spec.a_max_mps2
    decel = a_max if spec.decel_max_mps2 is None else spec.decel_max_mps2
    alpha = spec.alpha_max_radps2
    alpha_dec = alpha if spec.alpha_decel_max_radps2 is None else spec.alpha_decel_max_radps2
    if spec.limit_rule == "released":
        lo, hi = released_range(v_prev, a_max, decel, dt, v_min, v_max)
    else:
        lo, hi = reachable_range(v_prev, a_max, decel, dt)
    v = lo if lo > v_t else v_t
    if hi < v:
        v = hi
    if spec.limit_rule == "released":
        lo, hi = released_range(w_prev, alpha, alpha_dec, dt, w_lo, w_max)
    else:
        lo, hi = reachable_range(w_prev, alpha, alpha_dec, dt)
    w = lo if lo > w_t else w_t
    if hi < w:
        w = hi
    # The velocity box was applied first; keep it (the acceleration box may lie outside it
    # when v_prev itself was outside, e.g. after a spec change): the box wins.
    if v_min > v:
        v = v_min
    if v_max < v:
        v = v_max
    if w_lo > w:
        w = w_lo
    if w_max < w:
        w = w_max
    clipped = not (v == v_cmd and w == w_cmd)
    return v, w, clipped


def integrate(x: float, y: float, theta: float, v: float, w: float, dt: float) -> tuple[float, float, float]:
    """Exact unicycle motion over ``dt`` at constant ``(v, w)``: a circular arc of radius
    ``v / w`` when ``|w| > 1e-9`` rad/s, a straight line otherwise. The new heading is
    wrapped to ``[-pi, pi)``."""
    th1 = theta + w * dt
    if abs(w) > 1e-9:
        r = v / w
        x1 = x + r * (math.sin(th1) - math.sin(theta))
        y1 = y - r * (math.cos(th1) - math.cos(theta))
    else:
        x1 = x + v * dt * math.cos(theta)
        y1 = y + v * dt * math.sin(theta)
    return x1, y1, (th1 + math.pi) % (2.0 * math.pi) - math.pi
