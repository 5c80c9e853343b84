"""Following pose (back / side / adaptive) and the search goal."""

from __future__ import annotations

import math

import numpy as np
import pytest

from followbench.types import FollowConfig
from followbench_planners.common.following import FollowGoalSelector, TargetHeading
from followbench_planners.common.search import TargetSearch
from followbench_planners.common.tracking import BatchedCVKF

from .helpers import people


def test_back_pose_is_behind_along_the_heading() -> None:
    sel = FollowGoalSelector(FollowConfig(mode="back", distance_m=1.5))
    g = sel.goal(np.array([5.0, 5.0]), math.pi / 2, robot=np.array([0.0, 0.0]))
    assert (g.x, g.y) == pytest.approx((5.0, 3.5))
    assert g.theta == pytest.approx(math.pi / 2)


def test_released_back_pose_is_on_the_robot_target_line() -> None:
    sel = FollowGoalSelector(FollowConfig(mode="back", distance_m=1.0), variant="released")
    g = sel.goal(np.array([3.0, 4.0]), math.pi / 2, robot=np.array([0.0, 0.0]))
    assert (g.x, g.y) == pytest.approx((3.0 - 0.6, 4.0 - 0.8))
    assert g.theta == pytest.approx(math.atan2(4, 3))


@pytest.mark.parametrize(("side", "expect"), [("left", (0.0, 1.5)), ("right", (0.0, -1.5))])
def test_side_pose(side: str, expect: tuple[float, float]) -> None:
    sel = FollowGoalSelector(FollowConfig(mode="side", side=side, distance_m=1.5))  # type: ignore[arg-type]
    g = sel.goal(np.array([0.0, 0.0]), 0.0, robot=np.array([-1.0, -3.0]))
    assert (g.x, g.y) == pytest.approx(expect)
    assert g.side == side and g.theta == pytest.approx(0.0)


def test_released_side_takes_the_nearer_side() -> None:
    sel = FollowGoalSelector(FollowConfig(mode="side", side="left"), variant="released")
    g = sel.goal(np.array([0.0, 0.0]), 0.0, robot=np.array([0.0, -2.0]))
    assert g.side is None or g.y < 0
    assert g.y == pytest.approx(-1.5)


def test_adaptive_side_switches_when_blocked_and_has_hysteresis() -> None:
    sel = FollowGoalSelector(FollowConfig(mode="side", side="adaptive"), hysteresis_m=0.5)
    tgt = np.array([0.0, 0.0])
    # robot slightly closer to the left pose: starts left
    assert sel.goal(tgt, 0.0, np.array([-1.0, 0.2])).side == "left"
    # a bit closer to the right now, but within the hysteresis: stays left
    assert sel.goal(tgt, 0.0, np.array([-1.0, -0.2])).side == "left"
    # a wall on the left pose: switch right
    wall = np.column_stack((np.linspace(-1, 1, 20), np.full(20, 1.6)))
    assert sel.goal(tgt, 0.0, np.array([-1.0, 0.2]), points=wall).side == "right"
    # a human on the right pose and the left free again: back to the left
    g = sel.goal(tgt, 0.0, np.array([-1.0, -0.2]), humans=people([(3, 0.0, -1.5, 0.0, 0.0)]))
    assert g.side == "left" and g.y == pytest.approx(1.5)


def test_heading_held_when_slow() -> None:
    h = TargetHeading()
    assert h.update(np.array([0.0, 1.0]), fallback=0.0) == pytest.approx(math.pi / 2)
    assert h.update(np.array([0.005, 0.0]), fallback=0.0) == pytest.approx(math.pi / 2)


def test_search_goal_is_behind_the_prediction() -> None:
    kf = BatchedCVKF()
    kf.update(0.0, np.array([0]), np.array([[0.0, 0.0]]), np.array([[1.0, 0.0]]))
    g = TargetSearch().goal(kf.predict(20), robot=np.array([-2.0, 0.0]), heading_hint=0.0).goal
    assert (g.x, g.y) == pytest.approx((2.0 - 0.2, 0.0))


def test_target_detour_round_and_sidestep() -> None:
    from followbench_planners.common.following import TargetDetour

    det = TargetDetour(pass_margin_m=0.3)
    robot, goal = np.array([0.0, 0.1]), np.array([4.0, 0.0])
    # a standing target on the robot -> goal line: pass beside it, on the robot's side (left, y > 0)
    wp = det.waypoint(robot, goal, np.array([2.0, 0.0]), np.zeros(2), 0.945)
    assert wp is not None and wp[1] > 0.0 and abs(np.hypot(*(wp - [2.0, 0.0])) - 1.245) < 0.05
    # clear line: the goal itself
    assert det.waypoint(robot, goal, np.array([2.0, 3.0]), np.zeros(2), 0.945) is None
    # the target walks at the robot: step aside, abeam of the robot, 1.245 m off its path
    det.reset()
    wp = det.waypoint(robot, goal, np.array([1.5, 0.0]), np.array([-1.5, 0.0]), 0.945)
    assert wp is not None and abs(wp[0] - 0.0) < 1e-9 and abs(wp[1] - 1.245) < 1e-9


@pytest.mark.parametrize("turn_rate", [True, False])
def test_target_detour_turn_rate_sees_a_target_curving_in(turn_rate: bool) -> None:
    """A target walking east and turning left at 1 rad/s curves into a robot 1.5 m to its north-east:
    the straight-line closest approach misses it, the constant-turn-rate prediction does not."""
    from followbench_planners.common.following import TargetDetour

    det = TargetDetour(give_way_horizon_s=1.5, turn_rate=turn_rate)
    robot, goal = np.array([1.2, 1.5]), np.array([1.2, 1.5])
    speed, om, dt = 1.5, 1.0, 0.1
    for k in range(2):  # two steps of the turn: heading 0 -> 0.1 rad
        h = om * dt * k
        det.waypoint(robot, goal, np.zeros(2), speed * np.array([math.cos(h), math.sin(h)]), 0.945)
    assert det.omega == pytest.approx(om if turn_rate else 0.0)
    assert det.closing is turn_rate
    # a reversal (heading flips by pi in one step) is no turn
    det.waypoint(robot, goal, np.zeros(2), -speed * np.array([math.cos(h), math.sin(h)]), 0.945)
    assert det.omega == 0.0
