"""The following goal: where the robot should be relative to the target.

Paper (Algs. sfm/dwa/mpc): ``p_G = p_T - d [cos(theta), sin(theta)]`` with ``theta`` the
target's heading, i.e. the goal is ``d`` behind the target *along its heading* for back
following, ``d`` to its left/right for side following. The target heading is the atan2 of
its (filtered) velocity, held while it is slower than 0.01 m/s (released
``getTargetPersonState``).

The released ``getRobotGoal`` (MedlarTea/follow-bench,
``socialRPF/example/robot_person_following/*_planner_diff.py``) differs:

* back: ``target - d * unit(target - robot)``: the goal lies on the robot-target line,
  wherever the target is heading. Kept as ``variant="released"``.
* left/right side: the requested side *or the other one if it is closer* to the robot,
  re-decided every step with no hysteresis (the side can flip-flop). Kept as
  ``variant="released"``; the paper variant keeps the requested side.

``side="adaptive"`` (FollowConfig) implements adaptive side selection that avoids
obstructing the target (Hu et al. 2013; Sekiguchi et al. 2021): keep the current side
unless its pose is blocked (an obstacle point or a human within ``clearance_m`` of it)
while the other side is free, or the robot is closer to the other side's pose by more than
``hysteresis_m``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
import numpy.typing as npt

from followbench.types import FloatArray, FollowConfig, People, wrap_angle

__all__ = ["FollowGoal", "FollowGoalSelector", "GoalVariant", "TargetDetour", "TargetHeading"]

GoalVariant = Literal["paper", "released"]


@dataclass(frozen=True, slots=True)
class FollowGoal:
    """A goal pose (m, m, rad) and, for side following, the side it is on."""

    x: float
    y: float
    theta: float
    side: str | None = None

    @property
    def position(self) -> FloatArray:
        return np.array([self.x, self.y])


class TargetHeading:
    """Target heading from its velocity: ``atan2(vy, vx)``, held while the speed is below
    ``min_speed_mps`` (released: 0.01 m/s). Before any motion the heading defaults to
    the bearing robot -> target (the best guess of where it faces away from us)."""

    def __init__(self, min_speed_mps: float = 0.01) -> None:
        self.min_speed_mps = float(min_speed_mps)
        self.value: float | None = None

    def reset(self) -> None:
        self.value = None

    def update(self, velocity: FloatArray, fallback: float) -> float:
        vx, vy = float(velocity[0]), float(velocity[1])
        if math.hypot(vx, vy) >= self.min_speed_mps:
            self.value = math.atan2(vy, vx)
        elif self.value is None:
            self.value = fallback
        return self.value


class FollowGoalSelector:
    """Computes the following pose for a :class:`~followbench.types.FollowConfig`.

    ``variant``: ``paper`` (theta-based pose, fixed side) or ``released`` (see module
    docstring). ``clearance_m``: a side pose closer than this to an obstacle point or a
    human centre counts as blocked (adaptive side; default 0.445 + 0.3 m = robot
    circumradius + human radius). ``hysteresis_m``: how much closer the other side must be
    before an adaptive switch.
    """

    def __init__(
        self,
        config: FollowConfig,
        variant: GoalVariant = "paper",
        clearance_m: float = 0.745,
        hysteresis_m: float = 0.5,
    ) -> None:
        self.config = config
        self.variant: GoalVariant = variant
        self.clearance_m = float(clearance_m)
        self.hysteresis_m = float(hysteresis_m)
        self.side: str | None = None if config.side == "adaptive" else config.side

    def reset(self, config: FollowConfig | None = None) -> None:
        if config is not None:
            self.config = config
        self.side = None if self.config.side == "adaptive" else self.config.side

    # ------------------------------------------------------------------ geometry

    @staticmethod
    def side_pose(target: FloatArray, heading: float, distance: float, side: str) -> FloatArray:
        """(x, y) of the pose ``distance`` to the target's ``side`` (left = +pi/2)."""
        a = heading + (0.5 * math.pi if side == "left" else -0.5 * math.pi)
        return np.array([target[0] + distance * math.cos(a), target[1] + distance * math.sin(a)])

    @staticmethod
    def _blocked(p: FloatArray, points: FloatArray | None, humans: People | None, clearance: float) -> bool:
        if points is not None and points.shape[0] and float(((points - p) ** 2).sum(axis=1).min()) < clearance**2:
            return True
        if humans is not None and len(humans):
            d = np.hypot(*(np.asarray(humans.positions) - p).T) - np.asarray(humans.radii)
            if float(d.min()) < clearance - 0.3:
                return True
        return False

    def _choose_side(
        self,
        target: FloatArray,
        heading: float,
        robot: FloatArray,
        distance: float,
        points: FloatArray | None,
        humans: People | None,
    ) -> str:
        cfg = self.config
        left = self.side_pose(target, heading, distance, "left")
        right = self.side_pose(target, heading, distance, "right")
        dl = float(np.hypot(*(robot - left)))
        dr = float(np.hypot(*(robot - right)))
        if cfg.side != "adaptive":
            if self.variant == "released":
                if cfg.side == "left":
                    return "left" if dl <= dr else "right"
                return "right" if dl >= dr else "left"
            return cfg.side
        # adaptive (Hu et al. 2013; Sekiguchi et al. 2021), with hysteresis
        if self.side is None:
            self.side = "left" if dl <= dr else "right"
        cur, other = (self.side, "right" if self.side == "left" else "left")
        p_cur, p_other = (left, right) if cur == "left" else (right, left)
        d_cur, d_other = (dl, dr) if cur == "left" else (dr, dl)
        cur_blocked = self._blocked(p_cur, points, humans, self.clearance_m)
        other_blocked = self._blocked(p_other, points, humans, self.clearance_m)
        if (cur_blocked and not other_blocked) or (d_other + self.hysteresis_m < d_cur and not other_blocked):
            self.side = other
        return self.side

    # ------------------------------------------------------------------ API

    def goal(
        self,
        target: FloatArray,
        heading: float,
        robot: FloatArray,
        *,
        distance: float | None = None,
        points: FloatArray | None = None,
        humans: People | None = None,
    ) -> FollowGoal:
        """The following pose for a target at ``target`` (x, y) heading ``heading`` (rad),
        the robot at ``robot`` (x, y). ``points``/``humans`` are used by adaptive side
        selection only."""
        cfg = self.config
        d = cfg.distance_m if distance is None else float(distance)
        tx, ty = float(target[0]), float(target[1])
        if cfg.mode == "back":
            if self.variant == "released":
                a = math.atan2(ty - float(robot[1]), tx - float(robot[0]))
                return FollowGoal(tx - d * math.cos(a), ty - d * math.sin(a), a)
            return FollowGoal(tx - d * math.cos(heading), ty - d * math.sin(heading), wrap_angle(heading))
        if cfg.mode == "front":
            return FollowGoal(tx + d * math.cos(heading), ty + d * math.sin(heading), wrap_angle(heading))
        side = self._choose_side(np.array([tx, ty]), heading, np.asarray(robot, float), d, points, humans)
        p = self.side_pose(np.array([tx, ty]), heading, d, side)
        return FollowGoal(float(p[0]), float(p[1]), wrap_angle(heading), side)

    def goal_trajectory(
        self, targets: FloatArray, headings: FloatArray | float, robot: FloatArray, *, distance: float | None = None
    ) -> FloatArray:
        """Following poses (H, 3) for a predicted target trajectory ``targets`` (H, 2)
        with ``headings`` (H,) or one heading. Uses the side chosen by the last
        :meth:`goal` call (call that first for adaptive side following)."""
        cfg = self.config
        d = cfg.distance_m if distance is None else float(distance)
        t = np.asarray(targets, float).reshape(-1, 2)
        h = np.broadcast_to(np.asarray(headings, float), (t.shape[0],))
        if cfg.mode == "back" and self.variant == "released":
            a = np.arctan2(t[:, 1] - robot[1], t[:, 0] - robot[0])
            return np.column_stack((t[:, 0] - d * np.cos(a), t[:, 1] - d * np.sin(a), a))
        if cfg.mode == "back":
            off = h + math.pi
        elif cfg.mode == "front":
            off = h
        else:
            side = self.side or (cfg.side if cfg.side != "adaptive" else "left")
            off = h + (0.5 * math.pi if side == "left" else -0.5 * math.pi)
        return np.column_stack((t[:, 0] + d * np.cos(off), t[:, 1] + d * np.sin(off), h))


