"""Target-trajectory scenes (paper Sec. III-B, Fig. "benchTargetScenarios").

30 x 30 m, no obstacles, no humans. The target walks straight between its waypoints
(``plan_path`` False, waypoint threshold 0.1 m) and stops at the last one. Waypoints are
those of the released YAMLs (``config_target_traj/``) except the L-turns, whose interior
angles really are 30, 45 and 60 deg here (released: 19.3, 35 and 35 deg, with two
identical files). The scenes are deterministic: the seed changes nothing in them (the
released code has one trial per scene); the robot starts at the preferred following pose.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np

from followbench.params import ParamSpec
from followbench.scenario import Layout, ScenarioBase, person

BOUNDS = (0.0, 0.0, 30.0, 30.0)
#: safe_dist of the target in the target-trajectory scenes (released code: 0.4 m).
SAFE_DIST = 0.4


class TrajectoryScenario(ScenarioBase):
    """Base of the target-trajectory scenes: subclasses define :meth:`waypoints`."""

    family: ClassVar[str] = "trajectory"
    scenario_params: ClassVar[tuple[ParamSpec, ...]] = ()
    #: The released N_min (steps) of the scene: ``config_target_traj_eval.yaml`` (MedlarTea/follow-bench
    #: ``socialRPF/example/robot_person_following/evaluate_scripts``), ORCA target.
    released_n_min_steps: ClassVar[int | None] = None

    def released_n_min(self, params: Mapping[str, Any]) -> int | None:
        return self.released_n_min_steps if params.get("crowd") == "orca" else None

    def waypoints(self, params: Mapping[str, Any]) -> list[tuple[float, float]]:
        """Start point followed by the waypoints."""
        raise NotImplementedError

    def layout(self, params: Mapping[str, Any], rng: np.random.Generator) -> Layout:
        pts = self.waypoints(params)
        start, wps = pts[0], pts[1:]
        heading = math.atan2(wps[0][1] - start[1], wps[0][0] - start[0])
        target = person(0, start, wps, plan_path=False, after_last="stop", yields_to_robot=False)
        return Layout(
            bounds=BOUNDS,
            obstacles=(),
            target=target,
            target_heading=heading,
            safe_dist=SAFE_DIST,
            route_inflation_m=0.7,
        )


class TwoTriangle(TrajectoryScenario):
    """Bow-tie of two triangles: two long diagonals and two 10 m sides."""

    name = "two-triangle"
    summary = "Target walks two triangles (bow-tie): sharp 117 deg heading changes (paper III-B)"
    released_n_min_steps = 700

    def waypoints(self, params: Mapping[str, Any]) -> list[tuple[float, float]]:
        return [(5, 10), (25, 20), (25, 10), (5, 20), (5, 10)]


class TwoSquare(TrajectoryScenario):
    """Two 10 m squares side by side walked as a figure: eight 90 deg turns."""

    name = "two-square"
    summary = "Target walks two adjacent 10 m squares: 90 deg turns (paper III-B)"
    released_n_min_steps = 830

    def waypoints(self, params: Mapping[str, Any]) -> list[tuple[float, float]]:
        return [(5, 10), (15, 10), (15, 20), (25, 20), (25, 10), (15, 10), (15, 20), (5, 20), (5, 10)]


class UTurn(TrajectoryScenario):
    """20 m out, a 3 m wide U-turn, 20 m back."""

    name = "u-turn"
    summary = "Target walks 20 m, turns around in a 3 m U, walks back (paper III-B)"
    released_n_min_steps = 520

    def waypoints(self, params: Mapping[str, Any]) -> list[tuple[float, float]]:
        return [(5, 10), (25, 10), (25, 13), (5, 13)]


class BackAndForth(TrajectoryScenario):
    """10 m out and back, twice: 180 deg reversals in place."""

    name = "back-and-forth"
    summary = "Target walks 10 m back and forth twice: 180 deg reversals (paper III-B)"
    released_n_min_steps = 520

    def waypoints(self, params: Mapping[str, Any]) -> list[tuple[float, float]]:
        return [(5, 10), (15, 10), (5, 10), (15, 10), (5, 10)]


def figure_eight_points(spacing: float = 0.2) -> list[tuple[float, float]]:
    """A smooth figure-eight (lemniscate of Gerono) in x in [5, 25], y in [10, 20], centre
    (15, 15), starting and ending at (5, 15), resampled at ``spacing`` m of arc length
    (the released file has about 300 points at 0.2 m)."""
    t = np.linspace(0.0, 2.0 * math.pi, 4001)
    x = 15.0 - 10.0 * np.cos(t)
    y = 15.0 + 5.0 * np.sin(2.0 * t)
    seg = np.hypot(np.diff(x), np.diff(y))
    s = np.concatenate(([0.0], np.cumsum(seg)))
    n = max(2, round(s[-1] / spacing))
    si = np.linspace(0.0, s[-1], n + 1)
    xi, yi = np.interp(si, s, x), np.interp(si, s, y)
    xi[-1], yi[-1] = 5.0, 15.0
    return [(float(a), float(b)) for a, b in zip(xi, yi, strict=True)]


class FigureEight(TrajectoryScenario):
    """A smooth figure-eight through the centre (continuous turning both ways)."""

    name = "figure-eight"
    summary = "Target walks a smooth figure-eight, 20 x 10 m (paper III-B)"
    released_n_min_steps = 630

    def waypoints(self, params: Mapping[str, Any]) -> list[tuple[float, float]]:
        return figure_eight_points()


class LTurn(TrajectoryScenario):
    """20 m along +x, then a turn leaving an interior angle of ``angle_deg`` between the
    two 20 m legs (so the heading changes by 180 - angle deg)."""

    angle_deg: ClassVar[float] = 45.0
    leg_m: ClassVar[float] = 20.0
    released_n_min_steps = 520

    def waypoints(self, params: Mapping[str, Any]) -> list[tuple[float, float]]:
        a = math.radians(self.angle_deg)
        corner = (25.0, 10.0)
        end = (corner[0] - self.leg_m * math.cos(a), corner[1] + self.leg_m * math.sin(a))
        return [(5.0, 10.0), corner, end]


class LTurn30(LTurn):
    """L-turn with a 30 deg interior angle: (5, 10) -> (25, 10) -> 20 m at 30 deg back."""

    name = "l-turn-30"
    angle_deg = 30.0
    summary = "Target walks 20 m, then turns back at a 30 deg interior angle (paper III-B; released file: 19.3 deg)"


class LTurn45(LTurn):
    """L-turn with a 45 deg interior angle: (5, 10) -> (25, 10) -> 20 m at 45 deg back."""

    name = "l-turn-45"
    angle_deg = 45.0
    summary = "Target walks 20 m, then turns back at a 45 deg interior angle (paper III-B; released file: 35 deg)"


class LTurn60(LTurn):
    """L-turn with a 60 deg interior angle: (5, 10) -> (25, 10) -> 20 m at 60 deg back."""

    name = "l-turn-60"
    angle_deg = 60.0
    summary = "Target walks 20 m, then turns at a 60 deg interior angle (paper III-B; released file: 35 deg, = 45)"


TRAJECTORY_SCENARIOS: tuple[type[TrajectoryScenario], ...] = (
    TwoTriangle,
    TwoSquare,
    UTurn,
    FigureEight,
    LTurn30,
    LTurn45,
    LTurn60,
    BackAndForth,
)
