"""Adaptive timing of BSO-HFC: the reference speed from an incremental PID on the
following-distance error, and the knot spacing it implies (paper Alg. bsohfc:
``v_ref = IncrementalPID(d_t - d)``, ``dt = d_j / v_ref``; released
MedlarTea/follow-bench ``socialRPF/BSO_HFC_planner/bso_hfc_planner.py``, ``IncrementalPID``
and ``_compute_timing``, gains in ``bso_hfc_params.yaml``)."""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["AdaptiveTiming", "IncrementalPID", "TimingParams"]


class IncrementalPID:
    """The released incremental PID: each update adds
    ``kp (e - e1) + ki e dt + kd (e - 2 e1 + e2) / dt`` to the output (e1, e2: the previous
    two errors, zero at the start).

    Summed up, that output is the positional PID ``kp e + I + kd (e - e1) / dt`` with the
    integral ``I = sum ki e dt``, which is how it is computed here (the same numbers), so that
    anti-windup can act on the integral alone: ``i_min`` / ``i_max`` clamp ``I``
    (conditional integration). The release had no bound: after the robot lagged for a while
    the integral held the reference speed at its maximum long after it had caught up.
    """

    def __init__(self, kp: float, ki: float, kd: float, i_min: float = -math.inf, i_max: float = math.inf) -> None:
        self.kp, self.ki, self.kd = float(kp), float(ki), float(kd)
        self.i_min, self.i_max = float(i_min), float(i_max)
        self.reset()

    def reset(self) -> None:
        self.e1 = 0.0
        self.integral = 0.0
        self.output = 0.0

    def update(self, error: float, dt: float) -> float:
        dt = max(float(dt), 1e-6)
        e = float(error)
        self.integral = min(max(self.integral + self.ki * e * dt, self.i_min), self.i_max)
        self.output = self.kp * e + self.integral + self.kd * (e - self.e1) / dt
        self.e1 = e
        return self.output


@dataclass(frozen=True, slots=True, kw_only=True)
class TimingParams:
    """``v_ref`` nominal speed (m/s) the PID corrects, within [``v_min``, ``v_max``];
    gains; ``d_j_min``: the smallest control-point spacing used (m); ``anti_windup``: the
    PID's integral is kept within ``[v_min - v_ref, v_max - v_ref]``."""

    v_ref: float = 1.2
    v_min: float = 0.0
    v_max: float = 1.8
    kp: float = 16.0
    ki: float = 8.0
    kd: float = 2.0
    d_j_min: float = 0.15
    anti_windup: bool = True


class AdaptiveTiming:
    """``update(distance, desired, dt) -> v_ref``; ``knot_spacing(d_j, v_ref) -> dt``."""

    def __init__(self, params: TimingParams) -> None:
        self.params = p = params
        lo, hi = (p.v_min - p.v_ref, p.v_max - p.v_ref) if p.anti_windup else (-math.inf, math.inf)
        self.pid = IncrementalPID(p.kp, p.ki, p.kd, lo, hi)

    def reset(self) -> None:
        self.pid.reset()

    def update(self, distance_m: float, desired_m: float, dt_s: float) -> float:
        """Reference speed (m/s) for the current distance to the planning target."""
        p = self.params
        return min(max(p.v_ref + self.pid.update(distance_m - desired_m, dt_s), p.v_min), p.v_max)

    def knot_spacing(self, d_j_m: float, v_ref_mps: float) -> float:
        """``dt = max(d_j, d_j_min) / v_ref`` (s), v_ref floored at 1 mm/s (released)."""
        return max(d_j_m, self.params.d_j_min) / max(v_ref_mps, 1e-3)
