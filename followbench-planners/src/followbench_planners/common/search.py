"""Target search: where to go when the target is not visible.

Paper (Tab. appendixSimulator): "Target search falls back to the Kalman-predicted target
position". Released (MedlarTea/follow-bench, ``*_planner_diff.py``): aim 0.2 m "behind" the CVKF-predicted
target pose ``lookahead_s`` = 2 s after its last sighting; since no measurement arrives
during the search, that prediction is the constant-velocity extrapolation of the last
visible state and stays fixed until the target is seen again.

The released code placed the point 0.2 m back along the robot -> predicted-target line
(its "back" goal); here it is 0.2 m back along the predicted heading (the paper's
theta-based pose) unless ``variant="released"``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from followbench.types import FloatArray
from followbench_planners.common.following import FollowGoal, GoalVariant
from followbench_planners.common.tracking import TrackPrediction

__all__ = ["SearchGoal", "TargetSearch"]


@dataclass(frozen=True, slots=True)
class SearchGoal:
    """The search goal pose and the predicted target position it was derived from."""

    goal: FollowGoal
    predicted_target: FloatArray


class TargetSearch:
    """Search goal from the target's prediction.

    ``lookahead_s``: how far past the last sighting to aim (released 2.0 s, the CVKF
    horizon); ``back_offset_m``: distance behind the predicted target (released 0.2 m).
    """

    def __init__(
        self,
        lookahead_s: float = 2.0,
        back_offset_m: float = 0.2,
        variant: GoalVariant = "paper",
        min_speed_mps: float = 0.01,
    ) -> None:
        self.lookahead_s = float(lookahead_s)
        self.back_offset_m = float(back_offset_m)
        self.variant: GoalVariant = variant
        self.min_speed_mps = float(min_speed_mps)

    def horizon_steps(self, dt_s: float) -> int:
        return max(1, round(self.lookahead_s / dt_s))

    def goal(self, prediction: TrackPrediction, robot: FloatArray, heading_hint: float) -> SearchGoal:
        """Search goal from a one-track ``prediction`` (from the last sighting) covering
        at least ``lookahead_s``; ``heading_hint`` is used if the target stood still."""
        k = min(self.horizon_steps(prediction.dt_s), prediction.means.shape[1]) - 1
        p = prediction.means[0, k]
        v = prediction.velocities[0]
        if self.variant == "released":
            a = math.atan2(float(p[1] - robot[1]), float(p[0] - robot[0]))
        else:
            a = math.atan2(float(v[1]), float(v[0])) if math.hypot(*v) >= self.min_speed_mps else heading_hint
        g = FollowGoal(
            float(p[0]) - self.back_offset_m * math.cos(a), float(p[1]) - self.back_offset_m * math.sin(a), a
        )
        return SearchGoal(goal=g, predicted_target=np.array(p, float))
