"""Following pose (back / side / adaptive) and the search goal."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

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


def test_target_detour_clear_side_looks_at_the_obstacles() -> None:
    """A standing target on the robot -> goal line, the robot on it (ties: left; the left via point
    is (2, 1.245) with r = 0.945 + 0.3): a wall of points at y = 1.5 blocks that side (0.255 m from the
    via point, under the 0.745 m clearance), so the clear detour goes right, (2, -1.245); with the
    right side walled too it keeps its side; clearance 0 never looks."""
    from followbench_planners.common.following import TargetDetour

    robot, goal, target = np.zeros(2), np.array([4.0, 0.0]), np.array([2.0, 0.0])
    wall = np.column_stack((np.linspace(0.0, 4.0, 41), np.full(41, 1.5)))
    blind = TargetDetour(pass_margin_m=0.3)
    wp = blind.waypoint(robot, goal, target, np.zeros(2), 0.945, points=wall)
    assert wp is not None and wp == pytest.approx([2.0, 1.245])
    det = TargetDetour(pass_margin_m=0.3, clearance_m=0.745)
    wp = det.waypoint(robot, goal, target, np.zeros(2), 0.945, points=wall)
    assert wp is not None and wp == pytest.approx([2.0, -1.245]) and det.side == -1.0
    # kept while that side stays clear
    wp = det.waypoint(robot, goal, target, np.zeros(2), 0.945, points=wall)
    assert wp == pytest.approx([2.0, -1.245])
    # both sides walled: keep the side it has
    both = np.vstack((wall, wall * [1.0, -1.0]))
    wp = det.waypoint(robot, goal, target, np.zeros(2), 0.945, points=both)
    assert wp == pytest.approx([2.0, -1.245])
    # a point on the way to the via point (not near the point itself) blocks it too: 0.3 m to the
    # left of the midpoint of the segment robot -> (2, 1.245), 1.2 m from the via point
    det = TargetDetour(pass_margin_m=0.3, clearance_m=0.745)
    d = np.array([2.0, 1.245]) / math.hypot(2.0, 1.245)
    on_way = (np.array([1.0, 0.6225]) + 0.3 * np.array([-d[1], d[0]]))[None]
    assert np.hypot(*(on_way[0] - [2.0, 1.245])) > 1.0
    wp = det.waypoint(robot, goal, target, np.zeros(2), 0.945, points=on_way)
    assert wp == pytest.approx([2.0, -1.245])


def test_target_detour_clear_side_when_giving_way() -> None:
    """The target walks at the robot along y = 0; the sidestep via point is abeam of the robot,
    1.245 m to the left (the robot's side), moved back by speed x give-way horizon; an obstacle
    there sends it right."""
    from followbench_planners.common.following import TargetDetour

    robot, goal, target, vel = np.array([0.0, 0.1]), np.array([4.0, 0.0]), np.array([1.5, 0.0]), np.array([-1.0, 0.0])
    # the robot is 0.1 m left of the target's path: the left side
    blind = TargetDetour(give_way_horizon_s=1.5)
    wp = blind.waypoint(robot, goal, target, vel, 0.945)
    assert wp == pytest.approx([-1.5, 1.245]) and blind.give_way
    post = np.array([[-1.5, 1.6]])
    det = TargetDetour(give_way_horizon_s=1.5, clearance_m=0.745)
    wp = det.waypoint(robot, goal, target, vel, 0.945, points=post)
    assert wp == pytest.approx([-1.5, -1.245]) and det.give_way


def _reference_via(
    robot: np.ndarray, goal: np.ndarray, target: np.ndarray, vel: np.ndarray, radius: float
) -> np.ndarray | None:
    """The detour's via point as written before the clear side (one call, no turn rate, no give-way
    horizon beyond 1.5 s): the stored episodes ran these exact sums."""
    rel, d = robot - target, goal - robot
    L2 = float(d @ d)
    r = radius + 0.3
    blocked = False
    if L2 > 1e-12:
        t = min(max(float(-rel @ d) / L2, 0.0), 1.0)
        e = -rel - t * d
        blocked = t < 1.0 and float(e @ e) < radius * radius
    speed = math.hypot(float(vel[0]), float(vel[1]))
    if speed >= 0.1:
        u = vel / speed
        along = float(rel @ u)
        lateral = float(u[0] * rel[1] - u[1] * rel[0])
        if along > 0.0 and ((0.0 < along < speed * 2.0 + radius and abs(lateral) < radius) or blocked):
            s = -1.0 if lateral < 0.0 else 1.0
            n = np.array([-u[1], u[0]]) * s
            via = target + along * u + max(r, abs(lateral)) * n
            return via + speed * 1.5 * u
    if not blocked:
        return None
    n = np.array([-d[1], d[0]]) / math.sqrt(L2)
    s = -1.0 if float(n @ rel) < 0.0 else 1.0
    return target + r * s * n


@settings(max_examples=300, deadline=None)
@given(
    xy=st.lists(st.floats(-5.0, 5.0, allow_nan=False), min_size=8, max_size=8),
    radius=st.floats(0.5, 1.5),
)
def test_target_detour_without_clearance_is_bit_identical_to_stored_runs(xy: list[float], radius: float) -> None:
    """``clearance_m`` = 0 (every stored episode) gives exactly the old via point, to the last bit:
    the closed loop is chaotic, so a reordered sum would be another episode."""
    from followbench_planners.common.following import TargetDetour

    robot, goal, target, vel = (np.array(xy[i : i + 2]) for i in range(0, 8, 2))
    vel = vel * 0.3
    want = _reference_via(robot, goal, target, vel, radius)
    for points in (None, np.array([[0.0, 0.0], [1.0, 1.0]])):
        det = TargetDetour(give_way_horizon_s=1.5, turn_rate=False)
        got = det.waypoint(robot, goal, target, vel, radius, points=points)
        if want is None:
            assert got is None
        else:
            assert got is not None and got.tobytes() == want.tobytes()
