"""The example planner's own tests: the followbench contract suite plus its behaviour."""

from __future__ import annotations

import math

import numpy as np

from followbench.testing import PlannerContractTests, default_context, synthetic_episode
from followbench.types import FollowConfig
from followbench_myplanner.planner import PursuitPlanner


class TestPursuitContract(PlannerContractTests):
    def make_planner(self) -> PursuitPlanner:
        return PursuitPlanner()


def test_drives_toward_a_target_ahead() -> None:
    p = PursuitPlanner()
    p.reset(default_context(), np.random.default_rng(0))
    obs = synthetic_episode("straight", steps=3)[0]
    # move the robot 3 m behind the target: it should drive forward, not turn
    from dataclasses import replace

    obs = replace(obs, robot=replace(obs.robot, x=obs.target.x - 3.0, y=obs.target.y, theta=0.0))
    cmd = p.plan(obs)
    assert cmd.v > 0.5
    assert abs(cmd.w) < 1e-6
    assert cmd.debug is not None and cmd.debug.mode == "follow"


def test_side_goal_is_left_of_the_target() -> None:
    p = PursuitPlanner()
    follow = FollowConfig(mode="side", distance_m=1.5)
    p.reset(default_context(follow), np.random.default_rng(0))
    obs = synthetic_episode("straight", steps=3, follow=follow)[1]
    cmd = p.plan(obs)
    gx, gy = cmd.debug.goal
    assert math.isclose(gx, obs.target.x, abs_tol=1e-9)
    assert math.isclose(gy, obs.target.y + 1.5, abs_tol=1e-9)


def test_searches_when_the_target_is_lost() -> None:
    p = PursuitPlanner()
    p.reset(default_context(), np.random.default_rng(0))
    modes = [p.plan(o).debug.mode for o in synthetic_episode("occluded", steps=30)]
    assert modes[:20] == ["follow"] * 20
    assert set(modes[20:30]) == {"search"}


def test_brakes_for_a_wall_ahead() -> None:
    from dataclasses import replace

    from followbench.types import LidarScan

    p = PursuitPlanner()
    p.reset(default_context(), np.random.default_rng(0))
    obs = synthetic_episode("straight", steps=2)[0]
    obs = replace(obs, robot=replace(obs.robot, x=obs.target.x - 3.0, y=obs.target.y, theta=0.0), target=None)
    p.last_seen = (obs.t_s, obs.robot.x + 3.0, obs.robot.y, 1.0, 0.0)
    angles = obs.scan.angles
    ranges = np.where(np.abs(angles) < 0.2, 0.5, 5.0)  # a wall 0.5 m ahead: bumper gap 0.15 m
    obs = replace(obs, scan=LidarScan(angles=angles, ranges=ranges, range_max_m=5.0))
    assert p.plan(obs).v == 0.0
