"""Pure pursuit of the following point, with braking for obstacles ahead.

A deliberately simple but sensible planner:

* following point: ``distance`` behind the target (or beside it, for side following),
  along the target's heading (atan2 of its velocity, held while it stands still);
* when the target is not visible: its last seen position extrapolated at its last seen
  velocity for at most ``search_horizon_s`` (the paper's common search baseline);
* control: turn toward the following point (``w = k_w * heading error``) and drive at
  ``v = k_v * distance * cos(heading error)``, forward only;
* braking: LiDAR returns inside the robot's swept corridor ahead scale ``v`` down
  linearly from ``brake_distance`` to zero at ``stop_distance``.
"""

from __future__ import annotations

import math

import numpy as np

from followbench.params import ParamSpec
from followbench.types import Command, Observation, PlanDebug, PlannerContext


class PursuitPlanner:
    name = "myplanner"
    version = "0.1.0"
    summary = "Pure pursuit of the following point with obstacle braking"
    params = (
        ParamSpec(name="k_v", type="float", default=1.0, low=0.1, high=5.0, help="speed gain (1/s)"),
        ParamSpec(name="k_w", type="float", default=2.0, low=0.1, high=10.0, help="turn gain (1/s)"),
        ParamSpec(
            name="brake_distance",
            type="float",
            default=1.2,
            low=0.1,
            high=5.0,
            help="start braking for obstacles this far ahead of the front bumper (m)",
        ),
        ParamSpec(
            name="stop_distance",
            type="float",
            default=0.25,
            low=0.0,
            high=2.0,
            help="stop for obstacles this close to the front bumper (m)",
        ),
        ParamSpec(
            name="search_horizon_s",
            type="float",
            default=2.0,
            low=0.0,
            high=10.0,
            help="extrapolate a lost target for at most this long (s)",
        ),
    )

    def __init__(
        self,
        k_v: float = 1.0,
        k_w: float = 2.0,
        brake_distance: float = 1.2,
        stop_distance: float = 0.25,
        search_horizon_s: float = 2.0,
    ) -> None:
        if stop_distance >= brake_distance:
            raise ValueError("stop_distance must be smaller than brake_distance")
        self.k_v, self.k_w = k_v, k_w
        self.brake_distance, self.stop_distance = brake_distance, stop_distance
        self.search_horizon_s = search_horizon_s

    def reset(self, context: PlannerContext, rng: np.random.Generator) -> None:
        self.ctx = context
        self.heading = 0.0
        self.last_seen: tuple[float, float, float, float, float] | None = None  # t, x, y, vx, vy

    def _goal(self, obs: Observation) -> tuple[float, float, str] | None:
        t = obs.target
        if t is not None:
            if math.hypot(t.vx, t.vy) > 0.05:
                self.heading = math.atan2(t.vy, t.vx)
            self.last_seen = (obs.t_s, t.x, t.y, t.vx, t.vy)
            tx, ty, mode = t.x, t.y, "follow"
        elif self.last_seen is not None:
            ts, x, y, vx, vy = self.last_seen
            dt = min(obs.t_s - ts, self.search_horizon_s)
            tx, ty, mode = x + vx * dt, y + vy * dt, "search"
            return tx, ty, mode  # head for the predicted target itself
        else:
            return None
        a = self.heading + obs.follow.angle_rad
        d = obs.follow.distance_m
        return tx + d * math.cos(a), ty + d * math.sin(a), mode

    def plan(self, obs: Observation) -> Command:
        goal = self._goal(obs)
        r = obs.robot
        if goal is None:
            return Command(v=0.0, w=0.0, debug=PlanDebug(mode="wait"))
        gx, gy, mode = goal
        dx, dy = gx - r.x, gy - r.y
        dist = math.hypot(dx, dy)
        err = (math.atan2(dy, dx) - r.theta + math.pi) % (2 * math.pi) - math.pi
        if dist < 0.15:  # at the following point: face the target's heading
            err = (self.heading - r.theta + math.pi) % (2 * math.pi) - math.pi
            v = 0.0
        else:
            v = max(0.0, self.k_v * dist * math.cos(err))
        v = min(v, self.ctx.robot.v_max_mps) * self._brake(obs)
        w = float(np.clip(self.k_w * err, -self.ctx.robot.w_max_radps, self.ctx.robot.w_max_radps))
        path = np.array([[r.x, r.y], [gx, gy]])
        return Command(v=v, w=w, debug=PlanDebug(mode=mode, path=path, goal=(gx, gy)))

    def _brake(self, obs: Observation) -> float:
        """Speed factor in [0, 1] from the scan points in the corridor ahead."""
        pts = obs.scan.points_robot()
        if pts.size == 0:
            return 1.0
        half_l = 0.5 * self.ctx.robot.length_m
        half_w = 0.5 * self.ctx.robot.width_m + 0.1
        ahead = (pts[:, 0] > half_l) & (np.abs(pts[:, 1]) < half_w)
        if obs.target is not None:  # the target itself is not an obstacle to brake for
            c, s = math.cos(obs.robot.theta), math.sin(obs.robot.theta)
            tx, ty = obs.target.x - obs.robot.x, obs.target.y - obs.robot.y
            tb = np.array([c * tx + s * ty, -s * tx + c * ty])
            ahead &= np.hypot(pts[:, 0] - tb[0], pts[:, 1] - tb[1]) > obs.target.radius + 0.15
        if not ahead.any():
            return 1.0
        gap = float(pts[ahead, 0].min()) - half_l
        return float(np.clip((gap - self.stop_distance) / (self.brake_distance - self.stop_distance), 0.0, 1.0))