class TargetDetour:
    """A via point that keeps the way to the goal from leading through the target.

    The following pose can lie on the far side of the target: back following when the
    target turns round and walks toward the robot (U-turn, back-and-forth, L-turns), side
    following when the pose swings round a turning target. Driving straight at it means
    driving through the person, who does not yield. With ``radius`` the clearance to keep
    (robot circumradius + target radius + margin) and ``r = radius + pass_margin_m``:

    * **sidestep**: the target walks toward the robot (speed >= ``min_speed_mps``) and will
      pass within ``radius`` of it in the next ``horizon_s``, or the way to the goal is
      blocked while it approaches: the via point is abeam of the robot, ``r`` (or the
      robot's present offset, if larger) to the side of the target's path, so the robot
      steps out of the way and waits for the target to pass;
    * **round**: the segment robot -> goal passes within ``radius`` of the target (which is
      not approaching): the via point is beside the target, ``r`` from its centre,
      perpendicular to the robot -> goal line;
    * otherwise the goal itself (``None``).

    The side is the one the robot is already on (ties: left), kept while the same kind of
    detour lasts, so the robot does not dither when it is exactly in line.

    **Clear side** (``clearance_m`` > 0, and obstacle ``points`` given to :meth:`waypoint`): a
    via point with an obstacle point within ``clearance_m`` of it, or of the straight way from the
    robot to it, is blocked; the detour then takes the other side if that one is clear (when a
    kind of detour starts, and later whenever the kept side becomes blocked and the other is
    clear), and keeps its side when both or neither are. ``clearance_m`` = 0 (the default): the
    robot's side, obstacles unseen.

    **Give way** (``give_way_horizon_s`` > 0): while sidestepping, the via point also moves
    back along the target's path by ``speed * give_way_horizon_s`` (aside and away), and
    :attr:`give_way` is set, so that the control laws may reverse; :attr:`closing` is set when
    the target's predicted path passes within ``radius`` of the robot within that horizon.

    **Turn rate** (``turn_rate``, default true): the prediction (:meth:`predict`) walks on at the
    target's speed and at its turn rate :attr:`omega`, the change of its velocity heading over the
    last step (``step_s``, the 0.1 s control period) while it walks at >= ``min_speed_mps``; a
    change faster than ``max_turn_rate_radps`` (a reversal through near-standstill) counts as 0.
    The straight-line closest approach is checked first, so the turn only adds alarms: a target that
    curves toward the robot (L-turns, figure-eight in side following). ``turn_rate=False`` is the
    straight line alone.
    """

    def __init__(
        self,
        pass_margin_m: float = 0.3,
        horizon_s: float = 2.0,
        min_speed_mps: float = 0.1,
        give_way_horizon_s: float = 0.0,
        turn_rate: bool = True,
        step_s: float = 0.1,
        max_turn_rate_radps: float = 1.5,
        clearance_m: float = 0.0,
    ) -> None:
        self.pass_margin_m = float(pass_margin_m)
        self.clearance_m = float(clearance_m)
        self.horizon_s = float(horizon_s)
        self.min_speed_mps = float(min_speed_mps)
        self.give_way_horizon_s = float(give_way_horizon_s)
        self.turn_rate = bool(turn_rate)
        self.step_s = float(step_s)
        self.max_turn_rate_radps = float(max_turn_rate_radps)
        self._heading: float | None = None
        #: The target's turn rate (rad/s) estimated from its last two velocity headings (0 with ``turn_rate=False``).
        self.omega: float = 0.0
        self.kind: str | None = None
        self.side: float = 1.0
        #: Set by :meth:`waypoint`: the target's predicted path passes within ``radius`` of the robot
        #: within ``give_way_horizon_s`` (the robot has to get out of its way, backwards if need be).
        self.give_way: bool = False
        #: The straight-line closest-approach part of ``give_way`` alone (not the sidestep).
        self.closing: bool = False

    def reset(self) -> None:
        self.kind = None
        self.give_way = self.closing = False
        self._heading = None
        self.omega = 0.0

    def _update_turn_rate(self, velocity: FloatArray) -> None:
        vx, vy = float(velocity[0]), float(velocity[1])
        if math.hypot(vx, vy) < self.min_speed_mps:
            self._heading = None
            self.omega = 0.0
            return
        h = math.atan2(vy, vx)
        if self.turn_rate and self._heading is not None:
            om = wrap_angle(h - self._heading) / self.step_s
            # faster than a walker turns: a reversal through near-standstill, not a curve
            self.omega = om if abs(om) <= self.max_turn_rate_radps else 0.0
        self._heading = h

    def predict(self, target: FloatArray, velocity: FloatArray, times: npt.ArrayLike) -> FloatArray:
        """Positions (K, 2) of the target at ``times`` (K,) s ahead, walking on at ``velocity`` and turning at
        :attr:`omega` (a straight line when it is 0)."""
        t = np.asarray(times, float)
        vx, vy = float(velocity[0]), float(velocity[1])
        om = self.omega
        if om == 0.0:
            return np.column_stack((target[0] + vx * t, target[1] + vy * t))
        sp = math.hypot(vx, vy)
        h0 = math.atan2(vy, vx)
        px = (np.sin(h0 + om * t) - math.sin(h0)) * (sp / om)
        py = (math.cos(h0) - np.cos(h0 + om * t)) * (sp / om)
        return np.column_stack((target[0] + px, target[1] + py))

    def approaching(self, robot: FloatArray, target: FloatArray, velocity: FloatArray, radius: float) -> bool:
        """Whether the target, walking on at ``velocity``, comes within ``radius`` of the (standing) robot
        within ``give_way_horizon_s``: the closest approach of the straight-line prediction."""
        if self.give_way_horizon_s <= 0.0:
            return False
        rel = np.asarray(robot, float) - target
        vv = float(velocity @ velocity)
        if vv < self.min_speed_mps**2:
            return False
        t = min(max(float(rel @ velocity) / vv, 0.0), self.give_way_horizon_s)
        e = rel - t * np.asarray(velocity, float)
        if t > 0.0 and float(e @ e) < radius * radius:
            return True
        if self.omega == 0.0:
            return False
        # constant turn rate: the target curving toward the robot
        n = max(1, math.ceil(self.give_way_horizon_s / self.step_s - 1e-9))
        path = self.predict(np.zeros(2), velocity, np.arange(1, n + 1, dtype=np.float64) * self.step_s)
        d2 = ((rel[None, :] - path) ** 2).sum(axis=1)
        return bool(d2.min() < radius * radius)

    def _keep(self, kind: str, lateral: float) -> float:
        if self.kind != kind:
            self.kind = kind
            self.side = -1.0 if lateral < 0.0 else 1.0
        return self.side

    def _blocked(self, robot: FloatArray, via: FloatArray, points: FloatArray) -> bool:
        """An obstacle point within ``clearance_m`` of ``via`` or of the segment robot -> via."""
        d = via - robot
        dd = float(d @ d)
        rel = points - robot
        t = np.clip(rel @ d / dd, 0.0, 1.0) if dd > 1e-12 else np.zeros(len(points))
        e = rel - t[:, None] * d
        return bool(np.einsum("ij,ij->i", e, e).min() < self.clearance_m**2)

    def _clear_side(
        self,
        robot: FloatArray,
        base: FloatArray,
        offset: FloatArray,
        points: FloatArray | None,
        shift: FloatArray | None = None,
    ) -> FloatArray:
        """The via point ``base + side * offset (+ shift)`` on the kept side, or on the other when only
        that one is clear of ``points`` (:attr:`side` follows). The sums in this order, always: a
        last-bit difference in a via point is another closed-loop episode."""

        def via(side: float) -> FloatArray:
            v = base + side * offset
            return v if shift is None else v + shift

        kept = via(self.side)
        if self.clearance_m <= 0.0 or points is None or not len(points) or not self._blocked(robot, kept, points):
            return kept
        other = via(-self.side)
        if self._blocked(robot, other, points):
            return kept
        self.side = -self.side
        return other

    def waypoint(
        self,
        robot: FloatArray,
        goal: FloatArray,
        target: FloatArray,
        velocity: FloatArray,
        radius: float,
        points: FloatArray | None = None,
    ) -> FloatArray | None:
        """The via point (2,), or ``None`` when the way to ``goal`` is clear. ``points`` (K, 2): the
        obstacle points the clear side looks at (``clearance_m`` > 0), world frame."""
        rel = np.asarray(robot, float) - target  # target -> robot
        d = np.asarray(goal, float) - robot
        L2 = float(d @ d)
        r = radius + self.pass_margin_m
        blocked = False
        if L2 > 1e-12:
            t = min(max(float(-rel @ d) / L2, 0.0), 1.0)
            e = -rel - t * d
            blocked = t < 1.0 and float(e @ e) < radius * radius
        speed = math.hypot(float(velocity[0]), float(velocity[1]))
        self._update_turn_rate(np.asarray(velocity, float))
        self.closing = self.approaching(robot, target, np.asarray(velocity, float), radius)
        self.give_way = self.closing
        if speed >= self.min_speed_mps:
            u = np.asarray(velocity, float) / speed
            along = float(rel @ u)  # > 0: the robot is ahead of the target
            lateral = float(u[0] * rel[1] - u[1] * rel[0])  # > 0: left of the target's path
            on_course = 0.0 < along < speed * self.horizon_s + radius and abs(lateral) < radius
            if along > 0.0 and (on_course or blocked):
                self._keep("sidestep", lateral)
                shift = None
                if self.give_way_horizon_s > 0.0:  # give way: aside and back along its path, as far as it walks
                    self.give_way = True
                    shift = speed * self.give_way_horizon_s * u
                offset = max(r, abs(lateral)) * np.array([-u[1], u[0]])
                return self._clear_side(robot, target + along * u, offset, points, shift)
        if not blocked:
            self.kind = None
            return None
        L = math.sqrt(L2)
        n = np.array([-d[1], d[0]]) / L  # left of the robot -> goal line
        self._keep("round", float(n @ rel))  # the side of the line the robot is on
        return self._clear_side(robot, np.asarray(target, float), r * n, points)
